#include "service/daemon/published_measurement.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::service {

protocol::Mode to_protocol(vision::EngineMode m) {
    switch (m) {
        case vision::EngineMode::kTracking: return protocol::Mode::kTracking;
        case vision::EngineMode::kLost: return protocol::Mode::kLost;
        case vision::EngineMode::kDetecting: break;
    }
    return protocol::Mode::kDetecting;
}

vision::EngineMode to_engine_mode(protocol::Mode m) {
    switch (m) {
        case protocol::Mode::kTracking: return vision::EngineMode::kTracking;
        case protocol::Mode::kLost: return vision::EngineMode::kLost;
        case protocol::Mode::kDetecting: break;
    }
    return vision::EngineMode::kDetecting;
}

namespace {
protocol::Measurement stamped(const FrameStamp& stamp) {
    protocol::Measurement p;
    p.sequence = stamp.sequence;
    p.frame_id = stamp.frame_id;
    p.capture_time = stamp.capture_time;
    return p;
}
}  // namespace

protocol::Measurement to_published(const vision::Measurement& m, const FrameStamp& stamp, bool enabled,
                                   double min_confidence) {
    protocol::Measurement p = stamped(stamp);
    p.found = enabled && m.found && std::min(m.confidence[0], m.confidence[1]) >= min_confidence;
    p.mode = to_protocol(m.mode);
    p.calibration_offset_mm = m.offset_mm[vision::kCalibration];
    p.groove_offset_mm = m.offset_mm[vision::kGroove];
    p.spacing_mm = m.spacing_mm;
    p.heading_deg = m.heading_deg;
    p.curvature_per_m = m.curvature_per_m;
    p.confidence_calibration = m.confidence[vision::kCalibration];
    p.confidence_groove = m.confidence[vision::kGroove];
    p.camera_connected = true;  // a frame just came from it
    p.fault = false;
    return p;
}

protocol::Measurement refused_frame(const FrameStamp& stamp) {
    protocol::Measurement p = stamped(stamp);
    p.found = false;
    p.camera_connected = true;
    p.fault = true;
    p.calibration_offset_mm = p.groove_offset_mm = NAN;
    return p;
}

}  // namespace seamtrack::service
