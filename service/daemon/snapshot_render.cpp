#include "service/daemon/snapshot_render.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace seamtrack::service {

namespace {

const char* mode_name(vision::EngineMode m) {
    switch (m) {
        case vision::EngineMode::kTracking: return "TRACKING";
        case vision::EngineMode::kLost: return "LOST";
        default: return "DETECTING";
    }
}

void label(cv::Mat& img, const std::string& text, cv::Point org, double scale, const cv::Scalar& colour) {
    int base = 0;
    const int thick = std::max(1, static_cast<int>(std::lround(scale * 1.6)));
    const cv::Size sz = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, thick, &base);
    cv::rectangle(img, cv::Rect(org.x - 3, org.y - sz.height - 4, sz.width + 6, sz.height + base + 6),
                  cv::Scalar(0, 0, 0), cv::FILLED);
    cv::putText(img, text, org, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv::LINE_AA);
}

}  // namespace

std::vector<unsigned char> render_snapshot_jpeg(const SnapshotData& snap, const SnapshotContext& ctx) {
    cv::Mat img;
    cv::cvtColor(snap.gray, img, cv::COLOR_GRAY2BGR);
    const vision::Measurement& m = snap.result;
    const int H = img.rows, W = img.cols;
    const double scale = std::max(0.45, W / 1400.0);
    const cv::Scalar green(80, 220, 80), amber(0, 190, 255), red(60, 60, 255), cyan(255, 220, 0),
        magenta(255, 80, 255), white(255, 255, 255);

    if (m.found) {
        for (int line = 0; line < 2; ++line) {
            std::vector<cv::Point> pts;
            for (int y = 0; y < H; y += 4) {
                const double x = m.model.x(line, y);
                if (std::isfinite(x) && x > -W && x < 2 * W) pts.emplace_back(static_cast<int>(std::lround(x)), y);
            }
            const bool sure = m.confidence[line] >= 0.5;
            const cv::Scalar c = line == vision::kGroove ? (sure ? green : amber) : (sure ? cyan : amber);
            if (pts.size() > 1) cv::polylines(img, pts, false, c, 2, cv::LINE_AA);
        }
    }
    // The torch row, with a tick where each line crosses it.
    const int ty = std::clamp(static_cast<int>(std::lround(m.torch_row)), 0, H - 1);
    for (int x = 0; x < W; x += 12) cv::line(img, {x, ty}, {std::min(W - 1, x + 6), ty}, magenta, 1);
    if (m.found)
        for (int line = 0; line < 2; ++line) {
            const double x = m.model.x(line, ty);
            if (std::isfinite(x)) cv::circle(img, {static_cast<int>(std::lround(x)), ty}, 6, magenta, 2, cv::LINE_AA);
        }

    char buf[160];
    const int row = static_cast<int>(30 * scale / 0.6);
    std::snprintf(buf, sizeof buf, "groove %+8.3f mm  %3.0f%%", m.offset_mm[vision::kGroove],
                  100 * m.confidence[vision::kGroove]);
    label(img, m.found ? buf : "groove    --", {8, row}, scale, green);
    std::snprintf(buf, sizeof buf, "calib  %+8.3f mm  %3.0f%%", m.offset_mm[vision::kCalibration],
                  100 * m.confidence[vision::kCalibration]);
    label(img, m.found ? buf : "calib     --", {8, 2 * row}, scale, cyan);
    std::snprintf(buf, sizeof buf, "%s  frame %llu  %.1f ms", mode_name(m.mode),
                  static_cast<unsigned long long>(snap.published.frame_id), snap.processing_ms);
    label(img, buf, {8, 3 * row}, scale, white);
    if (ctx.valid) {
        label(img, "VALID", {W - static_cast<int>(120 * scale / 0.6), row}, scale, green);
    } else {
        std::string why = "NOT VALID";
        if (!ctx.fault.empty())
            why += " - " + ctx.fault;
        else if (ctx.camera_state != "streaming")
            why += " - camera " + ctx.camera_state;
        else if (!snap.published.found)
            why += " - not sure";
        std::snprintf(buf, sizeof buf, "  (frame age %.0f ms)", ctx.age_ms);
        label(img, why + buf, {8, H - 12}, scale, red);
    }
    std::vector<unsigned char> out;
    cv::imencode(".jpg", img, out, {cv::IMWRITE_JPEG_QUALITY, std::clamp(ctx.quality, 1, 100)});
    return out;
}

}  // namespace seamtrack::service
