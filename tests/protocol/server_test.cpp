// Integration tests: a mock PLC (libmodbus client) against the live server on 127.0.0.1.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>

#include "clock/fake_clock.hpp"
#include "protocol/server.hpp"
#include "test_support.hpp"

using namespace protocol;
using namespace std::chrono_literals;

namespace {

struct ServerFixture : ::testing::Test {
    std::shared_ptr<seamtrack::FakeClock> clock = std::make_shared<seamtrack::FakeClock>();
    ServerConfig config = [] {
        ServerConfig c;
        c.bind_address = "127.0.0.1";
        c.port = 0;
        return c;
    }();
    std::unique_ptr<Server> server;
    std::mutex cmd_mutex;
    std::vector<Command> commands;

    void start() {
        server = std::make_unique<Server>(config, clock);
        server->set_command_callback([this](const Command& c) {
            std::lock_guard l(cmd_mutex);
            commands.push_back(c);
        });
        server->start();
        ASSERT_NE(server->port(), 0);
    }
    std::vector<Command> received() {
        std::lock_guard l(cmd_mutex);
        return commands;
    }
    Measurement sample() const {
        Measurement m;
        m.sequence = 1001;
        m.frame_id = 555;
        m.capture_time = clock->now();
        m.found = true;
        m.mode = Mode::kTracking;
        m.groove_offset_mm = -3.217;
        m.calibration_offset_mm = 12.5;
        m.spacing_mm = 15.717;
        m.heading_deg = 0.42;
        m.curvature_per_m = -0.0021;
        m.confidence_groove = 0.93;
        m.confidence_calibration = 0.88;
        m.fps = 59.94;
        m.latency_ms = 3.3;
        m.camera_connected = true;
        return m;
    }
    void TearDown() override {
        if (server) server->stop();
    }
};

using ProtocolServer = ServerFixture;

}  // namespace

TEST_F(ProtocolServer, ReadsEveryBlockWithFunction03And04) {
    start();
    server->publish(sample());
    clock->advance(12ms);
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t h[reg::count]{}, in[reg::count]{};
    ASSERT_EQ(c.read(0, reg::count, h), reg::count);  // whole map in one request
    ASSERT_EQ(c.read_input(0, reg::count, in), reg::count);
    for (int i = 0; i < reg::count; ++i) EXPECT_EQ(h[i], in[i]) << i;
    EXPECT_EQ(h[reg::status], status_bit::valid | status_bit::tracking | status_bit::camera_connected |
                                  status_bit::enabled | status_bit::found);
    EXPECT_EQ(h[reg::mode], 1);
    EXPECT_EQ(get_u32(h + reg::sequence), 1001u);
    EXPECT_EQ(get_u32(h + reg::frame_id), 555u);
    EXPECT_EQ(h[reg::age_ms], 12);
    EXPECT_EQ(get_i32(h + reg::groove_offset_um), -3217);
    EXPECT_EQ(get_i32(h + reg::calibration_offset_um), 12500);
    EXPECT_EQ(get_i32(h + reg::spacing_um), 15717);
    EXPECT_EQ(get_i32(h + reg::heading_cdeg), 42);
    EXPECT_EQ(get_i32(h + reg::curvature_upm), -2100);
    EXPECT_EQ(h[reg::confidence_groove], 9300);
    EXPECT_EQ(h[reg::confidence_calibration], 8800);
    EXPECT_EQ(h[reg::fps_x100], 5994);
    EXPECT_EQ(h[reg::latency_x10], 33);
    EXPECT_EQ(h[reg::map_version], kRegisterMapVersion);
    EXPECT_EQ(h[reg::stale_limit_ms], 200);
    EXPECT_EQ(get_u32(h + reg::f_sequence), 1001u);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_groove_offset_mm, WordOrder::kAbcd), -3.217f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_calibration_offset_mm, WordOrder::kAbcd), 12.5f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_spacing_mm, WordOrder::kAbcd), 15.717f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_heading_deg, WordOrder::kAbcd), 0.42f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_curvature_per_m, WordOrder::kAbcd), -0.0021f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_confidence_groove, WordOrder::kAbcd), 0.93f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_fps, WordOrder::kAbcd), 59.94f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_latency_ms, WordOrder::kAbcd), 3.3f);
    EXPECT_FLOAT_EQ(get_f32(h + reg::f_age_ms, WordOrder::kAbcd), 12.0f);
    EXPECT_EQ(h[reg::cmd_enable], 1);

    // Each block on its own, with both functions, equals the whole-map read.
    struct Block { int start, count; };
    for (const Block b : {Block{0, 32}, Block{32, 32}, Block{64, 6}, Block{8, 4}, Block{34, 2}}) {
        std::uint16_t part[125]{};
        ASSERT_EQ(c.read(b.start, b.count, part), b.count);
        for (int i = 0; i < b.count; ++i) EXPECT_EQ(part[i], h[b.start + i]) << b.start + i;
        ASSERT_EQ(c.read_input(b.start, b.count, part), b.count);
        for (int i = 0; i < b.count; ++i) EXPECT_EQ(part[i], h[b.start + i]) << b.start + i;
    }
}

TEST_F(ProtocolServer, FloatMirrorWordOrderCdab) {
    config.float_word_order = WordOrder::kCdab;
    start();
    server->publish(sample());
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t f[32]{};
    ASSERT_EQ(c.read(32, 32, f), 32);
    EXPECT_EQ(f[reg::f_word_order - 32], 1);
    EXPECT_FLOAT_EQ(get_f32(f + 4, WordOrder::kCdab), 12.5f);  // 0x41480000 -> words 0x0000, 0x4148
    EXPECT_EQ(f[4], 0x0000);
    EXPECT_EQ(f[5], 0x4148);
    EXPECT_EQ(get_u32(f), 1001u);  // the sequence copy stays high word first
}

TEST_F(ProtocolServer, WritesEachCommand) {
    start();
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    ASSERT_EQ(c.write(reg::cmd_enable, 0), 1);
    ASSERT_EQ(c.write(reg::cmd_force_redetect, 1), 1);
    ASSERT_EQ(c.write(reg::cmd_reset_counters, 1), 1);
    ASSERT_EQ(c.write(reg::cmd_travel_speed, 250), 1);
    ASSERT_EQ(c.write(reg::cmd_expected_spacing, 1500), 1);
    ASSERT_EQ(c.write(reg::cmd_plc_heartbeat, 0x55AA), 1);
    EXPECT_TRUE(ptest::same_commands(server->command_state(),
                                     {.enable = false, .travel_speed_mm_s = 250, .expected_spacing_x100 = 1500,
                                      .plc_heartbeat = 0x55AA, .redetect_requests = 1, .reset_requests = 1}));
    std::uint16_t r[reg::count]{};
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_EQ(r[reg::plc_heartbeat_echo], 0x55AA);
    EXPECT_EQ(r[reg::status] & status_bit::enabled, 0);
    EXPECT_EQ(r[reg::command_counter], 6);
    EXPECT_EQ(r[reg::cmd_enable], 0);
    EXPECT_EQ(r[reg::cmd_force_redetect], 0);
    EXPECT_EQ(r[reg::cmd_reset_counters], 0);
    EXPECT_EQ(r[reg::cmd_travel_speed], 250);
    EXPECT_EQ(r[reg::cmd_expected_spacing], 1500);
    EXPECT_EQ(r[reg::cmd_plc_heartbeat], 0x55AA);

    // Function 16 over the whole command block.
    ASSERT_EQ(c.write_many(reg::cmd_enable, {1, 1, 0, 800, 0, 7}), 6);
    EXPECT_TRUE(ptest::same_commands(server->command_state(),
                                     {.enable = true, .travel_speed_mm_s = 800, .expected_spacing_x100 = 0,
                                      .plc_heartbeat = 7, .redetect_requests = 2, .reset_requests = 1}));

    const auto cmds = received();
    ASSERT_EQ(cmds.size(), 11u);
    const CommandKind expect[] = {
        CommandKind::kEnable,          CommandKind::kForceRedetect,   CommandKind::kResetCounters,
        CommandKind::kTravelSpeed,     CommandKind::kExpectedSpacing, CommandKind::kPlcHeartbeat,
        CommandKind::kEnable,          CommandKind::kForceRedetect,   CommandKind::kTravelSpeed,
        CommandKind::kExpectedSpacing, CommandKind::kPlcHeartbeat};
    for (std::size_t i = 0; i < cmds.size(); ++i) EXPECT_EQ(cmds[i].kind, expect[i]) << i;
    EXPECT_EQ(cmds[3].value, 250);
    EXPECT_EQ(cmds[8].value, 800);
    EXPECT_EQ(server->counters().commands_accepted, 7u);
}

TEST_F(ProtocolServer, ExceptionsForBadFunctionAddressAndValue) {
    start();
    server->publish(sample());
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[125]{};
    // Bad function codes
    EXPECT_EQ(c.raw({1, 0x01, 0, 0, 0, 8}), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    EXPECT_EQ(c.raw({1, 0x05, 0, 64, 0xFF, 0}), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    EXPECT_EQ(c.raw({1, 0x17, 0, 0, 0, 2, 0xEA, 0x60, 0, 1, 2, 0, 1}), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    EXPECT_EQ(c.raw({1, 0x16, 0, 64, 0xFF, 0xFF, 0, 0}), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    EXPECT_EQ(c.raw({1, 0x2B, 0x0E, 1, 0}), MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
    // Bad addresses
    EXPECT_EQ(c.read(71, 1, r), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
    EXPECT_EQ(c.read_input(61, 11, r), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
    EXPECT_EQ(c.write(reg::groove_offset_um, 1), -1);  // read-only
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
    EXPECT_EQ(c.write(71, 1), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
    EXPECT_EQ(c.write_many(62, {0, 0, 1}), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
    // Bad quantities (raw: the libmodbus client refuses them locally)
    EXPECT_EQ(c.raw({1, 0x03, 0, 0, 0, 126}), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    EXPECT_EQ(c.raw({1, 0x04, 0, 0, 0, 0}), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    // Bad values change nothing
    const auto before = server->command_state();
    EXPECT_EQ(c.write(reg::cmd_enable, 2), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    EXPECT_EQ(c.write(reg::cmd_travel_speed, 5000), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    EXPECT_EQ(c.write(reg::cmd_expected_spacing, 50), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    EXPECT_EQ(c.write_many(reg::cmd_enable, {0, 0, 0, 100, 60000, 9}), -1);
    EXPECT_EQ(ptest::exception_of_last_error(), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    const auto after = server->command_state();
    EXPECT_EQ(before.enable, after.enable);
    EXPECT_EQ(before.travel_speed_mm_s, after.travel_speed_mm_s);
    EXPECT_EQ(before.expected_spacing_x100, after.expected_spacing_x100);
    EXPECT_EQ(before.plc_heartbeat, after.plc_heartbeat);
    EXPECT_TRUE(received().empty());
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_EQ(r[reg::last_command_error], MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    EXPECT_EQ(r[reg::command_counter], 0);
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), -3217);  // the connection still works

    const auto s = server->counters();
    EXPECT_EQ(s.exceptions_by_code[1], 5u);
    EXPECT_EQ(s.exceptions_by_code[2], 5u);
    EXPECT_EQ(s.exceptions_by_code[3], 6u);
    EXPECT_EQ(s.requests_by_function[0x17], 1u);
    EXPECT_EQ(s.commands_rejected, 7u);
}

TEST_F(ProtocolServer, StalenessWithFakeClock) {
    start();
    const SteadyTime t0 = clock->now();
    Measurement m = sample();
    server->publish(m);
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[reg::count]{};
    clock->advance(150ms);
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_TRUE(r[reg::status] & status_bit::valid);
    EXPECT_EQ(r[reg::age_ms], 150);
    clock->advance(51ms);  // 201 ms > 200 ms limit
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_FALSE(r[reg::status] & status_bit::valid);
    EXPECT_TRUE(r[reg::status] & status_bit::stale);
    EXPECT_EQ(r[reg::age_ms], 201);
    EXPECT_EQ(r[reg::heartbeat], 20);
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), kInvalidI32);
    EXPECT_EQ(get_i32(r + reg::calibration_offset_um), kInvalidI32);
    EXPECT_TRUE(std::isnan(get_f32(r + reg::f_groove_offset_mm, WordOrder::kAbcd)));
    EXPECT_EQ(get_u32(r + reg::sequence), 1001u);

    clock->advance(100s);
    ASSERT_EQ(c.read(reg::age_ms, 1, r), 1);
    EXPECT_EQ(r[0], 65535);

    m.sequence = 1002;
    m.capture_time = clock->now();
    server->publish(m);
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_TRUE(r[reg::status] & status_bit::valid);
    EXPECT_EQ(r[reg::age_ms], 0);
    EXPECT_EQ(get_u32(r + reg::sequence), 1002u);
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), -3217);

    m.camera_connected = false;
    m.sequence = 1003;
    server->publish(m);
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_FALSE(r[reg::status] & (status_bit::valid | status_bit::camera_connected));
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), kInvalidI32);

    server->clear_measurement();
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_EQ(r[reg::status] & (status_bit::valid | status_bit::stale), status_bit::stale);
    EXPECT_EQ(r[reg::age_ms], 65535);
    (void)t0;
}

// Issue 15: the PLC's enable = 0 withdraws valid in the reply to the very next
// read, not once the next frame has been processed. Nothing new is published
// between the write and the read: the server alone must apply it.
TEST_F(ProtocolServer, EnableZeroWithdrawsValidInTheVeryNextRead) {
    start();
    server->publish(sample());
    clock->advance(5ms);
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[reg::count]{};
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    ASSERT_TRUE(r[reg::status] & status_bit::valid);

    ASSERT_EQ(c.write(reg::cmd_enable, 0), 1);  // function 06
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_EQ(r[reg::status] & (status_bit::valid | status_bit::enabled), 0) << std::hex << r[reg::status];
    EXPECT_TRUE(r[reg::status] & status_bit::found) << "found still tells what the engine saw";
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), kInvalidI32);
    EXPECT_EQ(get_i32(r + reg::calibration_offset_um), kInvalidI32);
    EXPECT_TRUE(std::isnan(get_f32(r + reg::f_groove_offset_mm, WordOrder::kAbcd)));
    EXPECT_EQ(get_u32(r + reg::sequence), 1001u);  // still names the measurement
    EXPECT_EQ(r[reg::cmd_enable], 0);

    // The same through function 16 (the whole command block, as a PLC writes it
    // every cycle), on a second connection that only reads.
    ASSERT_EQ(c.write(reg::cmd_enable, 1), 1);
    clock->advance(1ms);
    Measurement m = sample();
    m.sequence = 1002;
    m.capture_time = clock->now();
    server->publish(m);
    ptest::Client reader(server->port());
    ASSERT_TRUE(reader.connect());
    ASSERT_EQ(reader.read(0, reg::count, r), reg::count);
    ASSERT_TRUE(r[reg::status] & status_bit::valid);
    ASSERT_EQ(c.write_many(reg::cmd_enable, {0, 0, 0, 0, 0, 0}), 6);
    ASSERT_EQ(reader.read(0, reg::count, r), reg::count);
    EXPECT_EQ(r[reg::status] & (status_bit::valid | status_bit::enabled), 0) << std::hex << r[reg::status];
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), kInvalidI32);
}

// enable 0 -> 1: valid comes back with the first measurement whose frame was
// captured after the write, not from one taken while output was disabled
// (docs/registers.md, "Enable").
TEST_F(ProtocolServer, EnableOneValidatesOnlyFramesCapturedAfterIt) {
    start();
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[reg::count]{};
    ASSERT_EQ(c.write(reg::cmd_enable, 0), 1);
    server->publish(sample());  // captured while disabled
    clock->advance(5ms);
    ASSERT_EQ(c.write(reg::cmd_enable, 1), 1);
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_EQ(r[reg::status] & (status_bit::valid | status_bit::enabled), status_bit::enabled)
        << std::hex << r[reg::status];
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), kInvalidI32);

    clock->advance(10ms);  // the next frame
    Measurement m = sample();
    m.sequence = 1002;
    m.capture_time = clock->now();
    server->publish(m);
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_TRUE(r[reg::status] & status_bit::valid) << std::hex << r[reg::status];
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), -3217);

    // Writing enable = 1 again (a PLC rewriting its command block every cycle)
    // is no new enable: the measurement stays valid.
    clock->advance(1ms);
    ASSERT_EQ(c.write_many(reg::cmd_enable, {1, 0, 0, 0, 0, 0}), 6);
    ASSERT_EQ(c.write(reg::cmd_enable, 1), 1);
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_TRUE(r[reg::status] & status_bit::valid) << std::hex << r[reg::status];
    EXPECT_EQ(get_i32(r + reg::groove_offset_um), -3217);
}

TEST_F(ProtocolServer, ConfigurableStaleLimit) {
    config.stale_limit = 50ms;
    start();
    server->publish(sample());
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[reg::count]{};
    clock->advance(50ms);
    ASSERT_EQ(c.read(0, 26, r), 26);
    EXPECT_TRUE(r[reg::status] & status_bit::valid);
    EXPECT_EQ(r[reg::stale_limit_ms], 50);
    clock->advance(1ms);
    ASSERT_EQ(c.read(0, 26, r), 26);
    EXPECT_FALSE(r[reg::status] & status_bit::valid);
}

TEST_F(ProtocolServer, IdleTimeoutWithFakeClock) {
    config.timeouts.idle_timeout = 5s;
    start();
    ptest::RawSocket s(server->port());
    ASSERT_TRUE(s.ok());
    ASSERT_TRUE(s.send_all(ptest::adu(1, 1, ptest::read_pdu(3, 0, 2))));
    std::uint8_t rsp[13];
    ASSERT_TRUE(s.recv_exact(rsp, sizeof rsp));
    clock->advance(4s);
    EXPECT_FALSE(s.closed_by_peer(100ms));
    clock->advance(2s);
    EXPECT_TRUE(s.closed_by_peer(3000ms));
    EXPECT_TRUE(ptest::wait_until([&] { return server->counters().connections_closed_idle == 1; }));
    EXPECT_TRUE(ptest::wait_until([&] { return server->counters().connections_open == 0; }));
}

TEST_F(ProtocolServer, ByteTimeoutDropsStalledPartialFrame) {
    start();
    ptest::RawSocket s(server->port());
    ASSERT_TRUE(s.ok());
    const auto req = ptest::adu(1, 1, ptest::read_pdu(3, 0, 2));
    ASSERT_TRUE(s.send_all(req.data(), 5));
    ASSERT_TRUE(ptest::wait_until([&] { return server->counters().bytes_received == 5; }));
    clock->advance(40ms);
    EXPECT_FALSE(s.closed_by_peer(50ms));
    clock->advance(20ms);  // 60 ms since the last byte > 50 ms
    EXPECT_TRUE(s.closed_by_peer(3000ms));
    EXPECT_TRUE(ptest::wait_until([&] { return server->counters().connections_closed_timeout == 1; }));
}

TEST_F(ProtocolServer, ConnectionCapDropsOldestIdle) {
    config.max_connections = 2;
    config.evict_min_idle = 1s;
    start();
    std::uint16_t r[2]{};
    ptest::Client a(server->port());
    ASSERT_TRUE(a.connect());
    ASSERT_EQ(a.read(0, 2, r), 2);
    clock->advance(500ms);
    ptest::Client b(server->port());
    ASSERT_TRUE(b.connect());
    ASSERT_EQ(b.read(0, 2, r), 2);
    clock->advance(2s);  // both idle >= 1 s, a is the oldest
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    ASSERT_EQ(c.read(0, 2, r), 2);
    EXPECT_EQ(a.read(0, 2, r), -1);  // evicted
    ASSERT_EQ(b.read(0, 2, r), 2);   // b and c now active
    ptest::Client d(server->port());
    ASSERT_TRUE(d.connect());        // TCP accepts, the server refuses (nobody idle long enough)
    EXPECT_EQ(d.read(0, 2, r), -1);
    ASSERT_EQ(b.read(0, 2, r), 2);
    ASSERT_EQ(c.read(0, 2, r), 2);
    const auto s = server->counters();
    EXPECT_EQ(s.connections_evicted, 1u);
    EXPECT_EQ(s.connections_refused, 1u);
    EXPECT_EQ(s.connections_open, 2u);
}

TEST_F(ProtocolServer, AllowListRefusesOtherAddresses) {
    config.allowed_clients = {"127.0.0.2"};
    start();
    std::uint16_t r[2]{};
    {
        ptest::Client c(server->port());  // from 127.0.0.1
        ASSERT_TRUE(c.connect());
        EXPECT_EQ(c.read(0, 2, r), -1);
    }
    EXPECT_TRUE(ptest::wait_until([&] { return server->counters().connections_refused == 1; }));
    // From 127.0.0.2 (source-bound raw socket)
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in src{};
    src.sin_family = AF_INET;
    src.sin_addr.s_addr = htonl(0x7F000002);
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&src), sizeof src), 0);
    sockaddr_in dst{};
    dst.sin_family = AF_INET;
    dst.sin_port = htons(server->port());
    dst.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&dst), sizeof dst), 0);
    ptest::RawSocket s(0);  // placeholder, adopt fd
    s.fd = fd;
    ASSERT_TRUE(s.send_all(ptest::adu(3, 1, ptest::read_pdu(4, 0, 1))));
    std::uint8_t rsp[11];
    ASSERT_TRUE(s.recv_exact(rsp, sizeof rsp));
    EXPECT_EQ(rsp[7], 0x04);
    EXPECT_EQ(server->counters().connections_accepted, 1u);
}

TEST_F(ProtocolServer, BindAddressIsHonoured) {
    start();  // 127.0.0.1 only
    ptest::Client other(server->port(), 2s, "127.0.0.2");
    EXPECT_FALSE(other.connect());
    ptest::Client c(server->port());
    EXPECT_TRUE(c.connect());
    ServerConfig bad;
    bad.bind_address = "not-an-ip";
    EXPECT_THROW(Server(bad, clock).start(), std::invalid_argument);
}

TEST_F(ProtocolServer, CountersForMetrics) {
    start();
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[10]{};
    for (int i = 0; i < 5; ++i) ASSERT_EQ(c.read(0, 10, r), 10);
    for (int i = 0; i < 3; ++i) ASSERT_EQ(c.read_input(0, 10, r), 10);
    ASSERT_EQ(c.write(reg::cmd_plc_heartbeat, 1), 1);
    ASSERT_EQ(c.write_many(reg::cmd_plc_heartbeat, {2}), 1);
    EXPECT_EQ(c.raw({1, 0x01, 0, 0, 0, 1}), 1);
    const auto s = server->counters();
    EXPECT_EQ(s.requests_by_function[3], 5u);
    EXPECT_EQ(s.requests_by_function[4], 3u);
    EXPECT_EQ(s.requests_by_function[6], 1u);
    EXPECT_EQ(s.requests_by_function[16], 1u);
    EXPECT_EQ(s.requests_by_function[1], 1u);
    EXPECT_EQ(s.requests_total, 11u);
    EXPECT_EQ(s.exceptions_total, 1u);
    EXPECT_EQ(s.connections_accepted, 1u);
    EXPECT_EQ(s.connections_open, 1u);
    // 8 reads of 12 bytes, 06: 12, 16: 15, raw 01: 12
    EXPECT_EQ(s.bytes_received, 8u * 12 + 12 + 15 + 12);
    // reads: 9 + 20 = 29 bytes each, 06 echo 12, 16 reply 12, exception 9
    // (the server counts sent bytes just after the client may already have them)
    EXPECT_TRUE(ptest::wait_until([&] { return server->counters().bytes_sent == 8u * 29 + 12 + 12 + 9; }))
        << server->counters().bytes_sent;
}

TEST_F(ProtocolServer, StartStopRestart) {
    start();
    const auto port = server->port();
    EXPECT_THROW(server->start(), std::logic_error);
    server->stop();
    EXPECT_FALSE(server->running());
    server->stop();  // idempotent
    ptest::Client c(port);
    EXPECT_FALSE(c.connect());
    server->start();
    ptest::Client c2(server->port());
    EXPECT_TRUE(c2.connect());
    std::uint16_t r[1]{};
    EXPECT_EQ(c2.read(0, 1, r), 1);
}

TEST_F(ProtocolServer, ClientThatNeverReadsDoesNotStallOthers) {
    config.max_pending_output = 4096;
    start();
    server->publish(sample());
    ptest::RawSocket hog(server->port());
    ASSERT_TRUE(hog.ok());
    const auto req = ptest::adu(1, 1, ptest::read_pdu(3, 0, reg::count));
    // Pipeline requests without ever reading replies until our send buffer is full.
    long sent = 0;
    const auto deadline = std::chrono::steady_clock::now() + 3s;
    while (sent < 200000 && std::chrono::steady_clock::now() < deadline) {
        const ssize_t k = ::send(hog.fd, req.data(), req.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        if (k < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            FAIL() << "send: " << std::strerror(errno);
        }
        if (static_cast<std::size_t>(k) != req.size()) break;
        ++sent;
    }
    EXPECT_GT(sent, 100);
    RecordProperty("pipelined_unread_requests", std::to_string(sent));
    ptest::Client c(server->port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[reg::count]{};
    for (int i = 0; i < 20; ++i) ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    EXPECT_EQ(get_u32(r + reg::sequence), 1001u);
    // The server stopped reading the hog instead of buffering without bound.
    EXPECT_LT(server->counters().requests_total, static_cast<std::uint64_t>(sent) + 21);
}
