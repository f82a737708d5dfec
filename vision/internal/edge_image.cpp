#include "vision/internal/edge_image.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace seamtrack::vision {

namespace {

// |gx| histogram, raw units. The 3x3 and 5x5 responses of an 8-bit level are at most
// 4 x 255 = 1020 (5x5: 48 x 255 / 16), so no count ever falls in the last bin and the
// quantiles are those of any longer histogram.
constexpr int kBins = 1024;
constexpr int kSubHists = 4;  // interleaved: consecutive pixels count into different words

#if defined(__SSE2__)
// |v| of eight int16 (the Sobel responses of an 8-bit level are far from -32768).
inline __m128i abs16(const short* p) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    return _mm_max_epi16(v, _mm_sub_epi16(_mm_setzero_si128(), v));
}
// Bit i set where pixel i of px[0, 16) passes the gx tests of EdgeImage::compute:
// |gx| >= ithr, |gx| >= its left neighbour's, |gx| > its right neighbour's (reads px[-1, 17)).
inline unsigned nms_bits16(const short* px, short ithr_minus_1) {
    const __m128i thr = _mm_set1_epi16(ithr_minus_1);
    auto tests8 = [&](const short* p) {  // the tests of p[0, 8) as 16-bit masks
        const __m128i a = abs16(p), l = abs16(p - 1), r = abs16(p + 1);
        return _mm_andnot_si128(_mm_cmpgt_epi16(l, a), _mm_and_si128(_mm_cmpgt_epi16(a, thr), _mm_cmpgt_epi16(a, r)));
    };
    return static_cast<unsigned>(_mm_movemask_epi8(_mm_packs_epi16(tests8(px), tests8(px + 8))));
}
#endif

}  // namespace

float EdgeImage::direction(const EdgePixel& p) { return std::atan2(p.gy, p.gx); }

void EdgeImage::sobel3_gx(const cv::Mat& gray, const std::vector<std::pair<int, int>>& bands, int hist_step) {
    // cv::Sobel(gray, gx, CV_16S, 1, 0, 3, 1, 0, BORDER_REPLICATE): [-1 0 1] across, [1 2 1] down.
    // Only where it is read: every column of the histogram's rows, the bands (and
    // their neighbours for the suppression) of the others.
    const int rows = gray.rows, cols = gray.cols;
    gx_.create(rows, cols, CV_16S);
    auto span = [&](int y, int x0, int x1) {  // columns [x0, x1), 1 <= x0, x1 <= cols - 1
        const std::uint8_t* a = gray.ptr<std::uint8_t>(y - 1);
        const std::uint8_t* b = gray.ptr<std::uint8_t>(y);
        const std::uint8_t* c = gray.ptr<std::uint8_t>(y + 1);
        short* o = gx_.ptr<short>(y);
        for (int x = x0; x < x1; ++x)
            o[x] = static_cast<short>((a[x + 1] - a[x - 1]) + 2 * (b[x + 1] - b[x - 1]) + (c[x + 1] - c[x - 1]));
    };
    auto edge_column = [&](int y, int x, int xl, int xr) {  // a border column, replicated
        const std::uint8_t* a = gray.ptr<std::uint8_t>(y - 1);
        const std::uint8_t* b = gray.ptr<std::uint8_t>(y);
        const std::uint8_t* c = gray.ptr<std::uint8_t>(y + 1);
        gx_.ptr<short>(y)[x] = static_cast<short>((a[xr] - a[xl]) + 2 * (b[xr] - b[xl]) + (c[xr] - c[xl]));
    };
    for (int y = 1; y + 1 < rows; ++y) {
        if (y % hist_step == 1) {
            span(y, 1, cols - 1);
        } else {
            for (const auto& [bx0, bx1] : bands) {
                const int xa = std::max(1, bx0), xb = std::min(cols - 1, bx1);
                if (xa < xb) span(y, std::max(1, xa - 1), std::min(cols - 1, xb + 1));
            }
        }
        edge_column(y, 0, 0, 1);
        edge_column(y, cols - 1, cols - 2, cols - 1);
    }
}

void EdgeImage::compute(const cv::Mat& gray, double scale, const EdgeOptions& opt) {
    full_band_.assign(1, {1, gray.cols - 1});
    compute(gray, scale, opt, full_band_);
}

void EdgeImage::compute(const cv::Mat& gray, double scale, const EdgeOptions& opt,
                        const std::vector<std::pair<int, int>>& bands) {
    scale_ = scale;
    // Eqs 2-3: 3x3 Sobel; /4 keeps the response in grey levels per pixel.
    // ksize 5 smooths direction noise on the small coarse level; 1/16 rescales it to the 3x3 range
    // (the 5x5 kernel's response to a ramp is 16x the 3x3 one's).
    // The 3x3 responses are small integers: computed here, gx for the whole level and gy
    // only at the pixels that pass the gx tests (the same values cv::Sobel gives).
    const bool sobel3 = opt.ksize == 3 && gray.rows >= 3 && gray.cols >= 3;
    const int hist_step = sobel3 ? std::max(2, opt.hist_row_step) : 2;
    if (sobel3) {
        sobel3_gx(gray, bands, hist_step);
    } else {
        const double ks = opt.ksize == 5 ? 1.0 / 16.0 : 1.0;
        cv::Sobel(gray, gx_, CV_16S, 1, 0, opt.ksize, ks, 0, cv::BORDER_REPLICATE);
        cv::Sobel(gray, gy_, CV_16S, 0, 1, opt.ksize, ks, 0, cv::BORDER_REPLICATE);
    }
    const int rows = gray.rows, cols = gray.cols;

    // Amplitude quantile from a histogram of |gx| (the lines are near-vertical,
    // so their energy is in gx): a threshold that adapts to contrast and texture.
    // (Every other row, or every fourth while tracking: the quantile of ~25-50k samples
    // is as good as of 100k.)
    // Histogram in raw units (a quarter grey level per bin for 3x3).
    // Counted in kSubHists interleaved histograms (bin b of sub-histogram s at b * kSubHists + s),
    // so that a run of equal values does not wait on its own increments; a bin's count is
    // the sum of its kSubHists words.
    hist_.assign(static_cast<size_t>(kBins) * kSubHists, 0);
    std::uint64_t total = 0;
    auto bin = [](short v) { return std::min(kBins - 1, std::abs(static_cast<int>(v))) * kSubHists; };
    for (int y = 1; y < rows - 1; y += hist_step) {
        const short* px = gx_.ptr<short>(y);
        std::uint32_t* h = hist_.data();
        int x = 1;
#if defined(__SSE2__)
        // Eight at a time: |gx| clamped to the last bin (an unsigned min: |-32768| is
        // 0x8000), times kSubHists, then one increment each.
        static_assert(kSubHists == 4, "the shift by 2 below is the multiplication by kSubHists");
        const __m128i last = _mm_set1_epi16(kBins - 1);
        alignas(16) std::uint16_t b8[8];
        for (; x + 8 <= cols - 1; x += 8) {
            const __m128i a = abs16(px + x);
            const __m128i c = _mm_sub_epi16(a, _mm_subs_epu16(a, last));
            _mm_store_si128(reinterpret_cast<__m128i*>(b8), _mm_slli_epi16(c, 2));
            for (int s = 0; s < 8; ++s) ++h[b8[s] + (s & (kSubHists - 1))];
        }
#endif
        for (; x + kSubHists <= cols - 1; x += kSubHists)
            for (int s = 0; s < kSubHists; ++s) ++h[bin(px[x + s]) + s];
        for (; x < cols - 1; ++x) ++h[bin(px[x])];
        total += static_cast<std::uint64_t>(cols - 2);
    }
    total = std::max<std::uint64_t>(total, 1);
    auto quantile = [&](double share) {
        std::uint64_t acc = 0;
        int q = 0;
        for (; q < kBins - 1; ++q) {
            const std::uint32_t* h = &hist_[static_cast<size_t>(q) * kSubHists];
            acc += (h[0] + h[1]) + (h[2] + h[3]);
            if (acc >= share * total) break;
        }
        return q * 0.25f;  // the bin's lower edge: a pixel at the quantile passes
    };
    scale_gx_ = quantile(0.5) + 0.125f;
    threshold_ = std::max(quantile(opt.keep_quantile), opt.noise_mult * scale_gx_);

    pixels_.clear();
    row_start_.assign(static_cast<size_t>(rows) + 1, 0);
    const float inv = static_cast<float>(1.0 / scale);
    const float off = 0.5f * inv - 0.5f;
    const float thr4 = threshold_ * 4.0f;
    // |gx| >= thr4 as an integer test: |gx| is an integer, exact in float.
    const int ithr = static_cast<int>(std::ceil(thr4));
    mask_.resize(static_cast<size_t>(cols));
    row_px_.resize(static_cast<size_t>(cols));  // at most one candidate per column of a band
    for (int y = 0; y < rows; ++y) {
        row_start_[y] = static_cast<std::uint32_t>(pixels_.size());
        if (y == 0 || y == rows - 1) continue;
        const short* px = gx_.ptr<short>(y);
        const short* py = sobel3 ? nullptr : gy_.ptr<short>(y);
        const std::uint8_t* g0 = gray.ptr<std::uint8_t>(y - 1);
        const std::uint8_t* g2 = gray.ptr<std::uint8_t>(y + 1);
        for (const auto& [bx0, bx1] : bands) {
            const int xa = std::max(1, bx0), xb = std::min(cols - 1, bx1);
            if (xa >= xb) continue;
            // A pixel that passed the gx tests (threshold, non-maximum suppression across
            // the line): its gy, the direction gate, the edge pixel.
            // Written to the row buffer unconditionally, kept when it passes the gate (a
            // branch on the gate mispredicts on texture); appended to pixels_ per band.
            EdgePixel* rp = row_px_.data();
            int nr = 0;
            const float yf = y * inv + off;
            auto candidate = [&](int x) {
                const float ax = std::abs(static_cast<float>(px[x]));
                const int gyi = sobel3 ? (g2[x - 1] + 2 * g2[x] + g2[x + 1]) - (g0[x - 1] + 2 * g0[x] + g0[x + 1])
                                       : static_cast<int>(py[x]);
                const float ay = std::abs(static_cast<float>(gyi));
                const float gxv = px[x] * 0.25f, gyv = static_cast<float>(gyi) * 0.25f;
                rp[nr] = EdgePixel{x * inv + off, yf, gxv, gyv, 0.0f};
                nr += ay > opt.max_abs_tan * ax ? 0 : 1;
            };
            int x = xa;
#if defined(__SSE2__)
            // 16 pixels' gx tests at once into a bit mask, then only its set bits, in
            // order (most pixels fail: a branch per pixel mispredicts on texture).
            // (3x3 and 5x5 only: their |gx| on 8-bit levels is at most 1020, so int16 |v| is exact.)
            if (opt.horizontal_nms && (opt.ksize == 3 || opt.ksize == 5) && ithr > -32768 && ithr <= 32767) {
                const auto t1 = static_cast<short>(ithr - 1);
                for (; x + 16 <= xb; x += 16)
                    for (unsigned bits = nms_bits16(px + x, t1); bits != 0; bits &= bits - 1)
                        candidate(x + __builtin_ctz(bits));
            }
#endif
            // The gx tests for the rest of the band, branch-free (it vectorises); then
            // only the candidates.
            std::uint8_t* mk = mask_.data();
            if (opt.horizontal_nms) {
                for (int xi = x; xi < xb; ++xi) {
                    const int a = std::abs(static_cast<int>(px[xi]));
                    const int l = std::abs(static_cast<int>(px[xi - 1]));
                    const int r = std::abs(static_cast<int>(px[xi + 1]));
                    mk[xi] = static_cast<std::uint8_t>((a >= ithr) & (a >= l) & (a > r));
                }
            } else {
                for (int xi = x; xi < xb; ++xi)
                    mk[xi] = static_cast<std::uint8_t>(std::abs(static_cast<int>(px[xi])) >= ithr);
            }
            for (; x < xb; ++x)
                if (mk[x]) candidate(x);
            for (int k = 0; k < nr; ++k) rp[k].amp = std::sqrt(rp[k].gx * rp[k].gx + rp[k].gy * rp[k].gy);  // kept ones only
            pixels_.insert(pixels_.end(), rp, rp + nr);
        }
    }
    row_start_[rows] = static_cast<std::uint32_t>(pixels_.size());
}

}  // namespace seamtrack::vision
