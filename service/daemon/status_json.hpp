// /status: one JSON document with everything maintenance staff and the live
// page need (schema in docs/operations.md). Offsets are null unless valid.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "clock/clock.hpp"
#include "protocol/counters.hpp"
#include "protocol/commands.hpp"
#include "service/daemon/pipeline.hpp"

namespace seamtrack::service {

struct StatusContext {
    std::string version;
    double uptime_s = 0;
    std::string camera_kind;  // "sim", "gige", "file"
    protocol::CountersSnapshot modbus;
    protocol::CommandState commands;
    SteadyTime now{};  // the history's t is relative to this
};

nlohmann::json status_json(const PipelineStatus& s, const StatusContext& ctx);

}  // namespace seamtrack::service
