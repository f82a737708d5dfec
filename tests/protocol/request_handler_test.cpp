#include <gtest/gtest.h>

#include <random>

#include "protocol/request_handler.hpp"
#include "test_support.hpp"

using namespace protocol;
using namespace std::chrono_literals;
using Bytes = std::vector<std::uint8_t>;

namespace {

const SteadyTime kT0 = SteadyTime{} + 1h;

struct Fixture : ::testing::Test {
    Counters counters;
    HandlerConfig config = [] {
        HandlerConfig c;
        c.encode.heartbeat_epoch = kT0;
        return c;
    }();
    RequestHandler handler{config, counters};
    std::vector<Command> commands;
    std::optional<Measurement> latest;

    void SetUp() override {
        handler.set_command_callback([this](const Command& c) { commands.push_back(c); });
        Measurement m;
        m.sequence = 42;
        m.frame_id = 7;
        m.capture_time = kT0;
        m.found = true;
        m.mode = Mode::kTracking;
        m.groove_offset_mm = 1.5;
        m.calibration_offset_mm = -2.25;
        m.camera_connected = true;
        latest = m;
    }
    Bytes run(const Bytes& adu, bool expect_ok = true) {
        Bytes out;
        EXPECT_EQ(handler.handle(adu, latest, kT0 + 10ms, out), expect_ok);
        return out;
    }
    Bytes read(std::uint8_t fc, std::uint16_t addr, std::uint16_t qty) {
        return run(ptest::adu(0x0102, 1, ptest::read_pdu(fc, addr, qty)));
    }
    std::uint16_t reg_value(std::uint16_t addr) {
        const Bytes r = read(0x03, addr, 1);
        EXPECT_EQ(r.size(), 11u);
        return static_cast<std::uint16_t>((r[9] << 8) | r[10]);
    }
    static Bytes exception(std::uint16_t tid, std::uint8_t unit, std::uint8_t fc, std::uint8_t code) {
        return {static_cast<std::uint8_t>(tid >> 8), static_cast<std::uint8_t>(tid), 0, 0, 0, 3, unit,
                static_cast<std::uint8_t>(fc | 0x80), code};
    }
};

using ProtocolRequestHandler = Fixture;

}  // namespace

TEST(ProtocolFraming, CheckFrame) {
    std::size_t len = 0;
    Bytes ok = ptest::adu(1, 1, ptest::read_pdu(3, 0, 1));
    EXPECT_EQ(check_frame(ok, &len), FrameStatus::kComplete);
    EXPECT_EQ(len, 12u);
    for (std::size_t n = 0; n < ok.size(); ++n)
        EXPECT_EQ(check_frame(std::span(ok).first(n), &len), FrameStatus::kIncomplete) << n;
    Bytes bad_pid = ok;
    bad_pid[3] = 1;
    EXPECT_EQ(check_frame(bad_pid, &len), FrameStatus::kInvalid);
    EXPECT_EQ(check_frame(std::span(bad_pid).first(4), &len), FrameStatus::kInvalid);
    Bytes bad_len = ok;
    bad_len[5] = 1;  // only the unit id, no function code
    EXPECT_EQ(check_frame(bad_len, &len), FrameStatus::kInvalid);
    bad_len[4] = 0x01;
    bad_len[5] = 0x00;  // 256 > 254
    EXPECT_EQ(check_frame(bad_len, &len), FrameStatus::kInvalid);
    bad_len[4] = 0;
    bad_len[5] = 254;  // legal maximum, incomplete
    EXPECT_EQ(check_frame(bad_len, &len), FrameStatus::kIncomplete);
}

TEST_F(ProtocolRequestHandler, ReadHoldingGoldenBytes) {
    const Bytes r = run({0x12, 0x34, 0x00, 0x00, 0x00, 0x06, 0x11, 0x03, 0x00, 0x02, 0x00, 0x02});
    // sequence 42 = 0x0000002A at 2..3
    const Bytes expect{0x12, 0x34, 0x00, 0x00, 0x00, 0x07, 0x11, 0x03, 0x04, 0x00, 0x00, 0x00, 0x2A};
    EXPECT_EQ(r, expect);
}

TEST_F(ProtocolRequestHandler, ReadInputSameImageAsHolding) {
    const Bytes h = read(0x03, 0, reg::count);
    const Bytes i = read(0x04, 0, reg::count);
    ASSERT_EQ(h.size(), 9u + 2 * reg::count);
    ASSERT_EQ(i.size(), h.size());
    EXPECT_TRUE(std::equal(h.begin() + 8, h.end(), i.begin() + 8));
    // groove offset 1.5 mm = 1500 um = 0x000005DC at register 8
    EXPECT_EQ(h[9 + 16], 0x00);
    EXPECT_EQ(h[9 + 17], 0x00);
    EXPECT_EQ(h[9 + 18], 0x05);
    EXPECT_EQ(h[9 + 19], 0xDC);
    // calibration offset float -2.25f = 0xC0100000 at 36..37
    EXPECT_EQ(h[9 + 72], 0xC0);
    EXPECT_EQ(h[9 + 73], 0x10);
    EXPECT_EQ(h[9 + 74], 0x00);
    EXPECT_EQ(h[9 + 75], 0x00);
}

TEST_F(ProtocolRequestHandler, MaxReadAndExceptions) {
    EXPECT_EQ(read(0x03, 0, 0), exception(0x0102, 1, 0x03, 3));
    EXPECT_EQ(read(0x03, 0, 126), exception(0x0102, 1, 0x03, 3));
    EXPECT_EQ(read(0x03, 0, 72), exception(0x0102, 1, 0x03, 2));
    EXPECT_EQ(read(0x04, 70, 2), exception(0x0102, 1, 0x04, 2));
    EXPECT_EQ(read(0x04, 71, 1), exception(0x0102, 1, 0x04, 2));
    EXPECT_EQ(read(0x03, 70, 1).size(), 11u);  // the job register (map version 2)
    EXPECT_EQ(read(0x03, 0xFFFF, 125), exception(0x0102, 1, 0x03, 2));
    EXPECT_EQ(read(0x03, 69, 1).size(), 11u);
    // Functions that are not served
    for (std::uint8_t fc : {0x01, 0x02, 0x05, 0x07, 0x08, 0x0F, 0x11, 0x14, 0x15, 0x16, 0x17, 0x18, 0x2B, 0x41, 0x80, 0xFF}) {
        const Bytes r = run(ptest::adu(9, 3, {fc, 0x00, 0x40, 0x00, 0x01, 0x00, 0x40, 0x00, 0x01, 0x02, 0x00, 0x01}));
        EXPECT_EQ(r, exception(9, 3, fc, 1)) << int(fc);
    }
    // Known function with wrong PDU length
    EXPECT_EQ(run(ptest::adu(5, 1, {0x03, 0x00, 0x00, 0x00})), exception(5, 1, 0x03, 3));
    EXPECT_EQ(run(ptest::adu(5, 1, {0x03, 0x00, 0x00, 0x00, 0x01, 0x00})), exception(5, 1, 0x03, 3));
    EXPECT_EQ(run(ptest::adu(5, 1, {0x06, 0x00, 0x40, 0x00})), exception(5, 1, 0x06, 3));
    EXPECT_EQ(run(ptest::adu(5, 1, {0x10, 0x00, 0x40, 0x00, 0x01, 0x02, 0x00})), exception(5, 1, 0x10, 3));
    EXPECT_EQ(run(ptest::adu(5, 1, {0x10, 0x00, 0x40, 0x00, 0x01, 0x04, 0x00, 0x01, 0x00, 0x01})),
              exception(5, 1, 0x10, 3));
    const auto s = counters.snapshot();
    EXPECT_EQ(s.exceptions_by_code[1], 16u);
    EXPECT_EQ(s.requests_by_function[0x17], 1u);
}

TEST_F(ProtocolRequestHandler, WriteSingleCommands) {
    EXPECT_EQ(reg_value(reg::cmd_enable), 1);
    Bytes req = ptest::adu(7, 1, {0x06, 0x00, 64, 0x00, 0x00});
    EXPECT_EQ(run(req), req);  // echo
    EXPECT_FALSE(handler.command_state().enable);
    EXPECT_EQ(reg_value(reg::cmd_enable), 0);
    EXPECT_EQ(reg_value(reg::status) & status_bit::enabled, 0);

    req = ptest::adu(8, 1, {0x06, 0x00, 65, 0x00, 0x01});
    EXPECT_EQ(run(req), req);
    EXPECT_EQ(reg_value(reg::cmd_force_redetect), 0);  // pulse reads back 0
    EXPECT_EQ(handler.command_state().redetect_requests, 1u);

    run(ptest::adu(8, 1, {0x06, 0x00, 66, 0x00, 0x01}));
    run(ptest::adu(8, 1, {0x06, 0x00, 67, 0x01, 0x2C}));  // 300 mm/s
    run(ptest::adu(8, 1, {0x06, 0x00, 68, 0x07, 0xD0}));  // 20.00 mm
    run(ptest::adu(8, 1, {0x06, 0x00, 69, 0xAB, 0xCD}));
    EXPECT_EQ(handler.command_state().reset_requests, 1u);
    EXPECT_EQ(reg_value(reg::cmd_travel_speed), 300);
    EXPECT_EQ(reg_value(reg::cmd_expected_spacing), 2000);
    EXPECT_EQ(reg_value(reg::plc_heartbeat_echo), 0xABCD);
    EXPECT_EQ(reg_value(reg::command_counter), 6);
    ASSERT_EQ(commands.size(), 6u);
    EXPECT_EQ(commands[0].kind, CommandKind::kEnable);
    EXPECT_EQ(commands[1].kind, CommandKind::kForceRedetect);
    EXPECT_EQ(commands[2].kind, CommandKind::kResetCounters);
    EXPECT_EQ(commands[3].kind, CommandKind::kTravelSpeed);
    EXPECT_EQ(commands[3].value, 300);
    EXPECT_EQ(commands[4].kind, CommandKind::kExpectedSpacing);
    EXPECT_EQ(commands[5].kind, CommandKind::kPlcHeartbeat);
    EXPECT_EQ(commands[5].value, 0xABCD);
}

TEST_F(ProtocolRequestHandler, RefusedWritesChangeNothing) {
    const Bytes before = read(0x03, 0, reg::count);
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 0x00, 0x00, 0x01})), exception(1, 1, 0x06, 2));  // read-only
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 63, 0x00, 0x01})), exception(1, 1, 0x06, 2));
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 71, 0x00, 0x01})), exception(1, 1, 0x06, 2));
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 70, 0x00, 0x01})), exception(1, 1, 0x06, 3));  // job 1 of 1
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 64, 0x00, 0x02})), exception(1, 1, 0x06, 3));
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 67, 0x03, 0xE9})), exception(1, 1, 0x06, 3));  // 1001
    EXPECT_EQ(run(ptest::adu(1, 1, {0x06, 0x00, 68, 0x00, 0x63})), exception(1, 1, 0x06, 3));  // 99
    // FC16: one bad value among good ones -> nothing applied
    EXPECT_EQ(run(ptest::adu(1, 1, {0x10, 0x00, 67, 0x00, 0x02, 0x04, 0x00, 0x64, 0xFF, 0xFF})),
              exception(1, 1, 0x10, 3));
    // FC16 spanning out of the command block
    EXPECT_EQ(run(ptest::adu(1, 1, {0x10, 0x00, 70, 0x00, 0x02, 0x04, 0x00, 0x00, 0x00, 0x01})),
              exception(1, 1, 0x10, 2));
    EXPECT_EQ(run(ptest::adu(1, 1, {0x10, 0x00, 63, 0x00, 0x02, 0x04, 0x00, 0x01, 0x00, 0x01})),
              exception(1, 1, 0x10, 2));
    EXPECT_TRUE(commands.empty());
    Bytes after = read(0x03, 0, reg::count);
    // Only the last-command-error register (24) differs.
    EXPECT_EQ(after[9 + 2 * reg::last_command_error + 1], 2);
    after[9 + 2 * reg::last_command_error + 1] = before[9 + 2 * reg::last_command_error + 1];
    EXPECT_EQ(before, after);
    EXPECT_EQ(counters.snapshot().commands_rejected, 10u);
}

TEST_F(ProtocolRequestHandler, WriteMultipleWholeCommandBlock) {
    const Bytes req = ptest::adu(0x2222, 1, {0x10, 0x00, 64, 0x00, 0x06, 0x0C, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00,
                                             0x00, 0xC8, 0x03, 0xE8, 0x12, 0x34});
    const Bytes expect{0x22, 0x22, 0x00, 0x00, 0x00, 0x06, 0x01, 0x10, 0x00, 64, 0x00, 0x06};
    EXPECT_EQ(run(req), expect);
    EXPECT_TRUE(ptest::same_commands(handler.command_state(),
                                     {.enable = true, .travel_speed_mm_s = 200, .expected_spacing_x100 = 1000,
                                      .plc_heartbeat = 0x1234, .redetect_requests = 1, .reset_requests = 0}));
    ASSERT_EQ(commands.size(), 5u);  // reset 0 = no pulse
    EXPECT_EQ(reg_value(reg::cmd_force_redetect), 0);
    EXPECT_EQ(reg_value(reg::plc_heartbeat_echo), 0x1234);
}

TEST_F(ProtocolRequestHandler, BadFramingIsDropped) {
    Bytes adu = ptest::adu(1, 1, ptest::read_pdu(3, 0, 1));
    Bytes bad = adu;
    bad[2] = 0x01;
    EXPECT_TRUE(run(bad, false).empty());
    Bytes longer = adu;
    longer.push_back(0);  // length field does not match the buffer
    EXPECT_TRUE(run(longer, false).empty());
    EXPECT_TRUE(run(Bytes(adu.begin(), adu.end() - 1), false).empty());
}

// Bounded random-input test over the same function the fuzzer drives: every
// well-framed request gets exactly one well-formed reply echoing the header.
TEST_F(ProtocolRequestHandler, RandomRequestsAlwaysGetWellFormedReplies) {
    std::mt19937 rng(12345);
    const std::uint8_t interesting_fc[] = {0x03, 0x04, 0x06, 0x10, 0x17, 0x01, 0x2B, 0x16};
    const auto before = handler.command_state();
    int replies = 0;
    for (int i = 0; i < 200000; ++i) {
        const std::size_t pdu_len = 1 + rng() % (i % 10 == 0 ? 253 : 12);
        Bytes pdu(pdu_len);
        for (auto& b : pdu) b = static_cast<std::uint8_t>(rng());
        if (rng() % 2) pdu[0] = interesting_fc[rng() % 8];
        if (pdu_len >= 5 && rng() % 2) {  // plausible addresses
            pdu[1] = 0;
            pdu[2] = static_cast<std::uint8_t>(rng() % 80);
        }
        const auto tid = static_cast<std::uint16_t>(rng());
        const Bytes req = ptest::adu(tid, static_cast<std::uint8_t>(rng()), pdu);
        Bytes out;
        ASSERT_TRUE(handler.handle(req, latest, kT0 + std::chrono::milliseconds(i), out));
        ASSERT_GE(out.size(), 9u);
        ASSERT_LE(out.size(), kMaxAduLength);
        std::size_t len = 0;
        ASSERT_EQ(check_frame(out, &len), FrameStatus::kComplete);
        ASSERT_EQ(len, out.size());
        ASSERT_EQ(out[0], req[0]);
        ASSERT_EQ(out[1], req[1]);
        ASSERT_EQ(out[6], req[6]);
        ASSERT_EQ(out[7] & 0x7F, pdu[0] & 0x7F);
        ++replies;
    }
    EXPECT_EQ(replies, 200000);
    // Whatever was accepted stayed within the validated ranges.
    const auto cs = handler.command_state();
    EXPECT_LE(cs.travel_speed_mm_s, config.limits.travel_speed_max_mm_s);
    EXPECT_TRUE(cs.expected_spacing_x100 == 0 ||
                (cs.expected_spacing_x100 >= 100 && cs.expected_spacing_x100 <= 50000));
    (void)before;
}

namespace {

// Three jobs configured (0, 1, 2): register 70 accepts 0..2.
HandlerConfig three_jobs() {
    HandlerConfig c;
    c.encode.heartbeat_epoch = kT0;
    c.limits.job_count = 3;
    return c;
}
struct ProtocolRequestHandlerJobs : ::testing::Test {
    Counters counters;
    RequestHandler handler{three_jobs(), counters};
    std::vector<Command> commands;
    std::optional<Measurement> latest;
    void SetUp() override {
        handler.set_command_callback([this](const Command& c) { commands.push_back(c); });
        Measurement m;
        m.sequence = 1;
        m.capture_time = kT0;
        m.found = true;
        m.camera_connected = true;
        latest = m;
    }
    Bytes run(const Bytes& adu) {
        Bytes out;
        EXPECT_TRUE(handler.handle(adu, latest, kT0 + 10ms, out));
        return out;
    }
    std::uint16_t reg_value(std::uint16_t addr) {
        const Bytes r = run(ptest::adu(0x0102, 1, ptest::read_pdu(0x03, addr, 1)));
        EXPECT_EQ(r.size(), 11u);
        return static_cast<std::uint16_t>((r[9] << 8) | r[10]);
    }
};

}  // namespace

TEST_F(ProtocolRequestHandlerJobs, AJobWriteIsEchoedAndHandedOn) {
    EXPECT_EQ(reg_value(reg::map_version), 2);
    EXPECT_EQ(run(ptest::adu(5, 1, {0x06, 0x00, 70, 0x00, 0x02})),
              (Bytes{0, 5, 0, 0, 0, 6, 1, 0x06, 0x00, 70, 0x00, 0x02}));
    ASSERT_EQ(commands.size(), 1u);
    EXPECT_EQ(commands[0].kind, CommandKind::kJob);
    EXPECT_EQ(commands[0].value, 2);
    EXPECT_EQ(handler.command_state().job, 2);
    EXPECT_EQ(reg_value(reg::cmd_job), 2);  // what the PLC asked for
    // Register 27 is the job the newest measurement was made with: still 0 until the
    // engine has processed a frame with job 2.
    EXPECT_EQ(reg_value(reg::active_job), 0);
    latest->job = 2;
    EXPECT_EQ(reg_value(reg::active_job), 2);
}

TEST_F(ProtocolRequestHandlerJobs, AnUnknownJobIsRefusedWithException03AndNothingChanges) {
    ASSERT_EQ(run(ptest::adu(5, 1, {0x06, 0x00, 70, 0x00, 0x01})).size(), 12u);  // job 1
    commands.clear();
    const Bytes before = run(ptest::adu(0x0102, 1, ptest::read_pdu(0x03, 0, reg::count)));
    const auto state_before = handler.command_state();
    // 06: job 3 of 0..2, and 0xFFFF.
    EXPECT_EQ(run(ptest::adu(6, 1, {0x06, 0x00, 70, 0x00, 0x03})), (Bytes{0, 6, 0, 0, 0, 3, 1, 0x86, 3}));
    EXPECT_EQ(run(ptest::adu(7, 1, {0x06, 0x00, 70, 0xFF, 0xFF})), (Bytes{0, 7, 0, 0, 0, 3, 1, 0x86, 3}));
    // 16: a good heartbeat with a bad job: nothing of the request is applied.
    EXPECT_EQ(run(ptest::adu(8, 1, {0x10, 0x00, 69, 0x00, 0x02, 0x04, 0x12, 0x34, 0x00, 0x09})),
              (Bytes{0, 8, 0, 0, 0, 3, 1, 0x90, 3}));
    EXPECT_TRUE(commands.empty());
    EXPECT_TRUE(ptest::same_commands(handler.command_state(), state_before));
    EXPECT_EQ(handler.command_state().job, 1);
    Bytes after = run(ptest::adu(0x0102, 1, ptest::read_pdu(0x03, 0, reg::count)));
    // Only the last-command-error register (24) differs: 3.
    EXPECT_EQ(after[9 + 2 * reg::last_command_error + 1], 3);
    after[9 + 2 * reg::last_command_error + 1] = before[9 + 2 * reg::last_command_error + 1];
    EXPECT_EQ(before, after);
    EXPECT_EQ(reg_value(reg::cmd_job), 1);
}
