#include "service/calibration/camera_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/camera_pose.hpp"

namespace seamtrack::service {
namespace {

std::string fixed(double v, int digits) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return buf;
}

std::vector<cv::Point3f> board_points(const CalibrationOptions& o) {
    std::vector<cv::Point3f> p;
    p.reserve(static_cast<std::size_t>(o.cols * o.rows));
    for (int j = 0; j < o.rows; ++j)
        for (int i = 0; i < o.cols; ++i)
            p.emplace_back(static_cast<float>(i * o.square_mm), static_cast<float>(j * o.square_mm), 0.0f);
    return p;
}

// The smallest distance between neighbouring corners, for cornerSubPix's window.
double corner_spacing(const std::vector<cv::Point2f>& c, int cols, int rows) {
    double best = 1e9;
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < cols; ++i) {
            const cv::Point2f p = c[static_cast<std::size_t>(j * cols + i)];
            if (i + 1 < cols) best = std::min(best, cv::norm(p - c[static_cast<std::size_t>(j * cols + i + 1)]));
            if (j + 1 < rows) best = std::min(best, cv::norm(p - c[static_cast<std::size_t>((j + 1) * cols + i)]));
        }
    return best;
}

std::vector<cv::Point2f> find_corners(const CalibrationView& v, const CalibrationOptions& o) {
    std::vector<cv::Point2f> corners;
    const cv::Size pattern(o.cols, o.rows);
    const bool found =
        !v.gray.empty() && cv::findChessboardCorners(v.gray, pattern, corners,
                                                     cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (!found)
        throw CalibrationRefused(
            "no " + std::to_string(o.cols) + "x" + std::to_string(o.rows) + " board found in " + v.name +
            " (--board counts inner corners; the whole board must be in view, sharp and evenly lit)");
    const double spacing = corner_spacing(corners, o.cols, o.rows);
    const int half = std::clamp(static_cast<int>(std::floor(0.4 * spacing)), 2, 11);
    cv::cornerSubPix(v.gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
    return corners;
}

using Vec3 = cv::Vec3d;

// The pose of the camera above the plate from the flat view's board pose
// (board -> camera: rotation rb, translation t). The plate's Up is the board's
// normal facing the camera; its lateral X the board axis nearest the image's x,
// so the result does not depend on which corner OpenCV numbered first.
void plate_pose(const cv::Matx33d& rb, const Vec3& t, CalibrationResult& r) {
    Vec3 up(rb(0, 2), rb(1, 2), rb(2, 2));
    if (up.dot(t) > 0) up = -up;  // towards the camera (at the origin)
    Vec3 lateral(1, 0, 0);
    double best = -2;
    for (int c = 0; c < 2; ++c)
        for (const double s : {1.0, -1.0}) {
            const Vec3 a(s * rb(0, c), s * rb(1, c), s * rb(2, c));
            if (a[0] > best) best = a[0], lateral = a;
        }
    const Vec3 forward = up.cross(lateral);
    // World -> camera: its columns are the world axes (X, Z, Up) in camera coordinates.
    const vision::Rotation3 rwc{lateral[0], forward[0], up[0],      lateral[1], forward[1],
                                up[1],      lateral[2], forward[2], up[2]};
    const vision::CameraAngles a = vision::angles_of(rwc);
    r.height_mm = -up.dot(t);
    r.pitch_deg = a.pitch_deg, r.roll_deg = a.roll_deg, r.yaw_deg = a.yaw_deg;
}

void check_mount(const CalibrationResult& r, const CalibrationOptions& o) {
    if (const char* why = r.geometry().invalid_reason(); why != nullptr && *why != '\0')
        throw CalibrationRefused(std::string("pose refused: ") + why + " (height " + fixed(r.height_mm, 1) +
                                 " mm, pitch " + fixed(r.pitch_deg, 2) + " deg): is the plate view (" +
                                 r.views[r.plate_view].name + ") the board lying flat on the plate?");
    if (std::abs(r.roll_deg) > o.max_roll_deg)
        throw CalibrationRefused("pose refused: roll " + fixed(r.roll_deg, 2) +
                                 " deg, the engine's line model takes |roll| <= " + fixed(o.max_roll_deg, 1) +
                                 " deg: " + (r.roll_deg > 0 ? "raise" : "lower") +
                                 " the camera's right side (image +x) by " + fixed(std::abs(r.roll_deg), 2) +
                                 " deg, turning it about the image's vertical axis");
    if (std::abs(r.yaw_deg) > o.max_yaw_deg)
        throw CalibrationRefused(
            "pose refused: yaw " + fixed(r.yaw_deg, 2) + " deg, the engine takes |yaw| <= " + fixed(o.max_yaw_deg, 1) +
            " deg (a heading bias and offsets skewed by Z sin yaw): turn the camera " + fixed(std::abs(r.yaw_deg), 2) +
            " deg " + (r.yaw_deg > 0 ? "clockwise" : "counter-clockwise") +
            " about the vertical, seen from above (or lay the board square to the travel)");
}

}  // namespace

vision::CameraGeometry CalibrationResult::geometry() const {
    vision::CameraGeometry g;
    g.focal_px = focal_px, g.cx = cx, g.cy = cy;
    g.height_mm = height_mm, g.pitch_deg = pitch_deg;
    g.width = width, g.height = height;
    g.k1 = dist[0], g.k2 = dist[1], g.p1 = dist[2], g.p2 = dist[3], g.k3 = dist[4];
    return g;
}

CalibrationResult calibrate(const std::vector<CalibrationView>& views, const CalibrationOptions& o) {
    if (o.cols < 2 || o.rows < 2 || o.cols * o.rows < 6)
        throw CalibrationRefused("--board must count at least 3x2 inner corners");
    if (!(o.square_mm > 0)) throw CalibrationRefused("--square-mm must be > 0");
    if (views.size() < o.min_views)
        throw CalibrationRefused("too few views: " + std::to_string(views.size()) +
                                 " given, calibration needs at least " + std::to_string(o.min_views) +
                                 " (the board held at different tilts, one lying flat on the plate)");
    if (o.plate_view >= views.size())
        throw CalibrationRefused("the plate view is number " + std::to_string(o.plate_view + 1) + " of only " +
                                 std::to_string(views.size()));
    CalibrationResult r;
    r.width = views.front().gray.cols, r.height = views.front().gray.rows;
    r.plate_view = o.plate_view;
    for (const CalibrationView& v : views)
        if (v.gray.cols != r.width || v.gray.rows != r.height || v.gray.type() != CV_8UC1)
            throw CalibrationRefused(v.name + " is " + std::to_string(v.gray.cols) + "x" + std::to_string(v.gray.rows) +
                                     ", the first view " + std::to_string(r.width) + "x" + std::to_string(r.height) +
                                     ": every view must be an 8-bit grey frame of the same camera");

    std::vector<std::vector<cv::Point2f>> image_points;
    for (std::size_t i = 0; i < views.size(); ++i) {
        if (o.progress) o.progress(i, views.size(), "corners in " + views[i].name);
        image_points.push_back(find_corners(views[i], o));
    }
    if (o.progress) o.progress(views.size(), views.size(), "fitting the camera");
    const std::vector<std::vector<cv::Point3f>> object_points(views.size(), board_points(o));
    const cv::Size size(r.width, r.height);
    const cv::TermCriteria crit(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-12);

    // Free aspect ratio: fx and fy as the lens and sensor have them (reported).
    {
        cv::Mat k, d;
        std::vector<cv::Mat> rv, tv;
        cv::calibrateCamera(object_points, image_points, size, k, d, rv, tv, 0, crit);
        r.fx = k.at<double>(0, 0), r.fy = k.at<double>(1, 1);
    }
    // Square pixels, as the engine's pinhole has them: what the geometry uses.
    cv::Mat k = cv::Mat::eye(3, 3, CV_64F), d;
    std::vector<cv::Mat> rv, tv;
    r.rms_px = cv::calibrateCamera(object_points, image_points, size, k, d, rv, tv, cv::CALIB_FIX_ASPECT_RATIO, crit);
    r.focal_px = 0.5 * (k.at<double>(0, 0) + k.at<double>(1, 1));
    r.cx = k.at<double>(0, 2), r.cy = k.at<double>(1, 2);
    for (int i = 0; i < 5; ++i) r.dist[static_cast<std::size_t>(i)] = d.at<double>(i);

    for (std::size_t i = 0; i < views.size(); ++i) {
        ViewResidual vr;
        vr.name = views[i].name;
        vr.corners = image_points[i];
        cv::projectPoints(object_points[i], rv[i], tv[i], k, d, vr.reprojected);
        double ss = 0;
        for (std::size_t c = 0; c < vr.corners.size(); ++c) {
            const cv::Point2f e = vr.corners[c] - vr.reprojected[c];
            ss += e.x * e.x + e.y * e.y;
        }
        vr.rms_px = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(1, vr.corners.size())));
        r.views.push_back(std::move(vr));
    }
    if (!(r.rms_px <= o.max_rms_px)) {
        const auto worst =
            std::max_element(r.views.begin(), r.views.end(),
                             [](const ViewResidual& a, const ViewResidual& b) { return a.rms_px < b.rms_px; });
        throw CalibrationRefused("reprojection RMS " + fixed(r.rms_px, 3) + " px is above " + fixed(o.max_rms_px, 3) +
                                 " px (worst view " + worst->name + ", " + fixed(worst->rms_px, 3) +
                                 " px): retake it sharp and with the board flat, or check --square-mm and --board");
    }

    cv::Mat rvec, tvec;
    cv::solvePnP(object_points[o.plate_view], image_points[o.plate_view], k, d, rvec, tvec);
    cv::Matx33d rb;
    cv::Rodrigues(rvec, rb);
    plate_pose(rb, Vec3(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)), r);
    check_mount(r, o);
    return r;
}

std::string calibration_json(const CalibrationResult& r) {
    nlohmann::ordered_json j;
    j["focal_px"] = r.focal_px;
    j["fx"] = r.fx;
    j["fy"] = r.fy;
    j["cx"] = r.cx;
    j["cy"] = r.cy;
    j["dist"] = r.dist;
    j["height_mm"] = r.height_mm;
    j["pitch_deg"] = r.pitch_deg;
    j["roll_deg"] = r.roll_deg;
    j["yaw_deg"] = r.yaw_deg;
    j["rms_px"] = r.rms_px;
    j["views"] = r.views.size();
    return j.dump();
}

void write_calibration_report(const CalibrationResult& r, const std::vector<CalibrationView>& views,
                              const std::string& dir, double magnify) {
    namespace fs = std::filesystem;
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw std::runtime_error("cannot create the report folder " + dir + ": " + ec.message());
    nlohmann::ordered_json j = nlohmann::ordered_json::parse(calibration_json(r));
    j["width"] = r.width;
    j["height"] = r.height;
    j["plate_view"] = r.views[r.plate_view].name;
    j["residual_magnification"] = magnify;
    std::ostringstream txt;
    txt << "seamtrack calibrate: " << r.views.size() << " views, " << r.width << "x" << r.height << "\n"
        << "reprojection RMS " << fixed(r.rms_px, 3) << " px\n"
        << "focal_px " << fixed(r.focal_px, 2) << " (fx " << fixed(r.fx, 2) << ", fy " << fixed(r.fy, 2)
        << "), principal point (" << fixed(r.cx, 2) << ", " << fixed(r.cy, 2) << ")\n"
        << "k1 " << r.dist[0] << ", k2 " << r.dist[1] << ", p1 " << r.dist[2] << ", p2 " << r.dist[3] << ", k3 "
        << r.dist[4] << "\n"
        << "from " << r.views[r.plate_view].name << " (board flat on the plate): height " << fixed(r.height_mm, 2)
        << " mm, pitch " << fixed(r.pitch_deg, 3) << " deg, roll " << fixed(r.roll_deg, 3) << " deg, yaw "
        << fixed(r.yaw_deg, 3) << " deg\n\nerror per view (RMS px, max px), image with corners and residuals x"
        << magnify << ":\n";
    auto& per_view = j["per_view"] = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < r.views.size(); ++i) {
        const ViewResidual& v = r.views[i];
        double worst = 0;
        cv::Mat img;
        cv::cvtColor(views[i].gray, img, cv::COLOR_GRAY2BGR);
        for (std::size_t c = 0; c < v.corners.size(); ++c) {
            const cv::Point2f e = v.corners[c] - v.reprojected[c];
            worst = std::max(worst, static_cast<double>(std::hypot(e.x, e.y)));
            cv::circle(img, v.corners[c], 3, cv::Scalar(0, 200, 0), 1, cv::LINE_AA);
            cv::line(img, v.corners[c], v.corners[c] + e * static_cast<float>(magnify), cv::Scalar(0, 0, 255), 1,
                     cv::LINE_AA);
        }
        cv::putText(img, v.name + "  rms " + fixed(v.rms_px, 3) + " px  residuals x" + fixed(magnify, 0),
                    cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
        char png[32];
        std::snprintf(png, sizeof png, "view_%02zu.png", i + 1);
        if (!cv::imwrite((fs::path(dir) / png).string(), img))
            throw std::runtime_error("cannot write " + (fs::path(dir) / png).string());
        per_view.push_back({{"name", v.name}, {"rms_px", v.rms_px}, {"max_px", worst}, {"image", png}});
        txt << "  " << png << "  " << v.name << "  " << fixed(v.rms_px, 3) << "  " << fixed(worst, 3)
            << (i == r.plate_view ? "  (plate view)" : "") << "\n";
    }
    for (const auto& [file, text] : {std::pair{"report.json", j.dump(2) + "\n"}, std::pair{"report.txt", txt.str()}}) {
        std::ofstream out(fs::path(dir) / file);
        out << text;
        if (!out) throw std::runtime_error("cannot write " + (fs::path(dir) / file).string());
    }
}

std::string checkerboard_svg(int cols, int rows, double s) {
    if (cols < 2 || rows < 2 || !(s > 0))
        throw std::invalid_argument("--board needs at least 2x2 inner corners and --square-mm > 0");
    const double w = (cols + 3) * s, h = (rows + 3) * s + 12.0;  // margin of one square, a caption line
    std::ostringstream o;
    o << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "mm\" height=\"" << h << "mm\" viewBox=\"0 0 "
      << w << " " << h << "\">\n"
      << "<rect x=\"0\" y=\"0\" width=\"" << w << "\" height=\"" << h << "\" fill=\"white\"/>\n";
    for (int j = 0; j <= rows; ++j)
        for (int i = 0; i <= cols; ++i)
            if ((i + j) % 2 == 0)
                o << "<rect x=\"" << (i + 1) * s << "\" y=\"" << (j + 1) * s << "\" width=\"" << s << "\" height=\""
                  << s << "\" fill=\"black\"/>\n";
    o << "<text x=\"" << s << "\" y=\"" << (rows + 3) * s + 6.0
      << "\" font-family=\"sans-serif\" font-size=\"4\">seamtrack calibrate --board " << cols << "x" << rows
      << " --square-mm " << s << "  |  print at 100% (no scaling), check one square measures " << s
      << " mm, glue it flat on a rigid plate</text>\n</svg>\n";
    return o.str();
}

}  // namespace seamtrack::service
