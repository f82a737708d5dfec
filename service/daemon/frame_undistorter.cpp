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
constexpr int kMaxSide = 16383;  // so that a window offset, row x width + column, fits 31 bits

// A block's entry in the plan: its window's offset in a continuous frame (row x
// width + column) and whether its pixels' top rows are the window's first row
// only (two rows read) or the first and second (three rows read).
constexpr std::uint32_t kRows3 = 1U << 31, kOffsetMask = kRows3 - 1;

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

struct RemapBuffers {
    const std::uint8_t* src;
    std::size_t sstep;
    std::uint8_t* dst;
    std::size_t dstep;
    int width, height;
};

// The definition (and the scalar path): each tap's coordinates clamped, then
// (sum of pixel x (32 - fx or fx) x (32 - fy or fy) + 512) >> 10.
void scalar_pixels(const RemapBuffers& f, const cv::Mat& map1, const cv::Mat& map2, int y, int x0, int n) {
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
    const std::vector<std::uint32_t>* scalar_blocks;
    const cv::Mat* map1;
    const cv::Mat* map2;
    const int* last_row;  // per output row: the last source row it or a row above it reads
    int first_row;        // the first source row any block reads
};

// The source rows a block reads are scattered along the lens's curves, and the
// hardware prefetcher does not follow them: a frame that is not in the cache
// (the next camera frame) cost about 100 us more at 768x576 without this.
// Before each output row, every source row that output rows up to kAhead
// further down will read is prefetched once, top to bottom.
constexpr int kAhead = 8;

class RowPrefetch {
public:
    RowPrefetch(const RemapBuffers& f, const Plan& p) : f_(f), last_row_(p.last_row), next_(p.first_row) {}
    void before_row(int y) {
        const int to = last_row_[std::min(y + kAhead, f_.height - 1)];
        for (; next_ <= to; ++next_) {
            const std::uint8_t* r = f_.src + static_cast<std::size_t>(next_) * f_.sstep;
            for (int x = 0; x < f_.width; x += 64) _mm_prefetch(reinterpret_cast<const char*>(r + x), _MM_HINT_T0);
        }
    }

private:
    const RemapBuffers& f_;
    const int* last_row_;
    int next_;
};

// The window of a block: its offset is for a continuous frame (step = width).
const std::uint8_t* window(const RemapBuffers& f, std::uint32_t block) {
    const std::uint32_t off = block & kOffsetMask;
    if (f.sstep == static_cast<std::size_t>(f.width)) return f.src + off;
    const auto w = static_cast<std::uint32_t>(f.width);
    return f.src + static_cast<std::size_t>(off / w) * f.sstep + off % w;
}

// The blocks that do not fit a window, pixel by pixel, after the SIMD pass has
// written something harmless there (their plan entries read the frame's corner).
void scalar_blocks(const RemapBuffers& f, const Plan& p) {
    for (const std::uint32_t i : *p.scalar_blocks) {
        const int y = static_cast<int>(i / static_cast<std::uint32_t>(p.per_row));
        const int b = static_cast<int>(i % static_cast<std::uint32_t>(p.per_row));
        scalar_pixels(f, *p.map1, *p.map2, y, std::min(b * kBlock, f.width - kBlock), kBlock);
    }
}

// The 8 pixels of one block from 2 or 3 rows of 16 source bytes (s: the
// window). The taps are unpacked into the (c, c + 1) byte pairs to gather, the
// pairs' weights (32 - fx, fx) as bytes and (32 - fy, fy) as 16-bit words.
// Each row's pairs are gathered with pshufb, pixels whose top row is another
// zeroed (index bit 7 set) and the rows OR-ed. Horizontal weights by pmaddubsw
// (pixel x weight, 8160 at most), vertical by pmaddwd: exact integers, then
// + 512 >> 10.
__attribute__((target("ssse3"))) inline void block_ssse3(const std::uint8_t* s, std::size_t ss, bool rows3,
                                                         const std::uint16_t* tp, std::uint8_t* d) {
    const __m128i taps = _mm_loadu_si128(reinterpret_cast<const __m128i*>(tp));
    const __m128i idx = _mm_and_si128(taps, _mm_set1_epi16(0x1F));
    const __m128i pairs = _mm_add_epi16(_mm_mullo_epi16(idx, _mm_set1_epi16(0x0101)), _mm_set1_epi16(0x0100));
    const __m128i wx = _mm_add_epi16(_mm_mullo_epi16(_mm_srli_epi16(taps, 11), _mm_set1_epi16(255)),
                                     _mm_set1_epi16(32));  // bytes 32 - fx, fx
    const __m128i fy = _mm_and_si128(_mm_srli_epi16(taps, 5), _mm_set1_epi16(0x3F));
    const __m128i gy = _mm_sub_epi16(_mm_set1_epi16(32), fy);
    const __m128i l0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s));
    const __m128i l1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + ss));
    __m128i top, bottom;
    if (!rows3) {
        top = _mm_shuffle_epi8(l0, pairs);
        bottom = _mm_shuffle_epi8(l1, pairs);
    } else {
        const __m128i l2 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 2 * ss));
        const __m128i row0 = _mm_add_epi8(pairs, _mm_set1_epi8(0x70));  // t = 1 -> bit 7 set
        const __m128i row1 = _mm_sub_epi8(pairs, _mm_set1_epi8(16));    // t = 0 -> negative
        top = _mm_or_si128(_mm_shuffle_epi8(l0, row0), _mm_shuffle_epi8(l1, row1));
        bottom = _mm_or_si128(_mm_shuffle_epi8(l1, row0), _mm_shuffle_epi8(l2, row1));
    }
    const __m128i ht = _mm_maddubs_epi16(top, wx);
    const __m128i hb = _mm_maddubs_epi16(bottom, wx);
    // (x + 512) >> 10 as ((x >> 9) + 1) >> 1, the last step by pavgw.
    const __m128i lo = _mm_srai_epi32(_mm_madd_epi16(_mm_unpacklo_epi16(ht, hb), _mm_unpacklo_epi16(gy, fy)), 9);
    const __m128i hi = _mm_srai_epi32(_mm_madd_epi16(_mm_unpackhi_epi16(ht, hb), _mm_unpackhi_epi16(gy, fy)), 9);
    const __m128i px = _mm_avg_epu16(_mm_packs_epi32(lo, hi), _mm_setzero_si128());
    _mm_storel_epi64(reinterpret_cast<__m128i*>(d), _mm_packus_epi16(px, px));
}

__attribute__((target("ssse3"))) void remap_ssse3(const RemapBuffers& f, const Plan& p) {
    RowPrefetch prefetch(f, p);
    for (int y = 0; y < f.height; ++y) {
        prefetch.before_row(y);
        const std::size_t i0 = static_cast<std::size_t>(y) * p.per_row;
        std::uint8_t* d = f.dst + static_cast<std::size_t>(y) * f.dstep;
        for (int b = 0; b < p.per_row; ++b) {
            const std::uint32_t blk = p.blocks[i0 + b];
            block_ssse3(window(f, blk), f.sstep, (blk & kRows3) != 0, p.taps + (i0 + b) * kBlock,
                        d + std::min(b * kBlock, f.width - kBlock));
        }
    }
    scalar_blocks(f, p);
}

// 16 bytes at lo into the low lane, 16 at hi into the high one.
__attribute__((target("avx2"))) inline __m256i load2(const std::uint8_t* hi, const std::uint8_t* lo) {
    return _mm256_loadu2_m128i(reinterpret_cast<const __m128i*>(hi), reinterpret_cast<const __m128i*>(lo));
}

// Two neighbouring blocks at once, one per 128-bit lane (vpshufb and the
// unpacks work within a lane): the same arithmetic as block_ssse3. A continuous
// frame only (the plan's offsets); block_ssse3 takes the blocks left at a row's
// end (the last one overlaps its neighbour when the width is not a multiple of 16).
__attribute__((target("avx2"))) void remap_avx2(const RemapBuffers& f, const Plan& p) {
    if (f.sstep != static_cast<std::size_t>(f.width)) {
        remap_ssse3(f, p);
        return;
    }
    const __m256i low5 = _mm256_set1_epi16(0x1F), low6 = _mm256_set1_epi16(0x3F);
    const __m256i dup = _mm256_set1_epi16(0x0101), one = _mm256_set1_epi16(0x0100);
    const __m256i k255 = _mm256_set1_epi16(255), k32 = _mm256_set1_epi16(32);
    const __m256i to_row0 = _mm256_set1_epi8(0x70), to_row1 = _mm256_set1_epi8(16);
    const __m256i zero = _mm256_setzero_si256();
    // Locals: the stores through uint8_t* would make the compiler reload fields.
    const std::uint8_t* const src = f.src;
    const std::size_t ss = f.sstep;
    const int per_row = p.per_row, width = f.width;
    const auto pairs_per_row = static_cast<std::size_t>(width / (2 * kBlock));
    const std::uint32_t* bo = p.blocks;
    const std::uint16_t* ta = p.taps;
    RowPrefetch prefetch(f, p);
    for (int y = 0; y < f.height; ++y, bo += per_row, ta += static_cast<std::size_t>(per_row) * kBlock) {
        prefetch.before_row(y);
        std::uint8_t* d = f.dst + static_cast<std::size_t>(y) * f.dstep;
        for (std::size_t k = 0; k < pairs_per_row; ++k) {
            const std::uint32_t ba = bo[2 * k], bb = bo[2 * k + 1];
            const std::uint8_t* sa = src + (ba & kOffsetMask);
            const std::uint8_t* sb = src + (bb & kOffsetMask);
            const __m256i taps = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ta + 2 * k * kBlock));
            const __m256i pairs = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_and_si256(taps, low5), dup), one);
            const __m256i wx = _mm256_add_epi16(_mm256_mullo_epi16(_mm256_srli_epi16(taps, 11), k255), k32);
            const __m256i fy = _mm256_and_si256(_mm256_srli_epi16(taps, 5), low6);
            const __m256i gy = _mm256_sub_epi16(k32, fy);
            const __m256i l0 = load2(sb, sa);
            const __m256i l1 = load2(sb + ss, sa + ss);
            // Always three rows, no branch (a two-row block's plan is valid for three):
            // a little more work per pair, no mispredictions where the kind changes.
            const __m256i l2 = load2(sb + 2 * ss, sa + 2 * ss);
            const __m256i row0 = _mm256_add_epi8(pairs, to_row0);
            const __m256i row1 = _mm256_sub_epi8(pairs, to_row1);
            const __m256i top = _mm256_or_si256(_mm256_shuffle_epi8(l0, row0), _mm256_shuffle_epi8(l1, row1));
            const __m256i bottom = _mm256_or_si256(_mm256_shuffle_epi8(l1, row0), _mm256_shuffle_epi8(l2, row1));
            const __m256i ht = _mm256_maddubs_epi16(top, wx);
            const __m256i hb = _mm256_maddubs_epi16(bottom, wx);
            const __m256i lo =
                _mm256_srai_epi32(_mm256_madd_epi16(_mm256_unpacklo_epi16(ht, hb), _mm256_unpacklo_epi16(gy, fy)), 9);
            const __m256i hi =
                _mm256_srai_epi32(_mm256_madd_epi16(_mm256_unpackhi_epi16(ht, hb), _mm256_unpackhi_epi16(gy, fy)), 9);
            const __m256i px = _mm256_avg_epu16(_mm256_packs_epi32(lo, hi), zero);
            // Each lane's 8 bytes are its low quadword: quadwords 0 and 2 into one store.
            const __m256i out = _mm256_permute4x64_epi64(_mm256_packus_epi16(px, px), 0x08);
            _mm_storeu_si128(reinterpret_cast<__m128i*>(d + k * 2 * kBlock),
                             _mm256_castsi256_si128(out));
        }
        for (int b = 2 * static_cast<int>(pairs_per_row); b < per_row; ++b)
            block_ssse3(src + (bo[b] & kOffsetMask), ss, (bo[b] & kRows3) != 0, ta + static_cast<std::size_t>(b) * kBlock,
                        d + std::min(b * kBlock, width - kBlock));
    }
    scalar_blocks(f, p);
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
    blocks_.assign(n, 0);
    taps_.assign(n * kBlock, 0);
    last_row_.assign(static_cast<std::size_t>(h), 2);  // scalar blocks' entries read rows 0..2
    first_row_ = 0;
    int first = h, last = 2;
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
            const std::size_t i = static_cast<std::size_t>(y) * blocks_per_row_ + b;
            if (reach - col > kWindow - 1 || *ymax - *ymin > 1) {
                scalar_blocks_.push_back(static_cast<std::uint32_t>(i));  // entry 0, taps 0: reads pixel 0
                continue;
            }
            int row = *ymin;
            bool rows3 = *ymax != *ymin;
            // A two-row block on the last pair of rows starts a row higher, so that
            // its three rows (the AVX2 path always reads three) exist.
            if (!rows3 && row + 2 > h - 1) --row, rows3 = true;
            blocks_[i] = static_cast<std::uint32_t>(row * w + col) | (rows3 ? kRows3 : 0U);
            for (int k = 0; k < kBlock; ++k) taps_[i * kBlock + k] = pack_tap(ex[k] - col, ey[k] - row, wx[k], wy[k]);
            first = std::min(first, row);
            last = std::max(last, row + 2);
        }
        last_row_[static_cast<std::size_t>(y)] = last;
    }
    first_row_ = scalar_blocks_.empty() ? first : 0;
}

bool FrameUndistorter::supported(Path path) {
    switch (path) {
    case Path::best:
    case Path::scalar:
        return true;
#if SEAMTRACK_REMAP_X86
    case Path::ssse3:
        __builtin_cpu_init();  // in case this runs before the static constructors that would call it
        return __builtin_cpu_supports("ssse3") != 0;
    case Path::avx2:
        __builtin_cpu_init();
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
    return static_cast<double>(scalar_blocks_.size()) / static_cast<double>(blocks_.size());
}

void FrameUndistorter::remap_scalar(const cv::Mat& raw, cv::Mat& out) const {
    const RemapBuffers f{raw.data, raw.step, out.data, out.step, raw.cols, raw.rows};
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
    const RemapBuffers f{raw.data, raw.step, out.data, out.step, raw.cols, raw.rows};
    const Plan p{blocks_.data(), taps_.data(), blocks_per_row_, &scalar_blocks_, &map1_, &map2_, last_row_.data(),
                 first_row_};
    if (path == Path::avx2)
        remap_avx2(f, p);
    else
        remap_ssse3(f, p);
#endif
    return out;
}

}  // namespace seamtrack::service
