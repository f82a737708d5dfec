#include "service/sources/file_source.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <system_error>
#include <utility>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <spdlog/spdlog.h>

#include "clock/steady_clock.hpp"

namespace seamtrack::service {
namespace fs = std::filesystem;

namespace {

bool is_image_file(const fs::path& p) {
    std::string ext = p.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" || ext == ".tiff";
}

// Any decoded image to 8-bit single channel; empty Mat when impossible.
cv::Mat to_gray8(const cv::Mat& in) {
    if (in.empty()) return {};
    cv::Mat m = in;
    if (m.depth() != CV_8U) {
        cv::Mat t;
        double scale = 1.0;
        if (m.depth() == CV_16U) scale = 1.0 / 256.0;
        else if (m.depth() == CV_8S || m.depth() == CV_16S || m.depth() == CV_32S) scale = 1.0;
        else if (m.depth() == CV_32F || m.depth() == CV_64F) scale = 255.0;  // assume 0..1
        m.convertTo(t, CV_8U, scale);
        m = t;
    }
    if (m.channels() == 3) {
        cv::Mat g;
        cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
        m = g;
    } else if (m.channels() == 4) {
        cv::Mat g;
        cv::cvtColor(m, g, cv::COLOR_BGRA2GRAY);
        m = g;
    } else if (m.channels() != 1) {
        return {};
    }
    if (m.data == in.data) m = m.clone();  // own the pixels
    return m;
}

}  // namespace

FileSource::FileSource(FileSourceConfig cfg) : ThreadedSource(steady_clock()), cfg_(std::move(cfg)) {}

FileSource::~FileSource() { stop(); }

void FileSource::start(Sink sink) {
    if (thread_running()) throw std::runtime_error("file source " + cfg_.path + ": already started");
    if (!(cfg_.frame_rate_hz >= 0) || !std::isfinite(cfg_.frame_rate_hz))
        throw std::runtime_error("file source " + cfg_.path + ": frame rate must be >= 0");
    const fs::path p(cfg_.path);
    std::error_code ec;
    if (cfg_.path.empty() || !fs::exists(p, ec))
        throw std::runtime_error("file source: no such file or folder: '" + cfg_.path + "'");
    files_.clear();
    video_.reset();
    count_ = 0;
    std::string desc;
    if (fs::is_directory(p, ec)) {
        dir_ = p;
        if (fs::exists(p / "meta.json", ec)) {
            kind_ = Kind::kDataset;
            try {
                meta_ = eval::load_meta(p);
            } catch (const std::exception& e) {
                throw std::runtime_error("file source " + cfg_.path + ": " + e.what());
            }
            if (meta_.frames <= 0) throw std::runtime_error("file source " + cfg_.path + ": dataset has no frames");
            recorded_.clear();
            start_state_.reset();
            if (eval::is_recording(p)) {
                try {
                    recorded_ = eval::load_results(p, meta_);
                    if (fs::is_regular_file(p / eval::kEngineStateFile, ec))
                        start_state_ = std::make_shared<const vision::EngineState>(eval::parse_engine_state(
                            eval::read_text_file(p / eval::kEngineStateFile), (p / eval::kEngineStateFile).string()));
                } catch (const std::exception& e) {
                    throw std::runtime_error("file source " + cfg_.path + ": " + e.what());
                }
            }
            count_ = static_cast<std::uint64_t>(meta_.frames);
            desc = "Dataset " + cfg_.path + " (" + meta_.name + ", " + std::to_string(meta_.frames) + " frames, " +
                   std::to_string(meta_.width) + "x" + std::to_string(meta_.height) + ")";
        } else {
            kind_ = Kind::kImages;
            fs::directory_iterator it(p, ec);
            if (ec) throw std::runtime_error("file source: cannot read folder '" + cfg_.path + "': " + ec.message());
            for (const auto& e : it) {
                std::error_code ec2;
                if (e.is_regular_file(ec2) && is_image_file(e.path())) files_.push_back(e.path());
            }
            std::sort(files_.begin(), files_.end(),
                      [](const fs::path& a, const fs::path& b) { return a.filename().string() < b.filename().string(); });
            if (files_.empty())
                throw std::runtime_error("file source: no images (png, jpg, bmp, tiff) in folder '" + cfg_.path + "'");
            count_ = files_.size();
            desc = "Images " + cfg_.path + " (" + std::to_string(count_) + " files)";
        }
    } else if (is_image_file(p)) {
        kind_ = Kind::kImages;
        files_.push_back(p);
        count_ = 1;
        desc = "Image " + cfg_.path;
    } else {
        kind_ = Kind::kVideo;
        // File backends only: with CAP_ANY, OpenCV also offers the path to its
        // camera backends (Aravis, V4L2, ...), which is wrong for a file and
        // leaks inside libaravis/libusb when the file is not a video.
        video_ = std::make_unique<cv::VideoCapture>();
        for (const int api : {cv::CAP_FFMPEG, cv::CAP_GSTREAMER, cv::CAP_OPENCV_MJPEG}) {
            try {
                if (video_->open(cfg_.path, api)) break;
            } catch (const cv::Exception&) {
            }
        }
        if (!video_->isOpened()) {
            video_.reset();
            throw std::runtime_error("file source: cannot open video '" + cfg_.path + "'");
        }
        const double n = video_->get(cv::CAP_PROP_FRAME_COUNT);
        count_ = n > 0 && std::isfinite(n) ? static_cast<std::uint64_t>(n) : 0;
        desc = "Video " + cfg_.path + " (" +
               std::to_string(static_cast<int>(video_->get(cv::CAP_PROP_FRAME_WIDTH))) + "x" +
               std::to_string(static_cast<int>(video_->get(cv::CAP_PROP_FRAME_HEIGHT))) + ")";
    }
    SourceStats initial;
    initial.state = SourceState::kStreaming;
    initial.connected = true;
    initial.description = desc;
    start_thread(std::move(sink), std::move(initial));
}

void FileSource::on_stopped() { video_.reset(); }

void FileSource::reject(const std::string& why) {
    spdlog::warn("file source: {}", why);
    std::lock_guard lk(mu_);
    ++stats_.rejected_frames;
    stats_.last_error = why;
}

bool FileSource::read_frame(std::uint64_t n, cv::Mat& img, std::string& why) {
    if (kind_ == Kind::kDataset) {
        try {
            img = eval::load_frame(dir_, meta_, n);
        } catch (const std::exception& e) {
            why = e.what();
        }
    } else if (kind_ == Kind::kImages) {
        const std::string f = files_[n].string();
        try {
            img = to_gray8(cv::imread(f, cv::IMREAD_UNCHANGED));
        } catch (const cv::Exception& e) {
            img.release();
        }
        if (img.empty()) why = "cannot decode image " + f;
    } else {
        cv::Mat raw;
        if (!video_->read(raw)) return false;
        img = to_gray8(raw);
        if (img.empty()) why = cfg_.path + ": cannot convert video frame " + std::to_string(n);
    }
    return true;
}

void FileSource::run() {
    using Duration = SteadyTime::duration;
    const bool paced = cfg_.frame_rate_hz > 0;
    const auto period = paced ? std::chrono::duration_cast<Duration>(std::chrono::duration<double>(1.0 / cfg_.frame_rate_hz))
                              : Duration::zero();
    auto t0 = now();
    std::uint64_t slot = 0;       // delivery slots used (pacing schedule)
    std::uint64_t sequence = 0;
    std::uint64_t skipped = 0;    // rejected since the last delivered frame
    std::uint64_t pass_count = count_;
    cv::Size first_size;
    for (std::uint64_t pass = 0;; ++pass) {
        std::uint64_t n = 0;
        for (;; ++n) {
            if (stop_requested()) return;
            if (kind_ != Kind::kVideo && n >= count_) break;
            cv::Mat img;
            std::string why;
            if (!read_frame(n, img, why)) break;  // end of the video
            if (img.empty()) {
                reject(why.empty() ? "unreadable frame " + std::to_string(n) : why);
                ++skipped;
                continue;
            }
            if (first_size.area() == 0) first_size = img.size();
            if (img.size() != first_size) {
                reject(cfg_.path + ": frame " + std::to_string(n) + " is " + std::to_string(img.cols) + "x" +
                       std::to_string(img.rows) + ", expected " + std::to_string(first_size.width) + "x" +
                       std::to_string(first_size.height));
                ++skipped;
                continue;
            }
            if (paced) {
                // Absolute schedule (no drift); after a stall of more than two
                // periods (slow sink or disk) re-anchor instead of bursting.
                const auto due = t0 + period * static_cast<Duration::rep>(slot);
                const auto t = now();
                if (t > due + 2 * period) t0 = t - period * static_cast<Duration::rep>(slot);
                else if (!wait_until(due)) return;
            }
            ++slot;
            Frame f;
            f.gray = std::move(img);
            f.sequence = ++sequence;
            f.camera_frame_id = pass * pass_count + n;
            if (n < recorded_.size()) {
                const eval::RecordedResult& r = recorded_[n];
                f.sequence = r.engine_frame_id;
                f.travel_mm = r.travel_mm;
                f.engine_reset = r.engine_reset && n > 0;  // frame 0's is in the saved state
                if (n == 0) f.engine_state = start_state_;
            }
            f.missing_before = skipped;
            skipped = 0;
            const SteadyTime t = now();
            f.capture_time = t;
            {
                std::lock_guard lk(mu_);
                count_delivered(t, 0);
            }
            deliver(std::move(f));
        }
        if (kind_ == Kind::kVideo) {
            if (pass == 0) pass_count = std::max<std::uint64_t>(n, pass_count);
            if (cfg_.loop && n > 0) {
                video_->set(cv::CAP_PROP_POS_FRAMES, 0);
                continue;
            }
        } else if (cfg_.loop && sequence > 0) {
            continue;
        }
        break;  // done (a loop that delivered nothing would spin forever: finish instead)
    }
    std::lock_guard lk(mu_);
    stats_.state = SourceState::kFinished;
    stats_.connected = false;
}

}  // namespace seamtrack::service
