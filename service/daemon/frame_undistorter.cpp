#include "service/daemon/frame_undistorter.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SEAMTRACK_REMAP_X86 1
#else
#define SEAMTRACK_REMAP_X86 0
#endif

namespace seamtrack::service {

namespace {

constexpr int kBlock = 8;        // output pixels per block
constexpr int kWindow = 16;      // source columns a block may read (one 16-byte load per row)
constexpr int kMaxSide = 16383;  // 14 bits for a block's column and row

// A block's kind: its pixels' top rows are all the window's first row (two rows
// read), or the first or second (three rows read), or it does not fit the window.
constexpr std::uint32_t kRows2 = 0, kRows3 = 1, kScalar = 2;

std::uint32_t pack_block(int col, int row, std::uint32_t kind) {
    return static_cast<std::uint32_t>(col) | static_cast<std::uint32_t>(row) << 14 | kind << 28;
}
int block_col(std::uint32_t b) { return static_cast<int>(b & 0x3FFFU); }
int block_row(std::uint32_t b) { return static_cast<int>((b >> 14) & 0x3FFFU); }
std::uint32_t block_kind(std::uint32_t b) { return b >> 28; }

// One axis of BORDER_REPLICATE: cv::remap reads the pixels clamp(s) and
// clamp(s + 1) with weights 32 - f and f. The same value from a pair e, e + 1
// with weight w on e + 1 where e is inside the frame: left of it both taps are
// pixel 0 (e = 0, w = 0); right of it both are n - 1: in x e = n - 1, w = 0 (the
// pixel right of it, if read at all, is weighted 0: x needs no weight 32), in y
// e = n - 2, w = 32 (row n does not exist).
void clamp_x(int s, int f, int n, int& e, int& w) {
    if (s < 0) {
        e = 0, w = 0;
    } else if (s > n - 2) {
        e = n - 1, w = 0;
    } else {
        e = s, w = f;
    }
}
void clamp_y(int s, int f, int n, int& e, int& w) {
    if (s < 0) {
        e = 0, w = 0;
    } else if (s > n - 2) {
        e = n - 2, w = 32;
    } else {
        e = s, w = f;
    }
}

// A pixel's 16-bit tap: bits 0-4 the shuffle index c + 16 t (c the column of
// its pair's first pixel in the block's window, 0..15, t its top row in the
// window, 0 or 1), bits 5-10 fy (0..32), bits 11-15 fx (0..31).
std::uint16_t pack_tap(int c, int t, int fx, int fy) {
    return static_cast<std::uint16_t>((c + 16 * t) | fy << 5 | fx << 11);
}

struct Frame {
    const std::uint8_t* src;
    std::size_t sstep;
    std::uint8_t* dst;
    std::size_t dstep;
    int width, height;
};

// The definition (and the scalar path): each tap's coordinates clamped, then
// (sum of pixel x (32 - fx or fx) x (32 - fy or fy) + 512) >> 10.
void scalar_pixels(const Frame& f, const cv::Mat& map1, const cv::Mat& map2, int y, int x0, int n) {
    const auto* xy = map1.ptr<cv::Vec2s>(y);
    const auto* fr = map2.ptr<std::uint16_t>(y);
    std::uint8_t* d = f.dst + static_cast<std::size_t>(y) * f.dstep;
    for (int x = x0; x < x0 + n; ++x) {
        const int fx = fr[x] & 31, fy = (fr[x] >> 5) & 31;
        const int sx = xy[x][0], sy = xy[x][1];
        const int xa = std::clamp(sx, 0, f.width - 1), xb = std::clamp(sx + 1, 0, f.width - 1);
        const int ya = std::clamp(sy, 0, f.height - 1), yb = std::clamp(sy + 1, 0, f.height - 1);
        const std::uint8_t* ra = f.src + static_cast<std::size_t>(ya) * f.sstep;
        const std::uint8_t* rb = f.src + static_cast<std::size_t>(yb) * f.sstep;
        const int top = ra[xa] * (32 - fx) + ra[xb] * fx;
        const int bottom = rb[xa] * (32 - fx) + rb[xb] * fx;
        d[x] = static_cast<std::uint8_t>((top * (32 - fy) + bottom * fy + 512) >> 10);
    }
}

#if SEAMTRACK_REMAP_X86

struct Plan {
    const std::uint32_t* blocks;
    const std::uint16_t* taps;
    int per_row;
    const cv::Mat* map1;
    const cv::Mat* map2;
};

int block_x0(int b, int width) { return std::min(b * kBlock, width - kBlock); }

// The 8 pixels of one block from 2 or 3 rows of 16 source bytes. The taps are
// unpacked into the (c, c + 1) byte pairs to gather, the pairs' weights
// (32 - fx, fx) as bytes and (32 - fy, fy) as 16-bit words. Each row's pairs are
// gathered with pshufb, pixels whose top row is another zeroed (index bit 7 set)
// and the rows OR-ed. Horizontal weights by pmaddubsw (pixel x weight, 8160 at
// most), vertical by pmaddwd: exact integers, then + 512 >> 10.
__attribute__((target("ssse3"))) inline void block_ssse3(const Frame& f, const Plan& p, int y, int b) {
    const std::size_t i = static_cast<std::size_t>(y) * p.per_row + b;
    const std::uint32_t blk = p.blocks[i];
    const int x0 = block_x0(b, f.width);
    if (block_kind(blk) == kScalar) {
        scalar_pixels(f, *p.map1, *p.map2, y, x0, kBlock);
        return;
    }
    const std::uint8_t* s = f.src + static_cast<std::size_t>(block_row(blk)) * f.sstep + block_col(blk);
    const __m128i taps = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p.taps + i * kBlock));
    const __m128i idx = _mm_and_si128(taps, _mm_set1_epi16(0x1F));
    const __m128i pairs = _mm_add_epi16(_mm_mullo_epi16(idx, _mm_set1_epi16(0x0101)), _mm_set1_epi16(0x0100));
    const __m128i wx = _mm_add_epi16(_mm_mullo_epi16(_mm_srli_epi16(taps, 11), _mm_set1_epi16(255)),
                                     _mm_set1_epi16(32));  // bytes 32 - fx, fx
    const __m128i fy = _mm_and_si128(_mm_srli_epi16(taps, 5), _mm_set1_epi16(0x3F));
    const __m128i gy = _mm_sub_epi16(_mm_set1_epi16(32), fy);
    const __m128i l0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s));
    const __m128i l1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + f.sstep));
    __m128i top, bottom;
    if (block_kind(blk) == kRows2) {
        top = _mm_shuffle_epi8(l0, pairs);
        bottom = _mm_shuffle_epi8(l1, pairs);
    } else {
        const __m128i l2 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 2 * f.sstep));
        const __m128i row0 = _mm_add_epi8(pairs, _mm_set1_epi8(0x70));  // t = 1 -> bit 7 set
        const __m128i row1 = _mm_sub_epi8(pairs, _mm_set1_epi8(16));    // t = 0 -> negative
        top = _mm_or_si128(_mm_shuffle_epi8(l0, row0), _mm_shuffle_epi8(l1, row1));
        bottom = _mm_or_si128(_mm_shuffle_epi8(l1, row0), _mm_shuffle_epi8(l2, row1));
    }
    const __m128i ht = _mm_maddubs_epi16(top, wx);
    const __m128i hb = _mm_maddubs_epi16(bottom, wx);
    const __m128i half = _mm_set1_epi32(512);
    const __m128i lo = _mm_srai_epi32(
        _mm_add_epi32(_mm_madd_epi16(_mm_unpacklo_epi16(ht, hb), _mm_unpacklo_epi16(gy, fy)), half), 10);
    const __m128i hi = _mm_srai_epi32(
        _mm_add_epi32(_mm_madd_epi16(_mm_unpackhi_epi16(ht, hb), _mm_unpackhi_epi16(gy, fy)), half), 10);
    const __m128i px = _mm_packs_epi32(lo, hi);
    _mm_storel_epi64(reinterpret_cast<__m128i*>(f.dst + static_cast<std::size_t>(y) * f.dstep + x0),
                     _mm_packus_epi16(px, px));
}

__attribute__((target("ssse3"))) void remap_ssse3(const Frame& f, const Plan& p) {
    for (int y = 0; y < f.height; ++y)
        for (int b = 0; b < p.per_row; ++b) block_ssse3(f, p, y, b);
}

// 16 bytes at lo into the low lane, 16 at hi into the high one.
__attribute__((target("avx2"))) inline __m256i load2(const std::uint8_t* hi, const std::uint8_t* lo) {
    return _mm256_loadu2_m128i(reinterpret_cast<const __m128i*>(hi), reinterpret_cast<const __m128i*>(lo));
}

// Two neighbouring blocks at once, one per 128-bit lane (vpshufb and the
// unpacks work within a lane): the same arithmetic as block_ssse3.
__attribute__((target("avx2"))) void remap_avx2(const Frame& f, const Plan& p) {
    const __m256i low5 = _mm256_set1_epi16(0x1F), low6 = _mm256_set1_epi16(0x3F);
    const __m256i dup = _mm256_set1_epi16(0x0101), one = _mm256_set1_epi16(0x0100);
    const __m256i k255 = _mm256_set1_epi16(255), k32 = _mm256_set1_epi16(32);
    const __m256i to_row0 = _mm256_set1_epi8(0x70), to_row1 = _mm256_set1_epi8(16);
    const __m256i half = _mm256_set1_epi32(512);
    // Locals: the stores through uint8_t* would make the compiler reload fields.
    const std::uint8_t* const src = f.src;
    const std::size_t ss = f.sstep;
    const int per_row = p.per_row, last_x0 = f.width - kBlock;
    constexpr std::uint32_t kScalarBit = kScalar << 28, kRows3Bit = kRows3 << 28;
    static_assert((kScalarBit & kRows3Bit) == 0 && kRows2 == 0);
    for (int y = 0; y < f.height; ++y) {
        const std::uint32_t* br = p.blocks + static_cast<std::size_t>(y) * per_row;
        const std::uint16_t* ta = p.taps + static_cast<std::size_t>(y) * per_row * kBlock;
        std::uint8_t* d = f.dst + static_cast<std::size_t>(y) * f.dstep;
        int b = 0;
        for (; b + 2 <= per_row; b += 2, ta += std::size_t{2} * kBlock) {
            const std::uint32_t ba = br[b], bb = br[b + 1];
            if (((ba | bb) & kScalarBit) != 0) {
                block_ssse3(f, p, y, b);
                block_ssse3(f, p, y, b + 1);
                continue;
            }
            const std::uint8_t* sa = src + static_cast<std::size_t>(block_row(ba)) * ss + block_col(ba);
            const std::uint8_t* sb = src + static_cast<std::size_t>(block_row(bb)) * ss + block_col(bb);
            const __m256i taps = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ta));  // blocks b, b + 1
            const __m256i pairs = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_and_si256(taps, low5), dup), one);
            const __m256i wx = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_srli_epi16(taps, 11), k255), k32);
            const __m256i fy = _mm256_and_si256(_mm256_srli_epi16(taps, 5), low6);
            const __m256i gy = _mm256_sub_epi16(k32, fy);
            const __m256i l0 = load2(sb, sa);
            const __m256i l1 = load2(sb + ss, sa + ss);
            __m256i top, bottom;
            if (((ba | bb) & kRows3Bit) == 0) {
                top = _mm256_shuffle_epi8(l0, pairs);
                bottom = _mm256_shuffle_epi8(l1, pairs);
            } else {
                // Three rows for both (a two-row block's plan is valid for three).
                const __m256i l2 = load2(sb + 2 * ss, sa + 2 * ss);
                const __m256i row0 = _mm256_add_epi8(pairs, to_row0);
                const __m256i row1 = _mm256_sub_epi8(pairs, to_row1);
                top = _mm256_or_si256(_mm256_shuffle_epi8(l0, row0), _mm256_shuffle_epi8(l1, row1));
                bottom = _mm256_or_si256(_mm256_shuffle_epi8(l1, row0), _mm256_shuffle_epi8(l2, row1));
            }
            const __m256i ht = _mm256_maddubs_epi16(top, wx);
            const __m256i hb = _mm256_maddubs_epi16(bottom, wx);
            const __m256i lo = _mm256_srai_epi32(
                _mm256_add_epi32(_mm256_madd_epi16(_mm256_unpacklo_epi16(ht, hb), _mm256_unpacklo_epi16(gy, fy)), half),
                10);
            const __m256i hi = _mm256_srai_epi32(
                _mm256_add_epi32(_mm256_madd_epi16(_mm256_unpackhi_epi16(ht, hb), _mm256_unpackhi_epi16(gy, fy)), half),
                10);
            const __m256i px = _mm256_packs_epi32(lo, hi);
            const __m256i out = _mm256_packus_epi16(px, px);
            _mm_storel_epi64(reinterpret_cast<__m128i*>(d + static_cast<std::size_t>(b) * kBlock),
                             _mm256_castsi256_si128(out));
            _mm_storel_epi64(reinterpret_cast<__m128i*>(d + std::min(b * kBlock + kBlock, last_x0)),
                             _mm256_extracti128_si256(out, 1));
        }
        if (b < per_row) block_ssse3(f, p, y, b);
    }
}

#endif  // SEAMTRACK_REMAP_X86

}  // namespace

FrameUndistorter::FrameUndistorter(const vision::CameraGeometry& g) {
    if (!g.has_distortion()) return;
    const cv::Matx33d k(g.focal_px, 0, g.cx, 0, g.focal_px, g.cy, 0, 0, 1);
    const cv::Matx<double, 1, 5> dist(g.k1, g.k2, g.p1, g.p2, g.k3);
    cv::initUndistortRectifyMap(k, dist, cv::noArray(), k, cv::Size(g.width, g.height), CV_16SC2, map1_, map2_);
    build_plan();
}

void FrameUndistorter::build_plan() {
    const int w = map1_.cols, h = map1_.rows;
    if (w < kWindow || h < 3 || w > kMaxSide || h > kMaxSide) return;  // scalar only
    blocks_per_row_ = (w + kBlock - 1) / kBlock;
    const std::size_t n = static_cast<std::size_t>(h) * blocks_per_row_;
    blocks_.resize(n);
    taps_.assign(n * kBlock, 0);
    for (int y = 0; y < h; ++y) {
        const auto* xy = map1_.ptr<cv::Vec2s>(y);
        const auto* fr = map2_.ptr<std::uint16_t>(y);
        for (int b = 0; b < blocks_per_row_; ++b) {
            const int x0 = std::min(b * kBlock, w - kBlock);
            int ex[kBlock], wx[kBlock], ey[kBlock], wy[kBlock], reach = 0;
            for (int i = 0; i < kBlock; ++i) {
                const int x = x0 + i;
                clamp_x(xy[x][0], fr[x] & 31, w, ex[i], wx[i]);
                clamp_y(xy[x][1], (fr[x] >> 5) & 31, h, ey[i], wy[i]);
                reach = std::max(reach, ex[i] + (wx[i] > 0 ? 1 : 0));  // the last column weighted
            }
            const int col = std::min(*std::min_element(ex, ex + kBlock), w - kWindow);  // 16 bytes inside the row
            const auto [ymin, ymax] = std::minmax_element(ey, ey + kBlock);
            int row = *ymin;
            std::uint32_t kind = *ymax == *ymin ? kRows2 : kRows3;
            if (reach - col > kWindow - 1 || *ymax - *ymin > 1) kind = kScalar;
            // A two-row block on the last pair of rows starts a row higher, so that
            // its three rows (read when its AVX2 neighbour needs three) exist.
            if (kind == kRows2 && row + 2 > h - 1) --row, kind = kRows3;
            const std::size_t i = static_cast<std::size_t>(y) * blocks_per_row_ + b;
            blocks_[i] = pack_block(col, row, kind);
            if (kind == kScalar) {
                ++scalar_blocks_;
                continue;
            }
            for (int k = 0; k < kBlock; ++k) taps_[i * kBlock + k] = pack_tap(ex[k] - col, ey[k] - row, wx[k], wy[k]);
        }
    }
}

bool FrameUndistorter::supported(Path path) {
    switch (path) {
    case Path::best:
    case Path::scalar:
        return true;
#if SEAMTRACK_REMAP_X86
    case Path::ssse3:
        return __builtin_cpu_supports("ssse3") != 0;
    case Path::avx2:
        return __builtin_cpu_supports("avx2") != 0;
#else
    case Path::ssse3:
    case Path::avx2:
        return false;
#endif
    }
    return false;
}

FrameUndistorter::Path FrameUndistorter::best_path() {
    static const Path best = supported(Path::avx2) ? Path::avx2 : supported(Path::ssse3) ? Path::ssse3 : Path::scalar;
    return best;
}

const char* FrameUndistorter::name(Path path) {
    switch (path) {
    case Path::best:
        return "best";
    case Path::scalar:
        return "scalar";
    case Path::ssse3:
        return "ssse3";
    case Path::avx2:
        return "avx2";
    }
    return "?";
}

double FrameUndistorter::scalar_block_fraction() const {
    if (!active()) return 0.0;
    if (blocks_.empty()) return 1.0;
    return static_cast<double>(scalar_blocks_) / static_cast<double>(blocks_.size());
}

void FrameUndistorter::remap_scalar(const cv::Mat& raw, cv::Mat& out) const {
    const Frame f{raw.data, raw.step, out.data, out.step, raw.cols, raw.rows};
    for (int y = 0; y < raw.rows; ++y) scalar_pixels(f, map1_, map2_, y, 0, raw.cols);
}

cv::Mat FrameUndistorter::apply(const cv::Mat& raw, Path path) const {
    if (!supported(path))
        throw std::invalid_argument(std::string("FrameUndistorter: this CPU has no ") + name(path) + " path");
    cv::Mat out;
    if (raw.type() != CV_8UC1 || raw.size() != map1_.size()) {
        cv::remap(raw, out, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        return out;
    }
    out.create(raw.size(), CV_8UC1);
    if (path == Path::best) path = best_path();
    if (path == Path::scalar || blocks_.empty()) {
        remap_scalar(raw, out);
        return out;
    }
#if SEAMTRACK_REMAP_X86
    const Frame f{raw.data, raw.step, out.data, out.step, raw.cols, raw.rows};
    const Plan p{blocks_.data(), taps_.data(), blocks_per_row_, &map1_, &map2_};
    if (path == Path::avx2)
        remap_avx2(f, p);
    else
        remap_ssse3(f, p);
#endif
    return out;
}

}  // namespace seamtrack::service
