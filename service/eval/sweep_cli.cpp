#include "service/eval/sweep_cli.hpp"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <iostream>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "service/eval/sweep.hpp"

namespace seamtrack::eval {

namespace {

struct SweepArgs {
    int sequences = 300, frames = 30, no_pair = 60;
    std::uint64_t seed = 1;
    int threads = 1, jobs = 1;
    std::string report = "docs/accuracy.md", png = "docs/accuracy-reliability.png";
    bool ci = false, quiet = false;
    std::string per_sequence;
    std::string fit_file;
    int fit_sequences = 400, fit_frames = 20, test_sequences = 100, test_frames = 20;
    CLI::Option *o_sequences = nullptr, *o_frames = nullptr, *o_no_pair = nullptr, *o_report = nullptr,
                *o_png = nullptr;
};

// CI subset: mostly the smaller frame sizes (the forced 'large frames' bucket still has its share).
constexpr int kCiSequences = 200, kCiFrames = 30, kCiNoPair = 40;
constexpr double kCiLargeShare = 0.1, kFullLargeShare = 0.4;

void progress_line(const char* what, int done, int total, double s) {
    const double left = done > 0 ? s / done * (total - done) : 0;
    std::fprintf(stderr, "\r%s: %d/%d sequences, %.0f s, ~%.0f s left   ", what, done, total, s, left);
    if (done == total) std::fputc('\n', stderr);
    std::fflush(stderr);
}

std::string relative_to(const std::string& file, const std::string& dir_of) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path base = fs::absolute(fs::path(dir_of), ec).parent_path();
    const fs::path rel = fs::absolute(fs::path(file), ec).lexically_normal().lexically_relative(base.lexically_normal());
    return rel.empty() ? file : rel.generic_string();
}

int run_sweep_cmd(SweepArgs& a) {
    const bool progress = !a.quiet && ::isatty(STDERR_FILENO) == 1;
    const int saved_threads = cv::getNumThreads();
    cv::setNumThreads(a.threads > 0 ? a.threads : -1);
    struct Restore {
        int n;
        ~Restore() { cv::setNumThreads(n); }
    } restore{saved_threads};

    if (!a.fit_file.empty()) {
        FitOptions fo;
        fo.seed = a.seed;
        fo.train_sequences = a.fit_sequences, fo.train_frames = a.fit_frames;
        fo.test_sequences = a.test_sequences, fo.test_frames = a.test_frames;
        fo.jobs = a.jobs;
        fo.large_share = kFullLargeShare;
        fo.command = "seamtrack sweep --fit-confidence " + a.fit_file + " --seed " + std::to_string(a.seed) +
                     " --fit-sequences " + std::to_string(a.fit_sequences) + " --fit-frames " +
                     std::to_string(a.fit_frames) + " --test-sequences " + std::to_string(a.test_sequences) +
                     " --test-frames " + std::to_string(a.test_frames);
        if (progress) fo.progress = progress_line;
        const FitResult r = fit_confidence(fo);
        write_coefficients(a.fit_file, r, fo);
        std::cout << fit_summary_json(r, a.fit_file).dump() << std::endl;
        return 0;
    }

    SweepOptions opt;
    opt.ci = a.ci;
    opt.sequences = a.ci && a.o_sequences->count() == 0 ? kCiSequences : a.sequences;
    opt.frames = a.ci && a.o_frames->count() == 0 ? kCiFrames : a.frames;
    opt.no_pair_sequences = a.ci && a.o_no_pair->count() == 0 ? kCiNoPair : a.no_pair;
    opt.large_share = a.ci ? kCiLargeShare : kFullLargeShare;
    opt.seed = a.seed;
    opt.jobs = a.jobs;
    if (progress) opt.progress = [](int d, int t, double s) { progress_line("sweep", d, t, s); };
    const SweepResult r = run_sweep(opt);

    nlohmann::json j = sweep_summary_json(r, opt);
    if (!a.per_sequence.empty()) {
        std::ofstream out(a.per_sequence, std::ios::trunc);
        for (const auto* set : {&r.sequences, &r.no_pair})
            for (const auto& q : *set) out << sequence_json(q).dump() << "\n";
        out.close();
        if (!out) throw std::runtime_error(a.per_sequence + ": cannot write");
        j["per_sequence"] = a.per_sequence;
    }
    // In CI nothing is written unless asked for.
    const bool write_report = !a.ci || a.o_report->count() > 0 || a.o_png->count() > 0;
    if (write_report) {
        std::string cmd = "build/bin/seamtrack sweep";
        if (a.ci) cmd += " --ci";
        if (!a.ci || a.o_sequences->count()) cmd += " --sequences " + std::to_string(opt.sequences);
        if (!a.ci || a.o_frames->count()) cmd += " --frames " + std::to_string(opt.frames);
        if (!a.ci || a.o_no_pair->count()) cmd += " --no-pair-sequences " + std::to_string(opt.no_pair_sequences);
        cmd += " --seed " + std::to_string(opt.seed) + " --report " + a.report + " --png " + a.png;
        write_reliability_png(a.png, r);
        SweepReportInfo info;
        info.command = cmd;
        info.png_path = relative_to(a.png, a.report);
        info.jobs = a.jobs, info.threads = a.threads;
        write_sweep_report(a.report, r, opt, info);
        j["report"] = a.report;
        j["png"] = a.png;
    }
    std::cout << j.dump() << std::endl;
    if (a.ci)  // printed even with --quiet: this is what the run is for
        for (const auto& t : r.unmet_targets) std::cerr << "seamtrack sweep --ci: target not met: " << t << "\n";
    if (a.ci && !r.failed_checks.empty()) {
        for (const auto& f : r.failed_checks) std::cerr << "seamtrack sweep --ci: FAIL: " << f << "\n";
        return 1;
    }
    return 0;
}

}  // namespace

CLI::App* add_sweep_subcommand(CLI::App& app, std::function<int()>& run) {
    auto a = std::make_shared<SweepArgs>();
    auto* sw = app.add_subcommand(
        "sweep",
        "Accuracy over generated sequences drawn across every condition (docs/accuracy.md): per condition bucket, "
        "detection alone and the tracking engine, with the confidence's reliability; --ci checks thresholds; "
        "--fit-confidence fits the confidence model");
    a->o_sequences = sw->add_option("--sequences", a->sequences, "number of sequences (default 300; --ci: 200)")
                         ->check(CLI::Range(1, 1000000));
    a->o_frames = sw->add_option("--frames", a->frames, "frames per sequence (default 30)")->check(CLI::Range(2, 100000));
    a->o_no_pair = sw->add_option("--no-pair-sequences", a->no_pair,
                                  "plates with no line pair, or whose lines end a third of the way in, scored on "
                                  "what is asserted there (default 60; --ci: 40)")
                       ->check(CLI::Range(0, 1000000));
    sw->add_option("--seed", a->seed, "seed of the sequence draw (default 1)");
    sw->add_option("--threads", a->threads, "OpenCV threads (default 1; 0 = all cores)")->check(CLI::Range(0, 1024));
    sw->add_option("--jobs", a->jobs, "sequences run in parallel (default 1; results do not depend on it)")
        ->check(CLI::Range(1, 256));
    a->o_report = sw->add_option("--report", a->report, "Markdown report to write (default docs/accuracy.md; --ci: none)");
    a->o_png = sw->add_option("--png", a->png, "reliability figure (default docs/accuracy-reliability.png)");
    sw->add_flag("--ci", a->ci,
                 "the CI subset (200 sequences x 30 frames, mostly small frames, every bucket, and 40 plates with no "
                 "line pair); exit 1 with one line "
                 "per failed regression floor; the issue's targets not yet met are listed, not failed");
    sw->add_flag("--quiet", a->quiet, "no progress on stderr");
    sw->add_option("--per-sequence", a->per_sequence,
                   "also write one JSON line per sequence (knobs, buckets, scores, and the seamtrack synth command "
                   "that writes it as a dataset)");
    sw->add_option("--fit-confidence", a->fit_file,
                   "fit the logistic confidence model on a training set disjoint from the sweep's and write FILE in "
                   "vision/confidence_coefficients.inc format; then report ECE on a separate test set");
    sw->add_option("--fit-sequences", a->fit_sequences, "training sequences (default 400)")->check(CLI::Range(1, 1000000));
    sw->add_option("--fit-frames", a->fit_frames, "frames per training sequence (default 20)")->check(CLI::Range(2, 100000));
    sw->add_option("--test-sequences", a->test_sequences, "test sequences (default 100)")->check(CLI::Range(1, 1000000));
    sw->add_option("--test-frames", a->test_frames, "frames per test sequence (default 20)")->check(CLI::Range(2, 100000));
    run = [a] { return run_sweep_cmd(*a); };
    return sw;
}

}  // namespace seamtrack::eval
