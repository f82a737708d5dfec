// `seamtrack sweep --fit-confidence`: the logistic confidence model fitted on a
// generated training set, checked on a separate test set.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <Eigen/Dense>

#include "dataset/dataset.hpp"
#include "service/eval/sweep.hpp"

namespace seamtrack::eval {

namespace {

// Keys that make the training and test sets disjoint from the sweep (same
// --seed) and from each other.
constexpr std::uint64_t kTrainKey = 0x7A11C0FFEE5EED01ull;
constexpr std::uint64_t kTestKey = 0x7E57C0FFEE5EED02ull;

double log1pexp(double z) { return z > 0 ? z + std::log1p(std::exp(-z)) : std::log1p(std::exp(z)); }
double sigmoid(double z) { return z >= 0 ? 1 / (1 + std::exp(-z)) : std::exp(z) / (1 + std::exp(z)); }

// C++ source text for a double that always reads back as a double literal.
std::string literal(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.10g", v);
    std::string s = b;
    if (s.find_first_of(".en") == std::string::npos) s += ".0";
    return s;
}

bool finite_features(const vision::ConfidenceFeatures& f) {
    return std::all_of(f.begin(), f.end(), [](double v) { return std::isfinite(v); });
}

constexpr int kD = vision::kConfidenceFeatures;

// The samples with finite features (the others counted as skipped), with the
// counts filled in; throws when there is nothing to fit.
std::vector<std::size_t> usable_samples(const std::vector<vision::ConfidenceFeatures>& x, const std::vector<int>& y,
                                        LogisticFit& fit) {
    std::vector<std::size_t> use;
    for (std::size_t i = 0; i < x.size(); ++i) {
        if (finite_features(x[i]))
            use.push_back(i);
        else
            ++fit.skipped;
    }
    fit.samples = static_cast<int>(use.size());
    for (std::size_t i : use) fit.positives += y[i] != 0;
    if (fit.samples == 0) throw std::runtime_error("confidence fit: no samples");
    if (fit.positives == 0 || fit.positives == fit.samples)
        throw std::runtime_error("confidence fit: all labels equal (" + std::to_string(fit.positives) + " of " +
                                 std::to_string(fit.samples) + " correct); nothing to fit");
    return use;
}

// Each feature's mean and standard deviation over the samples; the features
// that vary get a column (a constant one gets none, so weight 0).
struct Standardisation {
    std::array<double, kD> mean{}, sd{};
    std::vector<int> cols;
};

Standardisation standardise(const std::vector<vision::ConfidenceFeatures>& x, const std::vector<std::size_t>& use) {
    const int n = static_cast<int>(use.size());
    Standardisation st;
    auto& mean = st.mean;
    auto& sd = st.sd;
    for (std::size_t i : use)
        for (int j = 0; j < kD; ++j) mean[static_cast<std::size_t>(j)] += x[i][static_cast<std::size_t>(j)];
    for (auto& m : mean) m /= n;
    for (std::size_t i : use)
        for (int j = 0; j < kD; ++j) {
            const double d = x[i][static_cast<std::size_t>(j)] - mean[static_cast<std::size_t>(j)];
            sd[static_cast<std::size_t>(j)] += d * d;
        }
    for (int j = 0; j < kD; ++j) {
        sd[static_cast<std::size_t>(j)] = std::sqrt(sd[static_cast<std::size_t>(j)] / n);
        if (sd[static_cast<std::size_t>(j)] > 1e-12 * std::max(1.0, std::abs(mean[static_cast<std::size_t>(j)])))
            st.cols.push_back(j);
    }
    return st;
}

// The design matrix: column 0 the intercept, then the standardised columns; and the 0/1 labels.
void design_matrix(const std::vector<vision::ConfidenceFeatures>& x, const std::vector<int>& y,
                   const std::vector<std::size_t>& use, const Standardisation& st, Eigen::MatrixXd& Z,
                   Eigen::VectorXd& t) {
    const int n = static_cast<int>(use.size());
    const int P = static_cast<int>(st.cols.size()) + 1;
    Z.resize(n, P);
    t.resize(n);
    for (int r = 0; r < n; ++r) {
        const std::size_t i = use[static_cast<std::size_t>(r)];
        Z(r, 0) = 1;
        for (int c = 1; c < P; ++c) {
            const auto j = static_cast<std::size_t>(st.cols[static_cast<std::size_t>(c - 1)]);
            Z(r, c) = (x[i][j] - st.mean[j]) / st.sd[j];
        }
        t(r) = y[i] != 0 ? 1.0 : 0.0;
    }
}

// Newton / IRLS from the prior's log-odds: w += (Z' S Z + R)^-1 (Z'(t - p) - R w),
// R = ridge on the weights, not the intercept. Returns w; `iterations` counts the steps.
Eigen::VectorXd newton_irls(const Eigen::MatrixXd& Z, const Eigen::VectorXd& t, double ridge, double prior,
                            int& iterations) {
    const auto n = static_cast<int>(Z.rows());
    const auto P = static_cast<int>(Z.cols());
    Eigen::VectorXd w = Eigen::VectorXd::Zero(P);
    w(0) = std::log(prior / (1 - prior));
    Eigen::MatrixXd R = Eigen::MatrixXd::Identity(P, P) * ridge;
    R(0, 0) = 0;
    auto objective = [&](const Eigen::VectorXd& v) {
        const Eigen::VectorXd z = Z * v;
        double l = 0;
        for (int r = 0; r < n; ++r) l += log1pexp(z(r)) - t(r) * z(r);
        return l + 0.5 * v.dot(R * v);
    };
    double obj = objective(w);
    for (iterations = 0; iterations < 100; ++iterations) {
        const Eigen::VectorXd z = Z * w;
        Eigen::VectorXd p(n), s(n);
        for (int r = 0; r < n; ++r) {
            p(r) = sigmoid(z(r));
            s(r) = std::max(p(r) * (1 - p(r)), 1e-12);
        }
        const Eigen::MatrixXd Hm = Z.transpose() * s.asDiagonal() * Z + R;
        const Eigen::VectorXd g = Z.transpose() * (t - p) - R * w;
        const Eigen::VectorXd step = Hm.ldlt().solve(g);
        // Step halving keeps the (convex) objective decreasing when separation looms.
        double a = 1;
        Eigen::VectorXd wn = w + step;
        double on = objective(wn);
        while (on > obj && a > 1e-6) {
            a *= 0.5;
            wn = w + a * step;
            on = objective(wn);
        }
        w = wn;
        const bool converged = std::abs(obj - on) <= 1e-12 * std::max(1.0, std::abs(on)) || a * step.norm() < 1e-10;
        obj = on;
        if (converged) break;
    }
    return w;
}

// Back to raw features: z = w0 + sum w_c (x_j - mean_j) / sd_j.
vision::LogisticModel raw_model(const Eigen::VectorXd& w, const Standardisation& st) {
    vision::LogisticModel model;
    model.bias = w(0);
    model.weight.fill(0);
    for (int c = 1; c < static_cast<int>(w.size()); ++c) {
        const auto j = static_cast<std::size_t>(st.cols[static_cast<std::size_t>(c - 1)]);
        model.weight[j] = w(c) / st.sd[j];
        model.bias -= w(c) * st.mean[j] / st.sd[j];
    }
    return model;
}

// Mean log-loss of the raw model on the samples.
double mean_log_loss(const vision::LogisticModel& model, const std::vector<vision::ConfidenceFeatures>& x,
                     const std::vector<int>& y, const std::vector<std::size_t>& use) {
    double ll = 0;
    for (std::size_t i : use) {
        double z = model.bias;
        for (int j = 0; j < kD; ++j) z += model.weight[static_cast<std::size_t>(j)] * x[i][static_cast<std::size_t>(j)];
        ll += log1pexp(z) - (y[i] != 0 ? z : 0.0);
    }
    return ll / static_cast<int>(use.size());
}

}  // namespace

LogisticFit fit_logistic(const std::vector<vision::ConfidenceFeatures>& x, const std::vector<int>& y, double ridge) {
    if (x.size() != y.size()) throw std::invalid_argument("fit_logistic: sizes differ");
    LogisticFit fit;
    const std::vector<std::size_t> use = usable_samples(x, y, fit);
    const Standardisation st = standardise(x, use);
    Eigen::MatrixXd Z;
    Eigen::VectorXd t;
    design_matrix(x, y, use, st, Z, t);
    const double prior = static_cast<double>(fit.positives) / fit.samples;
    const Eigen::VectorXd w = newton_irls(Z, t, ridge, prior, fit.iterations);
    if (!w.allFinite()) throw std::runtime_error("confidence fit: did not converge (non-finite weights)");
    fit.model = raw_model(w, st);
    fit.log_loss = mean_log_loss(fit.model, x, y, use);
    return fit;
}

FitResult fit_confidence(const FitOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    FitResult res;
    auto phase = [&](const char* name) {
        return [&, name](int done, int total, double s) {
            if (opt.progress) opt.progress(name, done, total, s);
        };
    };
    // Training: every frame and line the engine placed (found), both modes.
    const auto train = run_sequences(opt.seed ^ kTrainKey, opt.train_sequences, opt.train_frames, opt.large_share,
                                     opt.jobs, phase("training set"));
    // Split by the gate's own decision: each side gets its own model.
    std::array<std::vector<vision::ConfidenceFeatures>, 2> x;  // [0] asserted, [1] withheld
    std::array<std::vector<int>, 2> y;
    for (const auto& q : train)
        for (const auto& mode_frames : q.frames)
            for (const SweepFrame& f : mode_frames) {
                if (!f.found) continue;
                for (int line = 0; line < 2; ++line) {
                    const auto& fe = f.features[static_cast<std::size_t>(line)];
                    const std::size_t side = vision::gate_asserts(fe) ? 0 : 1;
                    x[side].push_back(fe);
                    y[side].push_back(f.err[static_cast<std::size_t>(line)] <= q.tol_px ? 1 : 0);
                }
            }
    res.asserted = fit_logistic(x[0], y[0]);
    res.withheld = fit_logistic(x[1], y[1]);
    const vision::ConfidenceModel model = res.model();
    for (const auto& q : train) res.engine_errors += q.engine_errors[0] + q.engine_errors[1];

    // Test: the new model on the test set's features, against the compiled one's
    // confidences (frames not found: confidence 0 in both).
    const auto test = run_sequences(opt.seed ^ kTestKey, opt.test_sequences, opt.test_frames, opt.large_share, opt.jobs,
                                    phase("test set"));
    for (int mode = 0; mode < kSweepModes; ++mode) {
        std::vector<std::pair<double, bool>> s_new, s_cur;
        int frames = 0, cw_new = 0, cw_cur = 0;
        for (const auto& q : test)
            for (const SweepFrame& f : q.frames[static_cast<std::size_t>(mode)]) {
                ++frames;
                bool wrong = false, asserted_new = f.found, asserted_cur = f.found;
                for (int line = 0; line < 2; ++line) {
                    const bool ok = f.err[static_cast<std::size_t>(line)] <= q.tol_px;
                    const double c =
                        f.found ? vision::calibrated_confidence(f.features[static_cast<std::size_t>(line)], model) : 0.0;
                    s_new.emplace_back(c, ok);
                    s_cur.emplace_back(f.conf[static_cast<std::size_t>(line)], ok);
                    wrong = wrong || !ok;
                    asserted_new = asserted_new && c >= 0.5;
                    asserted_cur = asserted_cur && f.conf[static_cast<std::size_t>(line)] >= 0.5;
                }
                cw_new += wrong && asserted_new;
                cw_cur += wrong && asserted_cur;
            }
        res.test_cw_new[static_cast<std::size_t>(mode)] = frames ? static_cast<double>(cw_new) / frames : 0.0;
        res.test_cw_current[static_cast<std::size_t>(mode)] = frames ? static_cast<double>(cw_cur) / frames : 0.0;
        res.test_new[static_cast<std::size_t>(mode)] = reliability(s_new);
        res.test_current[static_cast<std::size_t>(mode)] = reliability(s_cur);
        res.test_samples += static_cast<int>(s_new.size());
    }
    for (const auto& q : test) res.engine_errors += q.engine_errors[0] + q.engine_errors[1];
    res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
}

namespace {
void write_side(std::ostringstream& o, const char* name, const LogisticFit& f, bool last) {
    char b[256];
    std::snprintf(b, sizeof b, "// %s: %d samples (line placed), %d correct, %d skipped (non-finite); train log-loss %.5f.\n",
                  name, f.samples, f.positives, f.skipped, f.log_loss);
    o << b << "{" << literal(f.model.bias) << ",\n {";
    for (std::size_t j = 0; j < f.model.weight.size(); ++j) o << (j ? ", " : "") << literal(f.model.weight[j]);
    o << "}}" << (last ? "" : ",") << "\n";
}
}  // namespace

void write_coefficients(const std::string& path, const FitResult& r, const FitOptions& opt) {
    std::ostringstream o;
    char b[256];
    o << "// Fitted by `" << opt.command << "` (seamtrack sweep --fit-confidence).\n";
    std::snprintf(b, sizeof b, "// Training set: %d sequences x %d frames, both modes.\n", opt.train_sequences,
                  opt.train_frames);
    o << b;
    std::snprintf(b, sizeof b, "// Test set (%d sequences x %d frames): ECE detect %.4f, track %.4f (compiled model: %.4f, %.4f).\n",
                  opt.test_sequences, opt.test_frames, r.test_new[0].ece, r.test_new[1].ece, r.test_current[0].ece,
                  r.test_current[1].ece);
    o << b;
    std::snprintf(b, sizeof b, "// Test set confident_wrong: detect %.4f, track %.4f (compiled model: %.4f, %.4f).\n",
                  r.test_cw_new[0], r.test_cw_new[1], r.test_cw_current[0], r.test_cw_current[1]);
    o << b;
    o << "// Two models {bias, {one weight per feature}}: the lines the gate asserts, then those it\n"
         "// withholds (capped below 0.5, vision/confidence_model.hpp). Features in order:\n//";
    for (const char* n : vision::kConfidenceFeatureNames) o << " " << n;
    o << "\n";
    write_side(o, "asserted", r.asserted, false);
    write_side(o, "withheld", r.withheld, true);

    std::error_code ec;
    const auto parent = std::filesystem::path(path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    write_text_file(path, o.str());
}

nlohmann::json fit_summary_json(const FitResult& r, const std::string& path) {
    nlohmann::json j;
    j["coefficients"] = path;
    const auto side = [](const LogisticFit& f) {
        nlohmann::json s;
        s["samples"] = f.samples;
        s["positives"] = f.positives;
        s["skipped"] = f.skipped;
        s["train_log_loss"] = f.log_loss;
        s["iterations"] = f.iterations;
        s["bias"] = f.model.bias;
        nlohmann::json w;
        for (std::size_t k = 0; k < f.model.weight.size(); ++k) w[vision::kConfidenceFeatureNames[k]] = f.model.weight[k];
        s["weights"] = w;
        return s;
    };
    j["asserted"] = side(r.asserted);
    j["withheld"] = side(r.withheld);
    for (int mode = 0; mode < kSweepModes; ++mode) {
        j[std::string("test_ece_") + kSweepModeNames[static_cast<std::size_t>(mode)]] = r.test_new[static_cast<std::size_t>(mode)].ece;
        j[std::string("test_ece_compiled_") + kSweepModeNames[static_cast<std::size_t>(mode)]] =
            r.test_current[static_cast<std::size_t>(mode)].ece;
        j[std::string("test_confident_wrong_") + kSweepModeNames[static_cast<std::size_t>(mode)]] =
            r.test_cw_new[static_cast<std::size_t>(mode)];
        j[std::string("test_confident_wrong_compiled_") + kSweepModeNames[static_cast<std::size_t>(mode)]] =
            r.test_cw_current[static_cast<std::size_t>(mode)];
    }
    j["test_samples"] = r.test_samples;
    j["engine_errors"] = r.engine_errors;
    j["seconds"] = r.seconds;
    return j;
}

}  // namespace seamtrack::eval
