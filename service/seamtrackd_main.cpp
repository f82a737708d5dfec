// seamtrackd: the seam tracking service. Parses the configuration, starts the
// camera, the engine, the Modbus server and the HTTP server, then waits for
// SIGINT/SIGTERM and shuts everything down cleanly (exit 0). A bad
// configuration or a port in use ends it at once with exit code 2 and one line
// naming the problem. SIGHUP re-reads the configuration: an invalid one is
// refused (logged, counted, shown in /status) and the service runs on as it was.
#include <csignal>
#include <cstdio>
#include <ctime>
#include <memory>
#include <optional>
#include <exception>
#include <iostream>

#include <opencv2/core/utility.hpp>
#include <spdlog/spdlog.h>

#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/daemon/systemd_notify.hpp"
#include "service/seamtrackd_loop_hook.hpp"
#include "service/sources/aravis_runtime.hpp"

#ifndef SEAMTRACK_VERSION
#define SEAMTRACK_VERSION "unknown"
#endif

using namespace seamtrack::service;

namespace {

std::string url(const ListenAddress& a, std::uint16_t port) {
    return "http://" + a.host + ":" + std::to_string(port) + "/";
}

}  // namespace

int main(int argc, char** argv) {
    // Signals are taken synchronously by this thread only (sigtimedwait): block
    // them before any other thread exists so every thread inherits the mask.
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGTERM);
    sigaddset(&stop_signals, SIGHUP);
    pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
    std::signal(SIGPIPE, SIG_IGN);
    // A file-size limit (RLIMIT_FSIZE) must fail the write (EFBIG), not kill the service.
    std::signal(SIGXFSZ, SIG_IGN);

    std::optional<ServiceConfig> parsed;
    try {
        parsed = parse_command_line(argc, argv, SEAMTRACK_VERSION);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "seamtrackd: %s\n", e.what());
        return 2;
    }
    if (!parsed) return 0;  // --help, --version, --print-config
    const ServiceConfig cfg = *parsed;

    spdlog::set_level(spdlog::level::from_str(cfg.log_level));
    spdlog::set_pattern("%Y-%m-%d %H:%M:%S.%e %^%-5l%$ %v");
    cv::setNumThreads(cfg.engine.threads);

    SystemdNotifier systemd;
    int rc = 0;
    {
        Daemon daemon(cfg, SEAMTRACK_VERSION);
        try {
            daemon.start();
        } catch (const std::exception& e) {
            spdlog::critical("cannot start: {}", e.what());
            std::fprintf(stderr, "seamtrackd: cannot start: %s\n", e.what());
            daemon.stop();
            aravis_shutdown_at_exit();
            return 2;
        }
        const std::string web = url(cfg.http.listen, daemon.http_port());
        spdlog::info("seamtrackd {} running: camera {}{}", SEAMTRACK_VERSION, cfg.camera.source,
                     cfg.config_file.empty() ? "" : ", config " + cfg.config_file);
        spdlog::info("Modbus TCP: {}:{} (registers: docs/registers.md)", cfg.modbus.listen.host, daemon.modbus_port());
        spdlog::info("live page: {}  metrics: {}metrics  snapshot: {}snapshot.jpg  status: {}status", web, web, web,
                     web);
        systemd.ready("running, camera " + cfg.camera.source);

        // A test build's hook (seamtrackd_loop_hook.hpp); none in the shipped binary.
        const std::unique_ptr<MainLoopHook> hook = make_main_loop_hook();

        // Wait for a stop signal; meanwhile ping the systemd watchdog while the engine is healthy.
        const auto ping = systemd.recommended_ping_interval();
        long wait_ms = ping.count() > 0 ? std::max<long>(10, static_cast<long>(ping.count() / 1000)) : 1000;
        if (hook) wait_ms = std::min<long>(wait_ms, static_cast<long>(hook->max_wait().count()));
        for (;;) {
            if (hook) hook->on_tick(daemon);
            timespec ts{wait_ms / 1000, (wait_ms % 1000) * 1000000L};
            const int sig = sigtimedwait(&stop_signals, nullptr, &ts);
            if (sig == SIGINT || sig == SIGTERM) {
                spdlog::info("{} received: stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
                break;
            }
            if (sig == SIGHUP) {
                spdlog::info("SIGHUP received: reloading the configuration");
                daemon.reload([&] {
                    CommandLine cl = interpret_command_line(argc, argv, SEAMTRACK_VERSION);
                    return std::move(cl.config);
                });
            }
            if (daemon.healthy()) systemd.watchdog();
        }
        systemd.stopping("stopping");
        daemon.stop();
        spdlog::info("stopped cleanly");
    }
    aravis_shutdown_at_exit();
    return rc;
}
