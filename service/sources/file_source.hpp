// Frames from disk: a seam dataset folder (meta.json + frames/NNNNNN.png, see
// tests/data/datasets/FORMAT.md), a plain folder of images (png, jpg/jpeg, bmp,
// tif/tiff; sorted by file name), a single image file, or a video file
// (cv::VideoCapture). Frames are converted to 8-bit grey (colour -> grey,
// 16-bit -> the high byte) and delivered at `frame_rate_hz` on the source's
// own thread, paced against an absolute steady-clock schedule (no drift);
// frame_rate_hz == 0 delivers as fast as the sink takes them.
//
// Frame numbering: camera_frame_id is the frame's index in the input (dataset
// frame n, n-th image of the folder, n-th video frame), continued across loops
// (loop k, index n -> k * count + n; for video the count is learnt on the first
// pass). A frame that cannot be decoded, or whose size differs from the first
// frame's, is counted in rejected_frames (last_error says why) and skipped;
// the next delivered frame's missing_before says how many were skipped.
//
// A recording (a dataset folder with results.csv, written by seamtrackd) is
// replayed as it was taken: each frame carries the engine frame id and travel
// the live engine was given, and frame 0 (of every loop) the live engine's
// state before it (engine_state.json), so the pipeline reproduces the results.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "dataset/dataset.hpp"
#include "dataset/recording.hpp"
#include "service/sources/threaded_source.hpp"

namespace cv {
class Mat;
class VideoCapture;
}

namespace seamtrack::service {

struct FileSourceConfig {
    std::string path;
    double frame_rate_hz = 10;  // 0 = as fast as possible
    bool loop = false;
};

class FileSource : public ThreadedSource {
public:
    enum class Kind : std::uint8_t { kDataset, kImages, kVideo };

    explicit FileSource(FileSourceConfig cfg);
    ~FileSource() override;

    // Throws std::runtime_error (one line naming the path) when the path does
    // not exist, is not readable, holds no images, or the video cannot be opened.
    void start(Sink sink) override;

    // Valid after a successful start().
    Kind kind() const { return kind_; }
    // Frames in one pass (0 for a video whose length is unknown).
    std::uint64_t frame_count() const { return count_; }

private:
    void run() override;
    void on_stopped() override;
    // Frame n of the input in 8-bit grey, or empty with `why` said; false at the end of a video.
    bool read_frame(std::uint64_t n, cv::Mat& img, std::string& why);
    void reject(const std::string& why);

    FileSourceConfig cfg_;
    Kind kind_ = Kind::kImages;
    std::filesystem::path dir_;
    std::vector<std::filesystem::path> files_;  // kImages
    std::uint64_t count_ = 0;
    eval::DatasetMeta meta_;                    // kDataset
    // kDataset that is a recording (results.csv): what the live engine was given per frame,
    // and its state before frame 0, handed on with the frames so the replay is exact.
    std::vector<eval::RecordedResult> recorded_;
    std::shared_ptr<const vision::EngineState> start_state_;
    std::unique_ptr<cv::VideoCapture> video_;   // kVideo
};

}  // namespace seamtrack::service
