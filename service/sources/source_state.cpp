#include "service/sources/frame_source.hpp"

namespace seamtrack::service {

const char* to_string(SourceState s) {
    switch (s) {
        case SourceState::kStopped: return "stopped";
        case SourceState::kConnecting: return "connecting";
        case SourceState::kStreaming: return "streaming";
        case SourceState::kDisconnected: return "disconnected";
        case SourceState::kFinished: return "finished";
    }
    return "unknown";
}

}  // namespace seamtrack::service
