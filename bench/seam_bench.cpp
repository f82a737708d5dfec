// seam_bench: speed of each detector stage and of the whole detection at three
// resolutions, with the plain OpenCV Hough pipeline measured in the same run as
// the baseline (speed and accuracy both reported against it).
//
//   build/bin/seam_bench [--threads=N] [benchmark flags]   (default: one thread)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <opencv2/calib3d.hpp>

#include "bench/hough_baseline.hpp"
#include "service/daemon/frame_undistorter.hpp"
#include "sim/scene_generator.hpp"
#include "vision/groove_detector.hpp"
#include "vision/internal/arht.hpp"
#include "vision/internal/edge_image.hpp"
#include "vision/internal/map_score.hpp"
#include "vision/internal/subpixel_fit.hpp"
#include "vision/internal/tabu_search.hpp"
#include "vision/tracking_engine.hpp"

using namespace seamtrack::vision;

namespace {

constexpr int kFrames = 24;

struct Sequence {
    SceneSpec spec;
    std::vector<SceneFrame> frames;
};

// A realistic mix: pitched camera, rust, scratches, glare, a little flame; bevel groove.
const Sequence& sequence(int w, int h, int frames = kFrames) {
    static std::map<std::pair<int, int>, Sequence> cache;
    auto it = cache.find({w, frames});
    if (it != cache.end()) return it->second;
    Sequence s;
    s.spec.camera.width = w;
    s.spec.camera.height = h;
    s.spec.camera.cx = (w - 1) / 2.0;
    s.spec.camera.cy = (h - 1) / 2.0;
    s.spec.camera.focal_px = 1700.0 * w / 640.0;
    s.spec.camera.pitch_deg = 6;
    s.spec.groove = GrooveStyle::kBevel;
    s.spec.curvature_per_m = 1.0;
    s.spec.flame = 0.3;
    SceneGenerator gen(s.spec, 2026);
    for (int n = 0; n < frames; ++n) s.frames.push_back(gen.render(n));
    return cache.emplace(std::make_pair(w, frames), std::move(s)).first->second;
}

DetectorConfig config_for(const Sequence& s) {
    DetectorConfig c;
    c.camera = s.spec.camera;
    c.line_spacing_mm = s.spec.line_spacing_mm;
    return c;
}

// Share of frames with both lines within the scorer's tolerance, and mean groove error.
void accuracy_counters(benchmark::State& state, const Sequence& s, const std::vector<Measurement>& ms) {
    const int w = s.spec.camera.width;
    const double tol = 2.0 * std::max(1.0, w / 768.0);
    int good = 0;
    double gerr = 0;
    int gn = 0;
    for (size_t i = 0; i < ms.size(); ++i) {
        bool ok = ms[i].found;
        for (int line = 0; line < 2; ++line) {
            double e = 0;
            int k = 0;
            for (size_t y = 0; y < s.frames[i].truth_x[line].size(); y += 4) {
                const double t = s.frames[i].truth_x[line][y];
                if (!std::isfinite(t) || t < 0 || t >= w) continue;
                e += std::abs(ms[i].model.x(line, static_cast<double>(y)) - t);
                ++k;
            }
            e = (ms[i].found && k) ? e / k : 1e3;
            ok = ok && e <= tol;
            if (line == kGroove) { gerr += std::min(e, 100.0); ++gn; }
        }
        good += ok;
    }
    state.counters["acc_both"] = static_cast<double>(good) / static_cast<double>(ms.size());
    state.counters["groove_err_px"] = gn ? gerr / gn : 0;
}

// Per-frame detection over the sequence (timed), then accuracy over one untimed pass.
template <class Detector>
void run_detector(benchmark::State& state, const Sequence& s, Detector& det) {
    std::vector<Measurement> ms(kFrames);
    size_t i = 0;
    for (auto _ : state) {
        ms[i % kFrames] = det.detect(s.frames[i % kFrames].image, i % kFrames);
        benchmark::DoNotOptimize(ms[i % kFrames]);
        ++i;
    }
    for (int n = 0; n < kFrames; ++n) ms[n] = det.detect(s.frames[n].image, n);
    accuracy_counters(state, s, ms);
    state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Detect(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    GrooveDetector det(config_for(s));
    run_detector(state, s, det);
}

// The tracking engine over a 120-frame sequence in order: it locks on frame 0, then
// tracks, with its periodic full re-detection (every 30 frames) inside the timed frames,
// so ms_p99 includes those. At the wrap the engine restarts (untimed).
constexpr int kTrackFrames = 120;
void BM_Track(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), kTrackFrames);
    TrackingConfig tc;
    tc.travel_mm_per_frame = s.spec.travel_mm_per_frame;
    TrackingEngine eng(config_for(s), tc);
    std::vector<double> per_frame;
    std::uint64_t id = 0;
    for (auto _ : state) {
        const int n = static_cast<int>(id % kTrackFrames);
        if (n == 0) {
            state.PauseTiming();
            eng.reset();
            eng.process(s.frames[0].image, id++);
            state.ResumeTiming();
            continue;
        }
        const auto t0 = std::chrono::steady_clock::now();
        Measurement m = eng.process(s.frames[n].image, id++);
        per_frame.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        benchmark::DoNotOptimize(m);
    }
    eng.reset();
    std::vector<Measurement> ms(kTrackFrames);
    for (int n = 0; n < kTrackFrames; ++n) ms[n] = eng.process(s.frames[n].image, 1000000 + n);
    accuracy_counters(state, s, ms);
    std::sort(per_frame.begin(), per_frame.end());
    if (!per_frame.empty()) {
        state.counters["ms_p50"] = per_frame[per_frame.size() / 2];
        state.counters["ms_p99"] = per_frame[std::min(per_frame.size() - 1, static_cast<size_t>(0.99 * per_frame.size()))];
    }
    state.counters["tracking_share"] =
        static_cast<double>(eng.stats().frames_tracking) / static_cast<double>(std::max<std::uint64_t>(1, eng.stats().frames));
}

// range(2): Canny thresholds, 0 = low (finds faint lines), 1 = textbook 50/150.
void BM_HoughBaseline(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    HoughOptions ho;
    if (state.range(2) == 1) { ho.canny_low = 50; ho.canny_high = 150; }
    HoughBaseline det(config_for(s), ho);
    run_detector(state, s, det);
}

// ---- Stages (inputs prepared outside the timed loop). ----

void BM_Stage_Pyramid(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    cv::Mat half, quarter;
    size_t i = 0;
    for (auto _ : state) {
        cv::resize(s.frames[i++ % kFrames].image, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
        cv::resize(half, quarter, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
        benchmark::DoNotOptimize(quarter.data);
    }
}

void BM_Stage_SobelEdges(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    const double scale = 1.0 / static_cast<double>(state.range(2));
    std::vector<cv::Mat> lv;
    for (const auto& f : s.frames) {
        cv::Mat m;
        cv::resize(f.image, m, cv::Size(), scale, scale, cv::INTER_AREA);
        lv.push_back(m);
    }
    EdgeImage e;
    EdgeOptions eo;
    if (state.range(2) == 4) eo.ksize = 5;
    size_t i = 0, n = 0;
    for (auto _ : state) {
        e.compute(lv[i++ % kFrames], scale, eo);
        n += e.pixels().size();
    }
    state.counters["edge_px"] = static_cast<double>(n) / static_cast<double>(state.iterations());
}

void BM_Stage_Arht(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    std::vector<EdgeImage> es(kFrames);
    std::vector<int> rows(kFrames);
    EdgeOptions eo;
    eo.ksize = 5;
    for (int n = 0; n < kFrames; ++n) {
        cv::Mat q;
        cv::resize(s.frames[n].image, q, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
        es[n].compute(q, 0.25, eo);
        rows[n] = q.rows;
    }
    const LinePairModel base = LinePairModel::for_geometry(s.spec.camera, 0.5 * (s.spec.camera.height - 1));
    Arht arht;
    Rng rng(1);
    size_t i = 0;
    for (auto _ : state) {
        const int n = static_cast<int>(i++ % kFrames);
        benchmark::DoNotOptimize(arht.run(es[n].pixels(), base, s.spec.camera.height, rows[n], rng, ArhtOptions{}));
    }
}

void BM_Stage_ProfileAndTabu(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    std::vector<EdgeImage> es(kFrames);
    for (int n = 0; n < kFrames; ++n) {
        cv::Mat q;
        cv::resize(s.frames[n].image, q, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
        EdgeOptions eo;
        eo.ksize = 5;
        es[n].compute(q, 0.25, eo);
    }
    const double W = s.spec.camera.width;
    OffsetProfile prof;
    std::vector<std::array<double, 2>> scratch;
    Rng rng(1);
    size_t i = 0;
    const double mu = s.spec.line_spacing_mm / s.spec.camera.mm_per_px(0.5 * (s.spec.camera.height - 1));
    for (auto _ : state) {
        const int n = static_cast<int>(i++ % kFrames);
        const LinePairModel& shape = s.frames[n].truth_model;
        prof.build(es[n], shape, -0.25 * W, 1.25 * W, 3.0, 4.0f * es[n].threshold());
        auto E = [&](const std::array<double, 2>& o) {
            return std::log1p(prof.at(o[0])) + std::log1p(prof.at(o[1])) + spacing_log_prior(o[0], o[1], mu, 0.12 * mu);
        };
        TabuOptions to;
        to.step0 = 0.06 * mu;
        benchmark::DoNotOptimize(tabu_maximize(E, {0.3 * W, 0.3 * W + mu}, {-0.25 * W, -0.25 * W}, {1.25 * W, 1.25 * W},
                                               to, rng, scratch));
    }
}

void BM_Stage_SubpixelFit(benchmark::State& state) {
    const Sequence& s = sequence(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    SubpixelFitter fit;
    SubpixelOptions so;
    so.half_window = std::clamp(static_cast<int>(std::lround(1.2 / s.spec.camera.mm_per_px(s.spec.camera.height / 2.0))), 5, 16);
    so.row_step = std::max(1, static_cast<int>(std::lround(s.spec.camera.height / 480.0)));
    std::array<LineEvidence, 2> ev;
    size_t i = 0;
    for (auto _ : state) {
        const int n = static_cast<int>(i++ % kFrames);
        LinePairModel m = s.frames[n].truth_model;
        m.a[0] += 0.7;  // start slightly off, as after the 1/2 level
        benchmark::DoNotOptimize(fit.refine(s.frames[n].image, m, so, ev));
    }
}

// Lens distortion correction per frame, the ways docs/performance.md compares
// (k1 = -0.25 at 768x576, the calibration tests' lens): the service's whole-frame
// remap (maps and plan made once: FrameUndistorter), cv::remap with the same
// maps (the baseline, what the service did before) ...
CameraGeometry distorted_camera(int w, int h) {
    CameraGeometry g;
    g.width = w, g.height = h;
    g.focal_px = 900.0 * w / 768.0, g.cx = (w - 1) / 2.0 + 7.8, g.cy = (h - 1) / 2.0 - 6.9;
    g.k1 = -0.25, g.k2 = 0.06, g.p1 = 0.0006, g.p2 = -0.0004;
    return g;
}

using seamtrack::service::FrameUndistorter;

// What the service does: the project's remap over the plan made once
// (FrameUndistorter::apply, the fastest path this CPU runs), the new frame
// allocated each time as in the service.
void BM_Undistort(benchmark::State& state) {
    const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
    const Sequence& s = sequence(w, h);
    const FrameUndistorter u(distorted_camera(w, h));
    std::size_t i = 0;
    for (auto _ : state) {
        cv::Mat out = u.apply(s.frames[i++ % s.frames.size()].image);
        benchmark::DoNotOptimize(out.data);
    }
    state.SetLabel(FrameUndistorter::name(FrameUndistorter::best_path()));
    state.counters["scalar_blocks"] = u.scalar_block_fraction();
}

// The same with each path forced (arg 2: 0 scalar, 1 SSSE3, 2 AVX2); skipped
// where the CPU has no such instructions.
void BM_UndistortPath(benchmark::State& state) {
    const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
    const FrameUndistorter::Path path = state.range(2) == 0   ? FrameUndistorter::Path::scalar
                                        : state.range(2) == 1 ? FrameUndistorter::Path::ssse3
                                                              : FrameUndistorter::Path::avx2;
    if (!FrameUndistorter::supported(path)) {
        state.SkipWithError("this CPU cannot run the path");
        return;
    }
    const Sequence& s = sequence(w, h);
    const FrameUndistorter u(distorted_camera(w, h));
    std::size_t i = 0;
    for (auto _ : state) {
        cv::Mat out = u.apply(s.frames[i++ % s.frames.size()].image, path);
        benchmark::DoNotOptimize(out.data);
    }
    state.SetLabel(FrameUndistorter::name(path));
}

// The baseline, what the service did before: cv::remap, bilinear, with the same
// fixed-point maps made once (the same output bytes). BM_UndistortVariants: with
// OpenCV allowed N threads (arg 2; wall time), and nearest-neighbour instead of
// bilinear (arg 3 = 1).
void BM_UndistortCvRemap(benchmark::State& state) {
    const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
    const int threads = static_cast<int>(state.range(2));
    const bool nearest = state.range(3) != 0;
    const Sequence& s = sequence(w, h);
    const CameraGeometry g = distorted_camera(w, h);
    const cv::Matx33d k(g.focal_px, 0, g.cx, 0, g.focal_px, g.cy, 0, 0, 1);
    const cv::Matx<double, 1, 5> d(g.k1, g.k2, g.p1, g.p2, g.k3);
    cv::Mat m1, m2;
    cv::initUndistortRectifyMap(k, d, cv::noArray(), k, cv::Size(w, h), CV_16SC2, m1, m2);
    const int before = cv::getNumThreads();
    cv::setNumThreads(threads);
    std::size_t i = 0;
    for (auto _ : state) {
        cv::Mat out;  // a new frame each time, as the service needs
        if (nearest)
            cv::remap(s.frames[i++ % s.frames.size()].image, out, m1, cv::noArray(), cv::INTER_NEAREST,
                      cv::BORDER_REPLICATE);
        else
            cv::remap(s.frames[i++ % s.frames.size()].image, out, m1, m2, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        benchmark::DoNotOptimize(out.data);
    }
    cv::setNumThreads(before);
}

// ... and undistorting only the fitted lines' points (two per row), the
// alternative: cheaper, but the engine would then fit eq 1 to lines the lens has
// bent (it is not eq 1 in the raw image), so it is not what the service does.
void BM_UndistortLinePoints(benchmark::State& state) {
    const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
    const CameraGeometry g = distorted_camera(w, h);
    const cv::Matx33d k(g.focal_px, 0, g.cx, 0, g.focal_px, g.cy, 0, 0, 1);
    const cv::Matx<double, 1, 5> d(g.k1, g.k2, g.p1, g.p2, g.k3);
    std::vector<cv::Point2f> pts, out;
    for (int y = 0; y < h; ++y)
        pts.emplace_back(0.3f * w, static_cast<float>(y)), pts.emplace_back(0.7f * w, static_cast<float>(y));
    for (auto _ : state) {
        cv::undistortPoints(pts, out, k, d, cv::noArray(), k);
        benchmark::DoNotOptimize(out.data());
    }
}

void Resolutions(benchmark::internal::Benchmark* b) {
    b->Args({640, 480})->Args({768, 576})->Args({1280, 1024})->Unit(benchmark::kMillisecond)->MinTime(0.5);
}
void ResolutionsLevels(benchmark::internal::Benchmark* b) {
    for (auto [w, h] : {std::pair{640, 480}, std::pair{768, 576}, std::pair{1280, 1024}})
        for (int lv : {4, 2}) b->Args({w, h, lv});
    b->Unit(benchmark::kMicrosecond)->MinTime(0.3);
}
void ResolutionsUs(benchmark::internal::Benchmark* b) {
    b->Args({640, 480})->Args({768, 576})->Args({1280, 1024})->Unit(benchmark::kMicrosecond)->MinTime(0.3);
}

BENCHMARK(BM_Detect)->Apply(Resolutions);
BENCHMARK(BM_Track)->Args({640, 480})->Args({768, 576})->Args({1280, 1024})->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_HoughBaseline)
    ->ArgsProduct({{640}, {480}, {0, 1}})
    ->ArgsProduct({{768}, {576}, {0, 1}})
    ->ArgsProduct({{1280}, {1024}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(0.5);
BENCHMARK(BM_Stage_Pyramid)->Apply(ResolutionsUs);
BENCHMARK(BM_Stage_SobelEdges)->Apply(ResolutionsLevels);
BENCHMARK(BM_Stage_Arht)->Apply(ResolutionsUs);
BENCHMARK(BM_Stage_ProfileAndTabu)->Apply(ResolutionsUs);
BENCHMARK(BM_Stage_SubpixelFit)->Apply(ResolutionsUs);
BENCHMARK(BM_Undistort)->Apply(ResolutionsUs);
BENCHMARK(BM_UndistortPath)->ArgsProduct({{768}, {576}, {0, 1, 2}})->Unit(benchmark::kMicrosecond)->MinTime(0.3);
BENCHMARK(BM_UndistortCvRemap)
    ->Args({640, 480, 1, 0})
    ->Args({768, 576, 1, 0})
    ->Args({1280, 1024, 1, 0})
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(0.3);
BENCHMARK(BM_UndistortCvRemap)
    ->Name("BM_UndistortVariants")
    ->Args({768, 576, 2, 0})
    ->Args({768, 576, 1, 1})
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(0.3)
    ->UseRealTime();
BENCHMARK(BM_UndistortLinePoints)->Args({768, 576})->Unit(benchmark::kMicrosecond)->MinTime(0.3);

}  // namespace

int main(int argc, char** argv) {
    int threads = 1;
    std::vector<char*> rest;
    for (int i = 0; i < argc; ++i) {
        if (std::strncmp(argv[i], "--threads=", 10) == 0) threads = std::atoi(argv[i] + 10);
        else rest.push_back(argv[i]);
    }
    cv::setNumThreads(threads);
    benchmark::AddCustomContext("threads", std::to_string(threads));
    int n = static_cast<int>(rest.size());
    benchmark::Initialize(&n, rest.data());
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
