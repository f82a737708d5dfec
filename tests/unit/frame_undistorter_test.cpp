// The service's own bilinear remap (service/daemon/frame_undistorter.hpp): every
// path this CPU runs (scalar, SSSE3, AVX2) gives the same bytes, and they are
// those of cv::remap INTER_LINEAR + BORDER_REPLICATE with the same fixed-point
// maps, on several lenses and frame sizes (odd widths, a frame too small for the
// block plan, lenses whose corners read outside the frame or do not fit a block).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "service/daemon/frame_undistorter.hpp"

namespace {

using seamtrack::service::FrameUndistorter;
using seamtrack::vision::CameraGeometry;
using Path = FrameUndistorter::Path;

struct Lens {
    const char* name;
    double focal_scale;  // x 900 px at 768 wide
    double k1, k2, p1, p2, k3;
};

// The benchmark's and calibration tests' lens; a pincushion (its corners read
// far outside the frame: the replicated border); a wide-angle barrel with
// tangential terms (blocks near the corners that need more than 16 columns or 3
// rows: the scalar blocks); a wide-angle pincushion (both, side by side).
const Lens kLenses[] = {
    {"barrel k1=-0.25", 1.0, -0.25, 0.06, 0.0006, -0.0004, 0.0},
    {"pincushion k1=+0.30", 1.0, 0.30, 0.10, -0.002, 0.003, 0.0},
    {"wide barrel k1=-0.5", 0.6, -0.5, 0.2, 0.004, -0.003, -0.02},
    {"wide pincushion k1=+0.4", 0.5, 0.4, 0.0, 0.004, -0.003, 0.0},
};

CameraGeometry camera(int w, int h, const Lens& l) {
    CameraGeometry g;
    g.width = w, g.height = h;
    g.focal_px = 900.0 * l.focal_scale * w / 768.0, g.cx = (w - 1) / 2.0 + 7.8, g.cy = (h - 1) / 2.0 - 6.9;
    g.k1 = l.k1, g.k2 = l.k2, g.p1 = l.p1, g.p2 = l.p2, g.k3 = l.k3;
    return g;
}

// cv::remap with the maps FrameUndistorter makes (the same call).
cv::Mat opencv_remap(const CameraGeometry& g, const cv::Mat& raw, cv::Mat* map1 = nullptr) {
    const cv::Matx33d k(g.focal_px, 0, g.cx, 0, g.focal_px, g.cy, 0, 0, 1);
    const cv::Matx<double, 1, 5> d(g.k1, g.k2, g.p1, g.p2, g.k3);
    cv::Mat m1, m2, out;
    cv::initUndistortRectifyMap(k, d, cv::noArray(), k, cv::Size(g.width, g.height), CV_16SC2, m1, m2);
    cv::remap(raw, out, m1, m2, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    if (map1) *map1 = m1;
    return out;
}

// Random bytes (every neighbour pair differs: any wrong tap shows), with a few
// saturated and black patches (the rounding at the ends of the range).
cv::Mat test_frame(int w, int h, unsigned seed) {
    cv::Mat m(h, w, CV_8UC1);
    cv::RNG rng(seed);
    rng.fill(m, cv::RNG::UNIFORM, 0, 256);
    cv::rectangle(m, cv::Rect(0, 0, w / 5, h / 6), cv::Scalar(255), -1);
    cv::rectangle(m, cv::Rect(w - w / 4, h - h / 5, w / 4, h / 5), cv::Scalar(0), -1);
    return m;
}

std::vector<Path> simd_paths() {
    std::vector<Path> p;
    for (Path q : {Path::ssse3, Path::avx2})
        if (FrameUndistorter::supported(q)) p.push_back(q);
    return p;
}

int max_abs_diff(const cv::Mat& a, const cv::Mat& b) {
    cv::Mat d;
    cv::absdiff(a, b, d);
    double mx = 0;
    cv::minMaxLoc(d, nullptr, &mx);
    return static_cast<int>(mx);
}

bool same_bytes(const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

TEST(FrameUndistorter, EveryPathGivesTheBytesOfCvRemapOnEveryLensAndSize) {
    std::printf("SIMD paths on this CPU:");
    for (Path p : simd_paths()) std::printf(" %s", FrameUndistorter::name(p));
    std::printf(" (best: %s)\n", FrameUndistorter::name(FrameUndistorter::best_path()));
    const cv::Size sizes[] = {{640, 480}, {768, 576}, {1280, 1024}, {701, 533}, {17, 5}, {13, 9}};
    unsigned seed = 1;
    for (const Lens& lens : kLenses)
        for (const cv::Size s : sizes) {
            SCOPED_TRACE(std::string(lens.name) + " " + std::to_string(s.width) + "x" + std::to_string(s.height));
            const CameraGeometry g = camera(s.width, s.height, lens);
            const FrameUndistorter u(g);
            ASSERT_TRUE(u.active());
            const cv::Mat raw = test_frame(s.width, s.height, seed++);
            const cv::Mat scalar = u.apply(raw, Path::scalar);
            ASSERT_EQ(scalar.type(), CV_8UC1);
            ASSERT_EQ(scalar.size(), s);
            for (Path p : simd_paths()) {
                SCOPED_TRACE(FrameUndistorter::name(p));
                EXPECT_TRUE(same_bytes(u.apply(raw, p), scalar));
            }
            EXPECT_TRUE(same_bytes(u.apply(raw), scalar));
            // cv::remap's 8-bit bilinear weights are 15-bit: (32 - fx)(32 - fy) x 32 and
            // so on, exact multiples of ours, with the same rounding (+ 2^14 >> 15): the
            // same bytes (seen on OpenCV 4.6). The requirement is 1 grey level, in case
            // another OpenCV rounds its weight table differently.
            const cv::Mat ref = opencv_remap(g, raw);
            const int differ = cv::countNonZero(scalar != ref);
            EXPECT_LE(max_abs_diff(scalar, ref), 1);
            EXPECT_EQ(differ, 0) << "pixels that differ from cv::remap";
            if (s.width == 768 || s.width == 701)
                std::printf("  %-24s %4dx%-4d scalar blocks %.2f%%, differ from cv::remap: %d px\n", lens.name,
                            s.width, s.height, 100.0 * u.scalar_block_fraction(), differ);
        }
}

TEST(FrameUndistorter, TheTestLensesCoverTheReplicatedBorderAndTheScalarBlocks) {
    // Without these the test above would not exercise what it claims to.
    for (const Lens& lens : kLenses) {
        const CameraGeometry g = camera(768, 576, lens);
        const cv::Mat raw = test_frame(768, 576, 7);
        cv::Mat m1;
        opencv_remap(g, raw, &m1);
        int outside = 0;
        for (int y = 0; y < m1.rows; ++y)
            for (int x = 0; x < m1.cols; ++x) {
                const cv::Vec2s p = m1.at<cv::Vec2s>(y, x);
                if (p[0] < 0 || p[1] < 0 || p[0] >= m1.cols - 1 || p[1] >= m1.rows - 1) ++outside;
            }
        const FrameUndistorter u(g);
        std::printf("  %-24s pixels reading outside the frame %d, scalar blocks %.2f%%\n", lens.name, outside,
                    100.0 * u.scalar_block_fraction());
        if (lens.k1 > 0) {
            EXPECT_GT(outside, 10000) << lens.name;
        }
        if (lens.focal_scale < 1) {
            EXPECT_GT(u.scalar_block_fraction(), 0.005) << lens.name;
        } else {
            EXPECT_EQ(u.scalar_block_fraction(), 0.0) << lens.name;  // all SIMD on the benchmark's lens
        }
    }
}

TEST(FrameUndistorter, ReplicatesTheBorderLikeCvRemapOnAConstantEdge) {
    // Pincushion: the output's corners come from outside the frame, where
    // BORDER_REPLICATE repeats the edge pixels. A frame whose border rows and
    // columns are one grey: those output pixels are exactly that grey.
    const CameraGeometry g = camera(768, 576, kLenses[1]);
    cv::Mat raw = test_frame(768, 576, 11);
    raw.row(0).setTo(77), raw.row(575).setTo(77), raw.col(0).setTo(77), raw.col(767).setTo(77);
    const FrameUndistorter u(g);
    const cv::Mat ref = opencv_remap(g, raw);
    for (Path p : {Path::scalar, Path::best}) {
        const cv::Mat out = u.apply(raw, p);
        EXPECT_EQ(out.at<std::uint8_t>(0, 0), 77);
        EXPECT_EQ(out.at<std::uint8_t>(575, 767), 77);
        EXPECT_EQ(out.at<std::uint8_t>(0, 767), 77);
        EXPECT_EQ(out.at<std::uint8_t>(575, 0), 77);
        EXPECT_TRUE(same_bytes(out, ref));
    }
}

TEST(FrameUndistorter, TakesAFrameWithPaddedRowsAndKeepsEveryResult) {
    const CameraGeometry g = camera(701, 533, kLenses[0]);
    const FrameUndistorter u(g);
    const cv::Mat big = test_frame(740, 540, 3);
    const cv::Mat roi = big(cv::Rect(21, 4, 701, 533));  // step 740, not continuous
    ASSERT_FALSE(roi.isContinuous());
    const cv::Mat a = u.apply(roi), b = u.apply(roi.clone());
    EXPECT_TRUE(same_bytes(a, b));
    EXPECT_TRUE(same_bytes(u.apply(roi, Path::scalar), a));
    // Each call returns its own buffer: the caller may keep a frame.
    EXPECT_NE(a.data, b.data);
    EXPECT_TRUE(a.isContinuous());
}

TEST(FrameUndistorter, ReadsNothingOutsideAFrameOfExactlyItsSize) {
    // cv::Mat's own buffers are padded; this one ends at the last pixel, so the
    // asan preset sees any 16-byte load past it (the wide pincushion reads the
    // last rows and columns, the scalar blocks' placeholders the first).
    for (const Lens& lens : {kLenses[1], kLenses[3]})
        for (const cv::Size s : {cv::Size(768, 576), cv::Size(701, 533), cv::Size(17, 5)}) {
            const CameraGeometry g = camera(s.width, s.height, lens);
            const FrameUndistorter u(g);
            const cv::Mat ref = test_frame(s.width, s.height, 21);
            std::vector<std::uint8_t> exact(ref.datastart, ref.dataend);
            const cv::Mat raw(s, CV_8UC1, exact.data());
            for (Path p : simd_paths()) EXPECT_TRUE(same_bytes(u.apply(raw, p), u.apply(ref, Path::scalar)));
        }
}

TEST(FrameUndistorter, AFrameOfAnotherSizeOrTypeGoesThroughCvRemap) {
    const CameraGeometry g = camera(640, 480, kLenses[0]);
    const FrameUndistorter u(g);
    const cv::Mat small = test_frame(600, 450, 5);
    const cv::Mat out = u.apply(small);
    EXPECT_EQ(out.size(), cv::Size(640, 480));  // the maps' size, as cv::remap gives
    EXPECT_TRUE(same_bytes(out, opencv_remap(g, small)));
    cv::Mat color;
    cv::cvtColor(test_frame(640, 480, 6), color, cv::COLOR_GRAY2BGR);
    EXPECT_EQ(u.apply(color).type(), CV_8UC3);
}

TEST(FrameUndistorter, RefusesAPathThisCpuCannotRun) {
    const FrameUndistorter u(camera(640, 480, kLenses[0]));
    const cv::Mat raw = test_frame(640, 480, 8);
    for (Path p : {Path::ssse3, Path::avx2}) {
        if (!FrameUndistorter::supported(p)) {
            EXPECT_THROW(u.apply(raw, p), std::invalid_argument);
        }
    }
    EXPECT_TRUE(FrameUndistorter::supported(Path::scalar));
    EXPECT_TRUE(FrameUndistorter::supported(Path::best));
}

}  // namespace
