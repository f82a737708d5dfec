#include "protocol/register_map.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace protocol {

void put_u32(std::uint16_t* regs, std::uint32_t v) {
    regs[0] = static_cast<std::uint16_t>(v >> 16);
    regs[1] = static_cast<std::uint16_t>(v & 0xFFFFu);
}

void put_i32(std::uint16_t* regs, std::int32_t v) { put_u32(regs, static_cast<std::uint32_t>(v)); }

void put_f32(std::uint16_t* regs, float v, WordOrder order) {
    const auto bits = std::bit_cast<std::uint32_t>(v);
    const auto hi = static_cast<std::uint16_t>(bits >> 16);
    const auto lo = static_cast<std::uint16_t>(bits & 0xFFFFu);
    if (order == WordOrder::kAbcd) {
        regs[0] = hi;
        regs[1] = lo;
    } else {
        regs[0] = lo;
        regs[1] = hi;
    }
}

std::uint32_t get_u32(const std::uint16_t* regs) {
    return (static_cast<std::uint32_t>(regs[0]) << 16) | regs[1];
}

std::int32_t get_i32(const std::uint16_t* regs) { return static_cast<std::int32_t>(get_u32(regs)); }

float get_f32(const std::uint16_t* regs, WordOrder order) {
    const std::uint32_t bits = order == WordOrder::kAbcd ? (static_cast<std::uint32_t>(regs[0]) << 16) | regs[1]
                                                         : (static_cast<std::uint32_t>(regs[1]) << 16) | regs[0];
    return std::bit_cast<float>(bits);
}

std::int32_t scale_i32(double value, double scale) {
    const double s = value * scale;
    if (!std::isfinite(s)) return kInvalidI32;
    const double r = std::nearbyint(s);
    // kInvalidI32 itself is reserved as the sentinel.
    if (r <= static_cast<double>(kInvalidI32) || r > static_cast<double>(std::numeric_limits<std::int32_t>::max()))
        return kInvalidI32;
    return static_cast<std::int32_t>(r);
}

std::uint16_t scale_u16(double value, double scale) {
    const double s = value * scale;
    if (!std::isfinite(s) || s <= 0.0) return 0;
    if (s >= 65535.0) return 65535;
    return static_cast<std::uint16_t>(std::nearbyint(s));
}

namespace {

float to_float(double v) {
    if (!std::isfinite(v)) return std::bit_cast<float>(kInvalidFloatBits);
    const double lim = static_cast<double>(std::numeric_limits<float>::max());
    return static_cast<float>(std::clamp(v, -lim, lim));
}

const float kNaN = std::bit_cast<float>(kInvalidFloatBits);

// Age: the truth, saturating. No measurement at all -> 65535.
struct Age {
    double ms = 65535.0;
    std::uint16_t reg = 65535;
};
Age age_of(const std::optional<Measurement>& latest, SteadyTime now) {
    using namespace std::chrono;
    Age age;
    if (latest) {
        const auto d = now - latest->capture_time;
        const double a = d.count() < 0 ? 0.0 : duration<double, std::milli>(d).count();
        age.ms = std::min(a, 65535.0);
        age.reg = static_cast<std::uint16_t>(std::min<double>(std::floor(a), 65535.0));
    }
    return age;
}

// What does not depend on the measurement: heartbeat, age, the PLC's echo and
// command counters, the stale limit and the map's version and word order.
void encode_service(std::uint16_t* r, SteadyTime now, std::uint16_t age_reg, const EncodeOptions& options,
                    const ImageExtras& extras) {
    using namespace std::chrono;
    const auto ticks = duration_cast<milliseconds>(now - options.heartbeat_epoch).count() / 10;
    r[reg::heartbeat] = static_cast<std::uint16_t>(static_cast<std::uint64_t>(ticks) & 0xFFFFu);
    r[reg::age_ms] = age_reg;
    r[reg::plc_heartbeat_echo] = extras.commands.plc_heartbeat;
    r[reg::command_counter] = extras.command_counter;
    r[reg::last_command_error] = extras.last_command_error;
    r[reg::stale_limit_ms] =
        static_cast<std::uint16_t>(std::clamp<std::int64_t>(options.stale_limit.count(), 0, 65535));
    r[reg::map_version] = kRegisterMapVersion;
    r[reg::f_word_order] = static_cast<std::uint16_t>(options.float_order);
}

// The newest measurement's mode, sequence, frame id, confidences, rate and
// latency, written valid or not; returns its status bits.
std::uint16_t encode_measurement_state(std::uint16_t* r, const Measurement& m, WordOrder fo) {
    std::uint16_t status = 0;
    switch (m.mode) {
        case Mode::kTracking: status |= status_bit::tracking; break;
        case Mode::kDetecting: status |= status_bit::detecting; break;
        case Mode::kLost: status |= status_bit::lost; break;
    }
    if (m.camera_connected) status |= status_bit::camera_connected;
    if (m.fault) status |= status_bit::fault;
    if (m.found) status |= status_bit::found;

    r[reg::mode] = static_cast<std::uint16_t>(m.mode);
    r[reg::active_job] = m.job;
    put_u32(r + reg::sequence, static_cast<std::uint32_t>(m.sequence));
    put_u32(r + reg::f_sequence, static_cast<std::uint32_t>(m.sequence));
    put_u32(r + reg::frame_id, m.frame_id);
    r[reg::confidence_groove] = scale_u16(std::clamp(m.confidence_groove, 0.0, 1.0), 10000.0);
    r[reg::confidence_calibration] = scale_u16(std::clamp(m.confidence_calibration, 0.0, 1.0), 10000.0);
    r[reg::fps_x100] = scale_u16(m.fps, 100.0);
    r[reg::latency_x10] = scale_u16(m.latency_ms, 10.0);
    put_f32(r + reg::f_confidence_groove, to_float(std::clamp(m.confidence_groove, 0.0, 1.0)), fo);
    put_f32(r + reg::f_confidence_calibration, to_float(std::clamp(m.confidence_calibration, 0.0, 1.0)), fo);
    put_f32(r + reg::f_fps, to_float(m.fps), fo);
    put_f32(r + reg::f_latency_ms, to_float(m.latency_ms), fo);
    return status;
}

// The values to steer by, of a valid measurement.
void encode_values(std::uint16_t* r, const Measurement& m, WordOrder fo) {
    put_i32(r + reg::groove_offset_um, scale_i32(m.groove_offset_mm, 1000.0));
    put_i32(r + reg::calibration_offset_um, scale_i32(m.calibration_offset_mm, 1000.0));
    put_i32(r + reg::spacing_um, scale_i32(m.spacing_mm, 1000.0));
    put_i32(r + reg::heading_cdeg, scale_i32(m.heading_deg, 100.0));
    put_i32(r + reg::curvature_upm, scale_i32(m.curvature_per_m, 1e6));
    put_f32(r + reg::f_groove_offset_mm, to_float(m.groove_offset_mm), fo);
    put_f32(r + reg::f_calibration_offset_mm, to_float(m.calibration_offset_mm), fo);
    put_f32(r + reg::f_spacing_mm, to_float(m.spacing_mm), fo);
    put_f32(r + reg::f_heading_deg, to_float(m.heading_deg), fo);
    put_f32(r + reg::f_curvature_per_m, to_float(m.curvature_per_m), fo);
}

// In their place when there is no valid measurement: the sentinels.
void encode_sentinels(std::uint16_t* r, WordOrder fo) {
    for (auto a :
         {reg::groove_offset_um, reg::calibration_offset_um, reg::spacing_um, reg::heading_cdeg, reg::curvature_upm})
        put_i32(r + a, kInvalidI32);
    for (auto a : {reg::f_groove_offset_mm, reg::f_calibration_offset_mm, reg::f_spacing_mm, reg::f_heading_deg,
                   reg::f_curvature_per_m})
        put_f32(r + a, kNaN, fo);
}

// The command block mirrors the current command state; pulses always read 0.
void encode_command_block(std::uint16_t* r, const CommandState& commands) {
    r[reg::cmd_enable] = commands.enable ? 1 : 0;
    r[reg::cmd_force_redetect] = 0;
    r[reg::cmd_reset_counters] = 0;
    r[reg::cmd_travel_speed] = commands.travel_speed_mm_s;
    r[reg::cmd_expected_spacing] = commands.expected_spacing_x100;
    r[reg::cmd_plc_heartbeat] = commands.plc_heartbeat;
    r[reg::cmd_job] = commands.job;
}

}  // namespace

void encode_image(RegisterImage& image, const std::optional<Measurement>& latest, SteadyTime now,
                  const EncodeOptions& options, const ImageExtras& extras) {
    image.fill(0);
    std::uint16_t* r = image.data();
    const Age age = age_of(latest, now);
    const bool stale = !latest || (now - latest->capture_time) > options.stale_limit;
    const WordOrder fo = options.float_order;

    std::uint16_t status = 0;
    if (extras.commands.enable) status |= status_bit::enabled;
    if (stale) status |= status_bit::stale;
    encode_service(r, now, age.reg, options, extras);

    bool valid = false;
    if (latest) {
        const Measurement& m = *latest;
        status |= encode_measurement_state(r, m, fo);
        // The PLC's enable is applied here, at read time, from the command state
        // of this very reply: enable = 0 withdraws valid in the next reply, not
        // after the next frame; after enable = 1 only a frame captured since is valid.
        const bool enabled = extras.commands.enable && m.capture_time >= extras.commands.enabled_since;
        valid = enabled && m.found && m.camera_connected && !m.fault && !stale && std::isfinite(m.groove_offset_mm) &&
                std::isfinite(m.calibration_offset_mm);
    }
    if (valid) {
        status |= status_bit::valid;
        encode_values(r, *latest, fo);
    } else {
        encode_sentinels(r, fo);
    }
    put_f32(r + reg::f_age_ms, static_cast<float>(age.ms), fo);
    r[reg::status] = status;
    encode_command_block(r, extras.commands);
}

bool command_value_valid(std::uint16_t address, std::uint16_t value, const CommandLimits& limits) {
    switch (address) {
        case reg::cmd_enable:
        case reg::cmd_force_redetect:
        case reg::cmd_reset_counters: return value <= 1;
        case reg::cmd_travel_speed: return value <= limits.travel_speed_max_mm_s;
        case reg::cmd_expected_spacing:
            return value == 0 ||
                   (value >= limits.expected_spacing_min_x100 && value <= limits.expected_spacing_max_x100);
        case reg::cmd_plc_heartbeat: return true;
        case reg::cmd_job: return value < limits.job_count;
        default: return false;
    }
}

}  // namespace protocol
