#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "protocol/register_map.hpp"
#include "test_support.hpp"

using namespace protocol;
using namespace std::chrono_literals;

namespace {

const SteadyTime kT0 = SteadyTime{} + 1h;

Measurement good(SteadyTime capture) {
    Measurement m;
    m.sequence = 0x0001'0002'0003'0004ULL;
    m.frame_id = 0xDEADBEEF;
    m.capture_time = capture;
    m.found = true;
    m.mode = Mode::kTracking;
    m.groove_offset_mm = -12.345;
    m.calibration_offset_mm = 7.5;
    m.spacing_mm = 19.845;
    m.heading_deg = -1.23;
    m.curvature_per_m = 0.004567;
    m.confidence_groove = 0.9876;
    m.confidence_calibration = 1.5;  // clamped to 1
    m.fps = 123.456;
    m.latency_ms = 4.26;
    m.camera_connected = true;
    return m;
}

RegisterImage encode(const std::optional<Measurement>& m, SteadyTime now, WordOrder wo = WordOrder::kAbcd,
                     CommandState cs = {}) {
    RegisterImage img{};
    EncodeOptions o;
    o.stale_limit = 200ms;
    o.float_order = wo;
    o.heartbeat_epoch = kT0;
    encode_image(img, m, now, o, ImageExtras{cs, 5, 0});
    return img;
}

// The two registers put_i32 / put_u32 / put_f32 write, first register first.
using Words = std::array<std::uint16_t, 2>;
Words i32_words(std::int32_t v) {
    Words r{};
    put_i32(r.data(), v);
    return r;
}
Words u32_words(std::uint32_t v) {
    Words r{};
    put_u32(r.data(), v);
    return r;
}
Words f32_words(float v, WordOrder wo) {
    Words r{};
    put_f32(r.data(), v, wo);
    return r;
}

}  // namespace

TEST(ProtocolRegisterMap, GoldenWordsInt32AndFloat) {
    EXPECT_EQ(i32_words(-1234), (Words{0xFFFF, 0xFB2E}));  // 0xFFFFFB2E
    EXPECT_EQ(i32_words(kInvalidI32), (Words{0x8000, 0x0000}));
    EXPECT_EQ(u32_words(0x12345678u), (Words{0x1234, 0x5678}));
    EXPECT_EQ(f32_words(10.0f, WordOrder::kAbcd), (Words{0x4120, 0x0000}));  // 0x41200000
    EXPECT_EQ(f32_words(10.0f, WordOrder::kCdab), (Words{0x0000, 0x4120}));
    EXPECT_EQ(f32_words(-1.5f, WordOrder::kAbcd), (Words{0xBFC0, 0x0000}));        // 0xBFC00000
    EXPECT_EQ(f32_words(3.14159274f, WordOrder::kAbcd), (Words{0x4049, 0x0FDB}));  // 0x40490FDB
    const Words r = f32_words(3.14159274f, WordOrder::kCdab);
    EXPECT_EQ(r, (Words{0x0FDB, 0x4049}));
    EXPECT_EQ(get_f32(r.data(), WordOrder::kCdab), 3.14159274f);
}

TEST(ProtocolRegisterMap, ScalingRoundsAndGuards) {
    EXPECT_EQ(scale_i32(-12.345, 1000.0), -12345);
    EXPECT_EQ(scale_i32(0.0004, 1000.0), 0);
    EXPECT_EQ(scale_i32(NAN, 1000.0), kInvalidI32);
    EXPECT_EQ(scale_i32(INFINITY, 1.0), kInvalidI32);
    EXPECT_EQ(scale_i32(3e9, 1.0), kInvalidI32);
    EXPECT_EQ(scale_i32(-2147483648.0, 1.0), kInvalidI32);
    EXPECT_EQ(scale_i32(2147483647.0, 1.0), 2147483647);
    EXPECT_EQ(scale_u16(123.456, 100.0), 12346);
    EXPECT_EQ(scale_u16(-1.0, 100.0), 0);
    EXPECT_EQ(scale_u16(1e9, 1.0), 65535);
    EXPECT_EQ(scale_u16(NAN, 1.0), 0);
}

TEST(ProtocolRegisterMap, EncodesEveryRegisterOfAValidMeasurement) {
    const auto img = encode(good(kT0), kT0 + 37ms + 500us);
    EXPECT_EQ(img[reg::status], status_bit::valid | status_bit::tracking | status_bit::camera_connected |
                                    status_bit::enabled | status_bit::found);
    EXPECT_EQ(img[reg::mode], 1);
    EXPECT_EQ(img[reg::sequence], 0x0003);  // low 32 bits of the sequence, high word first
    EXPECT_EQ(img[reg::sequence + 1], 0x0004);
    EXPECT_EQ(img[reg::frame_id], 0xDEAD);
    EXPECT_EQ(img[reg::frame_id + 1], 0xBEEF);
    EXPECT_EQ(img[reg::heartbeat], 3);  // 37.5 ms / 10 ms
    EXPECT_EQ(img[reg::age_ms], 37);
    EXPECT_EQ(get_i32(&img[reg::groove_offset_um]), -12345);
    EXPECT_EQ(img[reg::groove_offset_um], 0xFFFF);
    EXPECT_EQ(img[reg::groove_offset_um + 1], 0xCFC7);
    EXPECT_EQ(get_i32(&img[reg::calibration_offset_um]), 7500);
    EXPECT_EQ(get_i32(&img[reg::spacing_um]), 19845);
    EXPECT_EQ(get_i32(&img[reg::heading_cdeg]), -123);
    EXPECT_EQ(get_i32(&img[reg::curvature_upm]), 4567);
    EXPECT_EQ(img[reg::confidence_groove], 9876);
    EXPECT_EQ(img[reg::confidence_calibration], 10000);
    EXPECT_EQ(img[reg::fps_x100], 12346);
    EXPECT_EQ(img[reg::latency_x10], 43);
    EXPECT_EQ(img[reg::command_counter], 5);
    EXPECT_EQ(img[reg::stale_limit_ms], 200);
    EXPECT_EQ(img[reg::map_version], kRegisterMapVersion);
    for (int a = 27; a < 32; ++a) EXPECT_EQ(img[a], 0) << a;
    EXPECT_EQ(get_u32(&img[reg::f_sequence]), 0x00030004u);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_groove_offset_mm], WordOrder::kAbcd), -12.345f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_calibration_offset_mm], WordOrder::kAbcd), 7.5f);
    EXPECT_EQ(img[reg::f_calibration_offset_mm], 0x40F0);  // 7.5f = 0x40F00000
    EXPECT_EQ(img[reg::f_calibration_offset_mm + 1], 0x0000);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_spacing_mm], WordOrder::kAbcd), 19.845f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_heading_deg], WordOrder::kAbcd), -1.23f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_curvature_per_m], WordOrder::kAbcd), 0.004567f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_confidence_groove], WordOrder::kAbcd), 0.9876f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_confidence_calibration], WordOrder::kAbcd), 1.0f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_fps], WordOrder::kAbcd), 123.456f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_latency_ms], WordOrder::kAbcd), 4.26f);
    EXPECT_FLOAT_EQ(get_f32(&img[reg::f_age_ms], WordOrder::kAbcd), 37.5f);
    EXPECT_EQ(img[reg::f_word_order], 0);
    for (int a = 55; a < 64; ++a) EXPECT_EQ(img[a], 0) << a;
    EXPECT_EQ(img[reg::cmd_enable], 1);
}

TEST(ProtocolRegisterMap, CdabWordOrderSwapsOnlyFloatWords) {
    const auto a = encode(good(kT0), kT0 + 1ms, WordOrder::kAbcd);
    const auto c = encode(good(kT0), kT0 + 1ms, WordOrder::kCdab);
    EXPECT_EQ(c[reg::f_word_order], 1);
    EXPECT_EQ(c[reg::f_calibration_offset_mm], 0x0000);
    EXPECT_EQ(c[reg::f_calibration_offset_mm + 1], 0x40F0);
    for (std::uint16_t f = reg::f_groove_offset_mm; f <= reg::f_age_ms; f += 2) {
        EXPECT_EQ(a[f], c[f + 1]) << f;
        EXPECT_EQ(a[f + 1], c[f]) << f;
    }
    for (std::uint16_t i = 0; i < reg::float_block + 2; ++i) EXPECT_EQ(a[i], c[i]) << i;
}

TEST(ProtocolRegisterMap, StalenessDropsValidAndSetsSentinels) {
    const Measurement m = good(kT0);
    auto img = encode(m, kT0 + 200ms);  // exactly at the limit: still valid
    EXPECT_TRUE(img[reg::status] & status_bit::valid);
    EXPECT_FALSE(img[reg::status] & status_bit::stale);
    img = encode(m, kT0 + 200ms + 1us);
    EXPECT_FALSE(img[reg::status] & status_bit::valid);
    EXPECT_TRUE(img[reg::status] & status_bit::stale);
    EXPECT_EQ(img[reg::age_ms], 200);  // age tells the truth
    for (auto a : {reg::groove_offset_um, reg::calibration_offset_um, reg::spacing_um, reg::heading_cdeg,
                   reg::curvature_upm})
        EXPECT_EQ(get_i32(&img[a]), kInvalidI32) << a;
    EXPECT_EQ(img[reg::f_groove_offset_mm], 0x7FC0);
    EXPECT_EQ(img[reg::f_groove_offset_mm + 1], 0x0000);
    EXPECT_TRUE(std::isnan(get_f32(&img[reg::f_calibration_offset_mm], WordOrder::kAbcd)));
    // sequence/frame id still tell which measurement is meant
    EXPECT_EQ(get_u32(&img[reg::sequence]), 0x00030004u);

    img = encode(m, kT0 + 70s);  // saturating age
    EXPECT_EQ(img[reg::age_ms], 65535);
    img = encode(m, kT0 - 5ms);  // capture in the future: age 0
    EXPECT_EQ(img[reg::age_ms], 0);
}

TEST(ProtocolRegisterMap, CameraDisconnectedFaultNotFoundAreInvalid) {
    Measurement m = good(kT0);
    m.camera_connected = false;
    auto img = encode(m, kT0);
    EXPECT_FALSE(img[reg::status] & status_bit::valid);
    EXPECT_FALSE(img[reg::status] & status_bit::camera_connected);
    EXPECT_EQ(get_i32(&img[reg::groove_offset_um]), kInvalidI32);

    m = good(kT0);
    m.fault = true;
    img = encode(m, kT0);
    EXPECT_EQ(img[reg::status] & (status_bit::valid | status_bit::fault), status_bit::fault);

    m = good(kT0);
    m.found = false;
    m.mode = Mode::kLost;
    img = encode(m, kT0);
    EXPECT_EQ(img[reg::status] & (status_bit::valid | status_bit::lost | status_bit::found), status_bit::lost);
    EXPECT_EQ(get_i32(&img[reg::calibration_offset_um]), kInvalidI32);

    m = good(kT0);
    m.groove_offset_mm = NAN;
    img = encode(m, kT0);
    EXPECT_FALSE(img[reg::status] & status_bit::valid);
}

// The PLC's enable is part of valid, from the command state the image is encoded
// with: disabled -> not valid, sentinels; re-enabled -> valid only for a frame
// captured at or after the enable.
TEST(ProtocolRegisterMap, EnableIsPartOfValid) {
    CommandState cs;
    cs.enable = false;
    auto img = encode(good(kT0), kT0 + 1ms, WordOrder::kAbcd, cs);
    EXPECT_EQ(img[reg::status] & (status_bit::valid | status_bit::enabled), 0);
    EXPECT_TRUE(img[reg::status] & status_bit::found);
    EXPECT_EQ(get_i32(&img[reg::groove_offset_um]), kInvalidI32);
    EXPECT_TRUE(std::isnan(get_f32(&img[reg::f_groove_offset_mm], WordOrder::kAbcd)));

    cs.enable = true;
    cs.enabled_since = kT0 + 1us;  // enabled just after the frame was captured
    img = encode(good(kT0), kT0 + 1ms, WordOrder::kAbcd, cs);
    EXPECT_EQ(img[reg::status] & (status_bit::valid | status_bit::enabled), status_bit::enabled);
    EXPECT_EQ(get_i32(&img[reg::groove_offset_um]), kInvalidI32);

    cs.enabled_since = kT0;  // a frame captured at the enable counts
    img = encode(good(kT0), kT0 + 1ms, WordOrder::kAbcd, cs);
    EXPECT_TRUE(img[reg::status] & status_bit::valid);
    EXPECT_EQ(get_i32(&img[reg::groove_offset_um]), -12345);
}

TEST(ProtocolRegisterMap, NoMeasurementYet) {
    CommandState cs;
    cs.enable = false;
    cs.plc_heartbeat = 77;
    cs.travel_speed_mm_s = 120;
    const auto img = encode(std::nullopt, kT0 + 1s, WordOrder::kAbcd, cs);
    EXPECT_EQ(img[reg::status], status_bit::stale);
    EXPECT_EQ(img[reg::age_ms], 65535);
    EXPECT_EQ(img[reg::heartbeat], 100);
    EXPECT_EQ(get_i32(&img[reg::groove_offset_um]), kInvalidI32);
    EXPECT_EQ(img[reg::plc_heartbeat_echo], 77);
    EXPECT_EQ(img[reg::cmd_plc_heartbeat], 77);
    EXPECT_EQ(img[reg::cmd_travel_speed], 120);
    EXPECT_EQ(img[reg::cmd_enable], 0);
}

TEST(ProtocolRegisterMap, HeartbeatWraps) {
    const auto img = encode(std::nullopt, kT0 + 655360ms + 20ms);
    EXPECT_EQ(img[reg::heartbeat], 2);
}

TEST(ProtocolRegisterMap, CommandValidation) {
    CommandLimits l;
    EXPECT_TRUE(command_value_valid(reg::cmd_enable, 0, l));
    EXPECT_TRUE(command_value_valid(reg::cmd_enable, 1, l));
    EXPECT_FALSE(command_value_valid(reg::cmd_enable, 2, l));
    EXPECT_FALSE(command_value_valid(reg::cmd_force_redetect, 2, l));
    EXPECT_TRUE(command_value_valid(reg::cmd_travel_speed, 1000, l));
    EXPECT_FALSE(command_value_valid(reg::cmd_travel_speed, 1001, l));
    EXPECT_TRUE(command_value_valid(reg::cmd_expected_spacing, 0, l));
    EXPECT_FALSE(command_value_valid(reg::cmd_expected_spacing, 99, l));
    EXPECT_TRUE(command_value_valid(reg::cmd_expected_spacing, 100, l));
    EXPECT_TRUE(command_value_valid(reg::cmd_expected_spacing, 50000, l));
    EXPECT_FALSE(command_value_valid(reg::cmd_expected_spacing, 50001, l));
    EXPECT_TRUE(command_value_valid(reg::cmd_plc_heartbeat, 65535, l));
    EXPECT_FALSE(command_value_valid(reg::status, 0, l));
    EXPECT_FALSE(command_value_valid(reg::command_block_end, 0, l));
    // Job select: 0..job_count-1 (one job by default, the top-level settings).
    EXPECT_TRUE(command_value_valid(reg::cmd_job, 0, l));
    EXPECT_FALSE(command_value_valid(reg::cmd_job, 1, l));
    CommandLimits three = l;
    three.job_count = 3;
    EXPECT_TRUE(command_value_valid(reg::cmd_job, 2, three));
    EXPECT_FALSE(command_value_valid(reg::cmd_job, 3, three));
    EXPECT_FALSE(command_value_valid(reg::cmd_job, 0xFFFF, three));
}

TEST(ProtocolRegisterMap, TestMeasurementsAreSelfConsistent) {
    // The consistency checker used by the concurrency test accepts what the encoder produces.
    for (std::uint64_t s = 1; s < 500; ++s) {
        RegisterImage img{};
        EncodeOptions o;
        o.stale_limit = 10s;
        encode_image(img, ptest::make_measurement(s, kT0), kT0, o, {});
        EXPECT_EQ(ptest::check_consistent(img.data(), reg::count, WordOrder::kAbcd), "") << s;
        // And it detects a mix of two measurements.
        RegisterImage other{};
        encode_image(other, ptest::make_measurement(s + 1, kT0), kT0, o, {});
        std::copy(other.begin() + reg::groove_offset_um, other.begin() + reg::groove_offset_um + 2,
                  img.begin() + reg::groove_offset_um);
        if ((s % 7) != 0 && (s % 11) != 0 && ((s + 1) % 7) != 0 && ((s + 1) % 11) != 0) {
            EXPECT_NE(ptest::check_consistent(img.data(), reg::count, WordOrder::kAbcd), "") << s;
        }
    }
}
