// `seamtrack calibrate`'s work (tools/calibrate_command.cpp is its command
// line): checkerboard corners in every view (findChessboardCorners +
// cornerSubPix), the intrinsics and lens distortion from all of them
// (calibrateCamera: k1, k2, p1, p2, k3), and the camera's pose above the plate
// from one view of the board lying flat on it (solvePnP): height, pitch, roll
// and yaw as vision/camera_pose.hpp defines them. What the engine cannot use is
// refused with one line (CalibrationRefused), which the tool turns into exit 2.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "vision/camera_geometry.hpp"

namespace seamtrack::service {

// A refusal: bad input for calibration (no board, too few views, a poor fit, a
// mount the line model cannot describe). An invalid_argument, so the tool exits 2.
class CalibrationRefused : public std::invalid_argument {
public:
    using std::invalid_argument::invalid_argument;
};

struct CalibrationOptions {
    int cols = 9, rows = 6;  // inner corners
    double square_mm = 20.0;
    std::size_t plate_view = 0;  // which view has the board lying flat on the plate
    std::size_t min_views = 5;   // calibrateCamera's 9 unknowns need the board at several tilts
    double max_rms_px = 1.0;     // above: refused (corners mis-detected, board not flat, lens not in focus)
    // Mount limits the engine's model accepts: its rows are lines of equal depth
    // on the plate (no roll), and its offsets are across the camera's own axis (yaw
    // = a heading bias, and a lateral shift of Z sin yaw at the torch row).
    double max_roll_deg = 1.0;
    double max_yaw_deg = 2.0;
    // Called before each view's corners are searched (done of total) and before the fit (total of total).
    std::function<void(std::size_t done, std::size_t total, const std::string& what)> progress;
};

struct CalibrationView {
    std::string name;  // the file name, for messages and the report
    cv::Mat gray;      // CV_8UC1
};

struct ViewResidual {
    std::string name;
    std::vector<cv::Point2f> corners;      // detected, sub-pixel
    std::vector<cv::Point2f> reprojected;  // by the fitted camera and this view's pose
    double rms_px = 0;
};

struct CalibrationResult {
    int width = 0, height = 0;
    double fx = 0, fy = 0;                // free aspect fit (reported)
    double focal_px = 0, cx = 0, cy = 0;  // square-pixel fit: what the geometry uses
    std::array<double, 5> dist{};         // k1, k2, p1, p2, k3 of the square-pixel fit
    double height_mm = 0, pitch_deg = 0, roll_deg = 0, yaw_deg = 0;
    double rms_px = 0;  // reprojection RMS over all corners of all views
    std::size_t plate_view = 0;
    std::vector<ViewResidual> views;

    // The geometry block of the configuration (frame size from the images).
    vision::CameraGeometry geometry() const;
};

// Throws CalibrationRefused (one line) when: a view has no board (naming it),
// fewer than min_views views, views of different sizes, RMS above max_rms_px,
// or a pose beyond the mount limits (saying how far to correct the mount).
CalibrationResult calibrate(const std::vector<CalibrationView>& views, const CalibrationOptions& options);

// One JSON line: focal_px, fx, fy, cx, cy, dist, height_mm, pitch_deg, roll_deg,
// yaw_deg, rms_px, views.
std::string calibration_json(const CalibrationResult& r);

// The report in `dir` (created): report.json (the line above plus the error per
// view), report.txt (the same for people) and one PNG per view with the
// detected corners and their residual vectors magnified `magnify` times.
void write_calibration_report(const CalibrationResult& r, const std::vector<CalibrationView>& views,
                              const std::string& dir, double magnify = 50.0);

// A printable board: `cols` x `rows` inner corners of `square_mm` squares, at
// true size in millimetres, with a white margin of one square and a caption.
std::string checkerboard_svg(int cols, int rows, double square_mm);

}  // namespace seamtrack::service
