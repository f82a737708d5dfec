// The same registers read by two independent real clients: Debian's mbpoll and
// pymodbus (/usr/bin/python3), against the live server.
#include <gtest/gtest.h>

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "protocol/server.hpp"
#include "test_support.hpp"

using namespace protocol;
using namespace std::chrono_literals;

namespace {

std::string run_command(const std::string& cmd, int* status) {
    std::string out;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) {
        *status = -1;
        return out;
    }
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    *status = ::pclose(p);
    return out;
}

// A command's output, line by line.
std::vector<std::string> lines_of(const std::string& out) {
    std::vector<std::string> lines;
    std::istringstream is(out);
    for (std::string line; std::getline(is, line);) lines.push_back(line);
    return lines;
}

bool have(const char* path) { return ::access(path, X_OK) == 0; }

struct External : ::testing::Test {
    std::unique_ptr<Server> server;
    RegisterImage expected{};
    void SetUp() override {
        ServerConfig cfg;
        cfg.bind_address = "127.0.0.1";
        cfg.port = 0;
        cfg.stale_limit = 3600s;  // the value must stay valid while the external process runs
        server = std::make_unique<Server>(cfg);
        server->start();
        Measurement m = ptest::make_measurement(123457, std::chrono::steady_clock::now());
        server->publish(m);
        // What every client must see (time-dependent registers excluded by the checks).
        ptest::Client c(server->port());
        ASSERT_TRUE(c.connect());
        ASSERT_EQ(c.read(0, reg::count, expected.data()), reg::count);
        ASSERT_TRUE(expected[reg::status] & status_bit::valid);
    }
    void TearDown() override { server->stop(); }
    static bool time_dependent(int a) {
        return a == reg::heartbeat || a == reg::age_ms || a == reg::f_age_ms || a == reg::f_age_ms + 1;
    }
};

using ProtocolExternalClients = External;

}  // namespace

TEST_F(ProtocolExternalClients, MbpollReadsHoldingAndInputRegisters) {
    ASSERT_TRUE(have("/usr/bin/mbpoll")) << "/usr/bin/mbpoll missing (Debian mbpoll, installed by scripts/setup.sh)";
    for (const char* type : {"4:hex", "3:hex"}) {
        const std::string cmd = "timeout 20 /usr/bin/mbpoll -m tcp -a 1 -r 1 -c 70 -t " + std::string(type) +
                                " -o 2 -p " + std::to_string(server->port()) + " -1 127.0.0.1 2>&1";
        int status = 0;
        const std::string out = run_command(cmd, &status);
        ASSERT_EQ(status, 0) << out;
        // Lines look like "[12]: \t0x2F1C"
        int seen = 0;
        for (const std::string& line : lines_of(out)) {
            unsigned ref = 0, value = 0;
            if (std::sscanf(line.c_str(), "[%u]: %x", &ref, &value) != 2) continue;
            ASSERT_GE(ref, 1u);
            ASSERT_LE(ref, 70u);
            const int a = static_cast<int>(ref) - 1;
            if (!time_dependent(a)) {
                EXPECT_EQ(value, expected[static_cast<std::size_t>(a)]) << type << " reg " << a;
            }
            ++seen;
        }
        EXPECT_EQ(seen, 70) << out;
    }
    // A write by mbpoll reaches the command state.
    int status = 0;
    const std::string out = run_command("timeout 20 /usr/bin/mbpoll -m tcp -a 1 -r 70 -t 4 -p " +
                                            std::to_string(server->port()) + " -1 127.0.0.1 31337 2>&1",
                                        &status);
    ASSERT_EQ(status, 0) << out;
    EXPECT_EQ(server->command_state().plc_heartbeat, 31337);
}

TEST_F(ProtocolExternalClients, PymodbusReadsAndWrites) {
    ASSERT_TRUE(have("/usr/bin/python3")) << "/usr/bin/python3 missing (Debian python3, installed by scripts/setup.sh)";
    int status = 0;
    const std::string probe = run_command("/usr/bin/python3 -c 'import pymodbus.client' 2>&1", &status);
    ASSERT_EQ(status, 0) << "python3-pymodbus missing (installed by scripts/setup.sh): " << probe;
    const std::string cmd = "timeout 30 /usr/bin/python3 " PROTOCOL_TEST_DIR "/read_registers.py " +
                            std::to_string(server->port()) + " 2>&1";
    const std::string out = run_command(cmd, &status);
    ASSERT_EQ(status, 0) << out;
    int blocks = 0;
    for (const std::string& line : lines_of(out)) {
        std::istringstream ls(line);
        std::string key;
        ls >> key;
        if (key == "holding:" || key == "input:") {
            std::vector<unsigned> v;
            unsigned x;
            while (ls >> x) v.push_back(x);
            ASSERT_EQ(v.size(), 70u) << line;
            for (int a = 0; a < 70; ++a)
                if (!time_dependent(a)) {
                    EXPECT_EQ(v[static_cast<std::size_t>(a)], expected[static_cast<std::size_t>(a)]) << key << a;
                }
            ++blocks;
        } else if (key == "write06:" || key == "write16:") {
            std::string r;
            ls >> r;
            EXPECT_EQ(r, "ok") << line;
        } else if (key == "exception:") {
            int code = 0;
            ls >> code;
            EXPECT_EQ(code, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS) << line;
        } else if (key == "exception_value:") {
            int code = 0;
            ls >> code;
            EXPECT_EQ(code, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE) << line;
        }
    }
    EXPECT_EQ(blocks, 2) << out;
    const auto cs = server->command_state();
    EXPECT_EQ(cs.plc_heartbeat, 4242);
    EXPECT_EQ(cs.travel_speed_mm_s, 321);
    EXPECT_EQ(cs.expected_spacing_x100, 2500);
    EXPECT_TRUE(cs.enable);  // the refused write changed nothing
}
