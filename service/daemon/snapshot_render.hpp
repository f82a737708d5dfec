// /snapshot.jpg: the newest frame with both detected lines, the torch row and
// the offsets drawn on it. Encoded on request, never per frame. A result that
// is not valid (stale, camera lost, engine fault, unsure) says so on the image.
#pragma once

#include <string>
#include <vector>

#include "service/daemon/pipeline.hpp"

namespace seamtrack::service {

struct SnapshotContext {
    bool valid = false;       // as the Modbus valid bit now
    double age_ms = 0;        // of the result, now
    std::string camera_state; // "streaming", "disconnected", ...
    bool stalled = false;
    std::string fault;        // pipeline fault text, "" = none
    int quality = 80;         // JPEG quality
};

std::vector<unsigned char> render_snapshot_jpeg(const SnapshotData& snap, const SnapshotContext& ctx);

}  // namespace seamtrack::service
