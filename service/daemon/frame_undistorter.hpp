// Removes the lens distortion of a raw camera frame before the engine sees it:
// the engine's line model (eq 1) and its millimetres hold for a pinhole, and
// with k1 = -0.25 at 768x576 a line near the image border bends by several
// pixels. The maps are made once from the geometry (cv::initUndistortRectifyMap
// onto the pinhole focal_px, cx, cy: the same camera matrix on both sides, the
// CV_16SC2 fixed-point form: source pixel and a 1/32-pixel fraction in x and y).
//
// Each frame is then resampled bilinearly by this class's own remap, not
// cv::remap (Debian's OpenCV 4.6 took 1.45-1.6 ms of CPU per 768x576 frame).
// Per output pixel: out = (sum of the 4 source pixels times (32-fx or fx) times
// (32-fy or fy) + 512) >> 10, every tap's coordinates clamped into the frame
// (BORDER_REPLICATE). That is the integer arithmetic of cv::remap INTER_LINEAR
// with these maps (its 15-bit weights are exactly 32x these 10-bit ones, same
// rounding), and the output is byte-identical to it
// (tests/unit/frame_undistorter_test.cpp).
// At construction the maps are compiled into a plan of 8-pixel blocks: each
// block's source pixels lie within 16 columns and 3 rows, so its four
// neighbours are gathered with byte shuffles (SSSE3, or AVX2 two blocks at a
// time, chosen at run time from the CPU) from 16-byte row loads; 2.5 bytes of
// plan per pixel are streamed each frame and the source rows are prefetched
// ahead. Blocks that do not fit (a strong lens near the corners) are computed
// pixel by pixel from the maps, as is every pixel on the scalar path, which the
// test forces to check that the paths give the same bytes. About 0.14 ms of CPU
// per 768x576 frame on the reference machine with AVX2, 0.28 ms with SSSE3 only,
// against 1.6 ms for cv::remap in the same run (seam_bench BM_Undistort,
// docs/performance.md). No threads; no allocation but the returned frame.
//
// With every coefficient 0 there are no maps and apply() is never called: the
// frames reach the engine untouched, bit for bit.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "vision/camera_geometry.hpp"

namespace seamtrack::service {

class FrameUndistorter {
public:
    // How apply() resamples: best = the fastest path this CPU runs (AVX2, else
    // SSSE3, else scalar). The others are for the tests and the benchmark.
    enum class Path { best, scalar, ssse3, avx2 };

    explicit FrameUndistorter(const vision::CameraGeometry& geometry);
    // False when the geometry has no distortion: frames pass as they are.
    bool active() const { return !map1_.empty(); }
    // The undistorted frame (CV_8UC1, the geometry's size) in a new buffer: the
    // caller may keep the result (the snapshot does) while the next frame is
    // corrected. A frame that is not CV_8UC1 of the geometry's size is resampled
    // by cv::remap with the same maps (same result, slower).
    cv::Mat apply(const cv::Mat& raw) const { return apply(raw, Path::best); }
    // The same with a given path; throws std::invalid_argument if this CPU
    // cannot run it (supported()).
    cv::Mat apply(const cv::Mat& raw, Path path) const;

    static bool supported(Path path);
    // The path `best` resolves to on this CPU.
    static Path best_path();
    static const char* name(Path path);
    // Share of the plan's 8-pixel blocks computed pixel by pixel (0 when inactive).
    double scalar_block_fraction() const;

private:
    void build_plan();
    void remap_scalar(const cv::Mat& raw, cv::Mat& out) const;

    cv::Mat map1_, map2_;  // CV_16SC2 source pixel, CV_16UC1 fraction index (fy * 32 + fx)
    // One entry per 8-pixel block, row by row, the last block of a row ending at
    // the row's end (it overlaps the one before when the width is not a multiple
    // of 8): the offset of its window (first row x width + first column) and
    // whether it reads 2 or 3 rows (kRows3 in the .cpp).
    std::vector<std::uint32_t> blocks_;
    // 8 per block, one per pixel: its column and row in the block's window, its
    // x and y fractions (pack_tap in the .cpp).
    std::vector<std::uint16_t> taps_;
    int blocks_per_row_ = 0;
    std::vector<std::uint32_t> scalar_blocks_;  // indices of the blocks computed pixel by pixel
    // Per output row, the last source row that it or any row above it reads; the
    // first source row any block reads (for the prefetch).
    std::vector<int> last_row_;
    int first_row_ = 0;
};

}  // namespace seamtrack::service
