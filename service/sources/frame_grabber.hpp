// A few still frames from a source that streams, for a tool that wants stills
// rather than a stream (seamtrack calibrate --grab): the first frame the source
// delivers, then one every `interval`, each the first frame captured at or
// after its due time. The schedule is absolute (frame k is due at the first
// frame's capture time + k * interval, whatever the caller did in between), so
// a source paced at a known rate (a file: source) gives the same frames every
// run. Frames the source delivers between two due times are dropped.
//
// A grab is one foreground operation: what goes wrong is thrown as GrabRefused
// (std::invalid_argument, so a tool exits 2) with one line naming the camera.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "service/sources/frame.hpp"
#include "service/sources/frame_source.hpp"

namespace seamtrack::service {

class GrabRefused : public std::invalid_argument {
public:
    using std::invalid_argument::invalid_argument;
};

struct GrabOptions {
    std::size_t count = 1;
    std::chrono::milliseconds interval{1000};  // from one grabbed frame's due time to the next's, >= 0
    std::chrono::milliseconds timeout{5000};   // opening + the first frame, and each later frame past its due time
    int width = 0, height = 0;                 // the frame size wanted; 0 x 0: any (each frame 8-bit grey)
    std::string camera;                        // names the source in refusals: "127.0.0.1", "file:shots/"
    std::string open_hint;                     // added to a refusal to open, e.g. "(is seamtrackd running?)"
    std::string size_hint;                     // added when a frame is not width x height, e.g. "(geometry)"
    // On the calling thread, after frame `index` (0-based) was taken and before
    // the wait for the next (the source keeps running meanwhile).
    std::function<void(std::size_t index, const Frame& frame)> on_frame;
};

// Starts `source`, takes o.count frames, stops it (also when refusing). Throws
// GrabRefused when: the source cannot start (its reason); a camera's first open
// attempt fails (its last_error); the source rejects a frame (a GigE camera's
// wrong size or pixel format, an undecodable file: its last_error); no frame
// within o.timeout; the source is lost, or finishes (a file: source without
// loop) before o.count frames; a frame is not o.width x o.height 8-bit grey.
std::vector<Frame> grab_frames(FrameSource& source, const GrabOptions& o);

}  // namespace seamtrack::service
