// Modbus register map of the seamtrack PLC interface (documented in docs/registers.md).
// Holding (03) and input (04) registers carry the same image. Addresses are
// 0-based protocol addresses (PDU addresses). Words are big-endian on the wire;
// 32-bit integers occupy two registers, high word first; float32 mirror words
// follow the configured WordOrder.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>

#include "protocol/clock.hpp"
#include "protocol/commands.hpp"
#include "protocol/measurement.hpp"

namespace protocol {

// 2: job select (70) and the active job (27) added; the map is 0..70.
inline constexpr std::uint16_t kRegisterMapVersion = 2;

namespace reg {
// --- Status / integer block (0..31) ---------------------------------------
inline constexpr std::uint16_t status = 0;             // bit field, see status_bit
inline constexpr std::uint16_t mode = 1;               // 0 detecting, 1 tracking, 2 lost
inline constexpr std::uint16_t sequence = 2;           // uint32 (2..3)
inline constexpr std::uint16_t frame_id = 4;           // uint32 (4..5)
inline constexpr std::uint16_t heartbeat = 6;          // uint16, +1 every 10 ms, wraps
inline constexpr std::uint16_t age_ms = 7;             // uint16 ms, saturates at 65535
inline constexpr std::uint16_t groove_offset_um = 8;   // int32 um (8..9)
inline constexpr std::uint16_t calibration_offset_um = 10;  // int32 um (10..11)
inline constexpr std::uint16_t spacing_um = 12;        // int32 um (12..13)
inline constexpr std::uint16_t heading_cdeg = 14;      // int32 0.01 deg (14..15)
inline constexpr std::uint16_t curvature_upm = 16;     // int32 1e-6 1/m (16..17)
inline constexpr std::uint16_t confidence_groove = 18;       // uint16 0..10000
inline constexpr std::uint16_t confidence_calibration = 19;  // uint16 0..10000
inline constexpr std::uint16_t fps_x100 = 20;          // uint16 frames/s x100
inline constexpr std::uint16_t latency_x10 = 21;       // uint16 ms x10
inline constexpr std::uint16_t plc_heartbeat_echo = 22;  // copy of command register 69
inline constexpr std::uint16_t command_counter = 23;   // accepted write requests, wraps
inline constexpr std::uint16_t last_command_error = 24;  // exception code of last refused write, 0 none
inline constexpr std::uint16_t stale_limit_ms = 25;    // configured staleness limit
inline constexpr std::uint16_t map_version = 26;       // kRegisterMapVersion
inline constexpr std::uint16_t active_job = 27;        // job the newest measurement was made with (0 if none yet)
// 28..31 reserved, read as 0

// --- float32 mirror block (32..63) ------------------------------------------
inline constexpr std::uint16_t float_block = 32;
inline constexpr std::uint16_t f_sequence = 32;        // uint32 copy of the sequence (high word first)
inline constexpr std::uint16_t f_groove_offset_mm = 34;
inline constexpr std::uint16_t f_calibration_offset_mm = 36;
inline constexpr std::uint16_t f_spacing_mm = 38;
inline constexpr std::uint16_t f_heading_deg = 40;
inline constexpr std::uint16_t f_curvature_per_m = 42;
inline constexpr std::uint16_t f_confidence_groove = 44;       // 0..1
inline constexpr std::uint16_t f_confidence_calibration = 46;  // 0..1
inline constexpr std::uint16_t f_fps = 48;
inline constexpr std::uint16_t f_latency_ms = 50;
inline constexpr std::uint16_t f_age_ms = 52;
inline constexpr std::uint16_t f_word_order = 54;      // uint16: 0 ABCD, 1 CDAB
// 55..63 reserved, read as 0

// --- command block (64..70), read/write -------------------------------------
inline constexpr std::uint16_t command_block = 64;
inline constexpr std::uint16_t cmd_enable = 64;            // 0/1
inline constexpr std::uint16_t cmd_force_redetect = 65;    // write 1 = pulse, reads 0
inline constexpr std::uint16_t cmd_reset_counters = 66;    // write 1 = pulse, reads 0
inline constexpr std::uint16_t cmd_travel_speed = 67;      // mm/s
inline constexpr std::uint16_t cmd_expected_spacing = 68;  // mm x100, 0 = auto
inline constexpr std::uint16_t cmd_plc_heartbeat = 69;     // any value, echoed at 22
inline constexpr std::uint16_t cmd_job = 70;               // job to run, 0..jobs-1 (0 = the default job)
inline constexpr std::uint16_t command_block_end = 71;     // one past the last command register

inline constexpr std::uint16_t count = 71;  // registers 0..70 exist; any address >= 71 -> exception 02
}  // namespace reg

namespace status_bit {
inline constexpr std::uint16_t valid = 1u << 0;             // steer by the offsets only if set
inline constexpr std::uint16_t tracking = 1u << 1;
inline constexpr std::uint16_t detecting = 1u << 2;
inline constexpr std::uint16_t lost = 1u << 3;
inline constexpr std::uint16_t camera_connected = 1u << 4;
inline constexpr std::uint16_t fault = 1u << 5;
inline constexpr std::uint16_t stale = 1u << 6;             // no measurement, or older than the limit
inline constexpr std::uint16_t enabled = 1u << 7;           // echo of command register 64
inline constexpr std::uint16_t found = 1u << 8;             // engine found the lines in the frame
}  // namespace status_bit

inline constexpr std::int32_t kInvalidI32 = std::numeric_limits<std::int32_t>::min();
inline constexpr std::uint32_t kInvalidFloatBits = 0x7FC00000u;  // quiet NaN

enum class WordOrder : std::uint16_t {
    kAbcd = 0,  // high word first (big-endian float)
    kCdab = 1,  // low word first (word-swapped)
};

using RegisterImage = std::array<std::uint16_t, reg::count>;

struct EncodeOptions {
    std::chrono::milliseconds stale_limit{200};
    WordOrder float_order = WordOrder::kAbcd;
    SteadyTime heartbeat_epoch{};  // heartbeat counts 10 ms ticks since this time
};

// Everything beyond the measurement that goes into the image.
struct ImageExtras {
    CommandState commands{};
    std::uint16_t command_counter = 0;
    std::uint16_t last_command_error = 0;
};

// Fills the whole image (0..70) from the newest measurement (nullopt = none yet)
// at time `now`. Pure function: used by the server just before each reply.
void encode_image(RegisterImage& image, const std::optional<Measurement>& latest, SteadyTime now,
                  const EncodeOptions& options, const ImageExtras& extras);

// Word helpers (also used by tests and clients to decode).
void put_u32(std::uint16_t* regs, std::uint32_t v);
void put_i32(std::uint16_t* regs, std::int32_t v);
void put_f32(std::uint16_t* regs, float v, WordOrder order);
[[nodiscard]] std::uint32_t get_u32(const std::uint16_t* regs);
[[nodiscard]] std::int32_t get_i32(const std::uint16_t* regs);
[[nodiscard]] float get_f32(const std::uint16_t* regs, WordOrder order);

// Scaling helpers: round to nearest; non-finite or out-of-range -> kInvalidI32.
[[nodiscard]] std::int32_t scale_i32(double value, double scale);
// Round and saturate to 0..65535; non-finite -> 0.
[[nodiscard]] std::uint16_t scale_u16(double value, double scale);

}  // namespace protocol
