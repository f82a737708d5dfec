// Sobel edge amplitude and direction (paper eqs 2-5) and the compacted list
// of edge pixels every later stage works on.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace seamtrack::vision {

struct EdgePixel {
    float x, y;     // full-resolution image coordinates of the pixel centre
    float gx, gy;   // Sobel responses (eqs 2-3), per level pixel
    float amp;      // eq 4: sqrt(gx^2 + gy^2)
};

struct EdgeOptions {
    // The threshold adapts to the frame: no absolute grey-level floor. It is the larger of
    // an amplitude quantile and a multiple of the frame's robust gradient scale (the median
    // |gx|, i.e. noise plus fine texture), so a dim, noisy or blurred frame keeps its faint
    // lines while a textured one keeps only what stands out of its texture.
    float noise_mult = 3.5f;       // threshold >= this x median |gx|
    float keep_quantile = 0.80f;   // keep pixels above this amplitude quantile...
    float max_abs_tan = 1.2f;      // ...whose iso-line slope |dx/dy| is at most this (near-vertical lines)
    bool horizontal_nms = true;    // thin edges to one pixel across the line
    int ksize = 3;                 // Sobel aperture (3 or 5); responses are normalised to grey levels per 2 px
    int hist_row_step = 2;         // the amplitude histogram reads rows 1, 1 + step, ... (3x3 only)
};

// Edge pixels of one pyramid level. `scale` = level size / full size (1, 1/2, 1/4):
// coordinates are mapped back to full resolution, x_full = (x_level + 0.5)/scale - 0.5.
class EdgeImage {
public:
    // gray: CV_8UC1. Reuses its buffers between calls (no per-frame allocation once warm).
    void compute(const cv::Mat& gray, double scale, const EdgeOptions& opt);
    // The same, keeping only pixels inside the given column bands [x0, x1) of the level
    // (a tracker's prediction: the lines are known to within a few pixels). The threshold
    // still comes from the whole frame, so it does not depend on the bands.
    void compute(const cv::Mat& gray, double scale, const EdgeOptions& opt,
                 const std::vector<std::pair<int, int>>& bands);

    const std::vector<EdgePixel>& pixels() const { return pixels_; }
    double scale() const { return scale_; }
    float threshold() const { return threshold_; }
    float gradient_scale() const { return scale_gx_; }  // median |gx| of the frame, grey levels
    // Index of the first pixel of each level row in pixels() (size rows+1).
    const std::vector<std::uint32_t>& row_start() const { return row_start_; }

    // Eq 5: gradient direction in radians, atan2(gy, gx).
    static float direction(const EdgePixel& p);

private:
    // gx_ of a CV_8UC1 level with the 3x3 kernel (BORDER_REPLICATE), as cv::Sobel gives it,
    // where compute() reads it: all of the histogram's rows, the bands of the others.
    void sobel3_gx(const cv::Mat& gray, const std::vector<std::pair<int, int>>& bands, int hist_step);
    // Sobel responses, raw units. 3x3: gx_ only where sobel3_gx() says (gy is computed
    // per candidate pixel); 5x5: both, everywhere.
    cv::Mat gx_, gy_;
    std::vector<std::uint8_t> mask_;
    std::vector<EdgePixel> pixels_;
    std::vector<EdgePixel> row_px_;  // compute(): one band row's candidates
    std::vector<std::uint32_t> row_start_;
    std::vector<std::uint32_t> hist_;
    std::vector<std::pair<int, int>> full_band_;
    double scale_ = 1.0;
    float threshold_ = 0;
    float scale_gx_ = 0;
};

}  // namespace seamtrack::vision
