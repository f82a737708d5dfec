#include "vision/internal/edge_image.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace seamtrack::vision {

float EdgeImage::direction(const EdgePixel& p) { return std::atan2(p.gy, p.gx); }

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
    const double ks = opt.ksize == 5 ? 1.0 / 16.0 : 1.0;
    cv::Sobel(gray, gx_, CV_16S, 1, 0, opt.ksize, ks, 0, cv::BORDER_REPLICATE);
    cv::Sobel(gray, gy_, CV_16S, 0, 1, opt.ksize, ks, 0, cv::BORDER_REPLICATE);
    const int rows = gray.rows, cols = gray.cols;

    // Amplitude quantile from a histogram of |gx| (the lines are near-vertical,
    // so their energy is in gx): a threshold that adapts to contrast and texture.
    // (Every other row: the quantile of ~50k samples is as good as of 100k.)
    // Histogram in raw units (a quarter grey level per bin for 3x3).
    constexpr int kBins = 4096;
    hist_.assign(kBins, 0);
    std::uint64_t total = 0;
    for (int y = 1; y < rows - 1; y += 2) {
        const short* px = gx_.ptr<short>(y);
        for (int x = 1; x < cols - 1; ++x) ++hist_[std::min(kBins - 1, std::abs(static_cast<int>(px[x])))];
        total += static_cast<std::uint64_t>(cols - 2);
    }
    total = std::max<std::uint64_t>(total, 1);
    auto quantile = [&](double share) {
        std::uint64_t acc = 0;
        int q = 0;
        for (; q < kBins - 1; ++q) {
            acc += hist_[q];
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
    for (int y = 0; y < rows; ++y) {
        row_start_[y] = static_cast<std::uint32_t>(pixels_.size());
        if (y == 0 || y == rows - 1) continue;
        const short* px = gx_.ptr<short>(y);
        const short* py = gy_.ptr<short>(y);
        for (const auto& [bx0, bx1] : bands)
        for (int x = std::max(1, bx0); x < std::min(cols - 1, bx1); ++x) {
            const float ax = std::abs(static_cast<float>(px[x]));
            if (ax < thr4) continue;
            const float ay = std::abs(static_cast<float>(py[x]));
            if (ay > opt.max_abs_tan * ax) continue;
            // Non-maximum suppression across the (near-vertical) edge, same sign only.
            if (opt.horizontal_nms) {
                const float l = std::abs(static_cast<float>(px[x - 1]));
                const float r = std::abs(static_cast<float>(px[x + 1]));
                if (ax < l || ax <= r) continue;
            }
            const float gxv = px[x] * 0.25f, gyv = py[x] * 0.25f;
            pixels_.push_back(EdgePixel{x * inv + off, y * inv + off, gxv, gyv, std::sqrt(gxv * gxv + gyv * gyv)});
        }
    }
    row_start_[rows] = static_cast<std::uint32_t>(pixels_.size());
}

}  // namespace seamtrack::vision
