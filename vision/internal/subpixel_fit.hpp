// Full-resolution placement of each line where it really is (step 6 of the
// detector): a line-aligned median intensity profile becomes a template; the
// template says what the line is (a thin scribed/engraved ridge or valley: its
// centre; a plate/bevel step: the edge facing the calibration line); each row
// is matched to the template for a sub-pixel position; a robust joint fit of
// the line-pair model to those positions gives the final parameters.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "vision/line_model.hpp"

namespace seamtrack::vision {

enum class LineShape : unsigned char { kRidge = 0, kStep = 1, kNone = 2 };

struct LineEvidence {
    LineShape shape = LineShape::kNone;
    double feature_d = 0;      // feature position inside the template (px from the model line)
    double half_width = 0;     // ridge: half the distance between its two edges; step: 0
    double contrast = 0;       // grey levels: ridge height or step height
    double noise = 1;          // robust per-row deviation from the template, grey levels
    int rows_read = 0;         // rows visited (every row_step-th of the image)
    int rows_in_view = 0;      // rows where the line is inside the image
    int rows_matched = 0;      // rows whose match to the template is good
    int rows_inlier = 0;       // matched rows within the fit's inlier band
    double residual_rms = 0;   // px, of inlier rows
};

struct SubpixelOptions {
    int half_window = 8;       // template half-width, px
    int max_shift = 3;         // per-row search, px
    int row_step = 1;
    double min_ncc = 0.55;
    double inlier_px = 1.5;
    bool fit = true;           // false: measure the evidence for the given model without moving it
    double tukey0 = 4.0;       // px: Tukey scale of the first robust iteration (then 2 px)
    // Widest line (edge to edge, px) read as one line whose centre is the truth; two
    // opposite edges farther apart are two structures (a bevel band). 0: half_window.
    int max_line_px = 0;
    // A lone edge is looked at again over the profiles' whole span for the other edge of a
    // wide line beyond the template's end (SubpixelFitter::other_edge_beyond). false: off.
    bool wide_second_look = true;
};

class SubpixelFitter {
public:
    // Refines `m` in place (both lines jointly). Returns false when too little evidence to fit.
    bool refine(const cv::Mat& gray, LinePairModel& m, const SubpixelOptions& opt, std::array<LineEvidence, 2>& ev);

    // The groove's truth is the edge of its structure facing the calibration line (left),
    // or the centre of an engraved groove (two opposite edges at most `thin_px` apart).
    // Looks from `left_px` left to `right_px` right of the groove line in the line-aligned
    // median profile for the leftmost coherent edge; returns how far to move the groove:
    // left onto a facing edge, or either way onto the centre of an engraved groove the
    // coarse levels placed on one of its edges; 0 if none.
    // `weak_left`, when given, receives the position (relative to the groove line) of the
    // strongest edge left of the structure found that is too weak to move to (under the
    // share of the strongest edge a move needs) but well above the profile's ripple: a
    // bevel's facing edge that the glare or a faint bevel leaves barely seen, while the
    // kerf or the bevel's far edge is what stands out. 0: none.
    double groove_facing_edge(const cv::Mat& gray, const LinePairModel& m, int left_px, int right_px, int thin_px,
                              int row_step, double* weak_left = nullptr);

    // A line wider than the template sees (an engraved groove or a wide scribed line up to
    // `thin_px` edge to edge) on which the coarse levels sit at one edge: the shift onto
    // the centre of the strongest pair of opposite edges, at most `thin_px` apart, whose
    // span holds the line's current position; 0 when there is none or it is under a pixel.
    double ridge_centre(const cv::Mat& gray, const LinePairModel& m, int line, int thin_px, int row_step);

    // A second coherent structure close to a fitted line (a long parallel scratch a few
    // pixels away): strongest edge of the median profile within `reach_px` outside the
    // line's own edges, relative to the line's own strongest edge.
    double close_rival(const cv::Mat& gray, const LinePairModel& m, int line, const LineEvidence& ev, int reach_px,
                       int row_step);

private:
    // Line-aligned median profile over d in [d_lo, d_hi]; returns the number of rows used.
    // Rows whose first `clipped_skip` samples are 90% or more clipped (kClippedGrey) are left out.
    // `clipped_rows`, if given, counts the rows used whose whole span is that clipped.
    int median_profile(const cv::Mat& gray, const LinePairModel& m, int line, int d_lo, int d_hi, int row_step,
                       std::vector<float>& out, int clipped_skip = 0, int* clipped_rows = nullptr);
    // ridge_centre's search on wide_: the strongest pair of opposite edges at most `thin_px`
    // apart whose span holds sample `here`; its centre into `pos`. False if none.
    bool ridge_pair(int here, int thin_px, double& pos);
    // Median of columns [first, first + count) of prof_ (rows x n samples) into out.
    void column_medians(int rows, int n, int first, int count, float* out);
    // prof_ = the rows' profiles across the line (the template's window plus the shifts,
    // less each window's mean); counts ev.rows_in_view. Returns the number of rows.
    // Rows with fewer than kMinUnclipped unclipped samples are marked in prof_clipped_ and
    // counted in `clipped_rows`.
    int template_profiles(const cv::Mat& gray, const LinePairModel& m, int line, const SubpixelOptions& opt,
                          LineEvidence& ev, int& clipped_rows);
    // Removes the marked rows from prof_ (n samples each) and prof_y_, keeping the others in
    // order; returns how many are left (prof_rows_).
    int drop_clipped_profiles(int rows, int n);
    // The line's template (tmpl_line_[line], the median of its profiles) and what it says
    // the line is (ev.shape, feature_d, half_width, contrast). False: no usable template.
    // Rows clipped white across the whole span are left out when they are a quarter of the
    // rows or more, or when no template stands from every row.
    bool build_template(const cv::Mat& gray, const LinePairModel& m, int line, const SubpixelOptions& opt,
                        LineEvidence& ev);
    // build_template() from the profiles now in prof_ (rows of them).
    bool template_from_profiles(int rows, int line, const SubpixelOptions& opt, LineEvidence& ev);
    // A step feature (ev) looked at again over the profiles' whole span (n = 2 S + 1 samples,
    // the template is 2 W + 1): an opposite edge beyond the template's end, within thin_max,
    // makes it a ridge.
    void other_edge_beyond(int rows, int line, int n, int S, int W, float gmax, int thin_max, LineEvidence& ev);
    // Each profile row matched to the line's template: obs_ (a sub-pixel position per
    // well-matched row), ev.rows_matched and ev.noise.
    void match_rows(const LinePairModel& m, int line, const SubpixelOptions& opt, LineEvidence& ev);
    // Robust joint fit of the line-pair model to obs_ (h2: half the image height); moves `m`
    // when opt.fit. False when the fit diverges.
    bool fit_jointly(double h2, LinePairModel& m, const SubpixelOptions& opt);
    // ev's rows_inlier and residual_rms of obs_ against `m`.
    void fit_residuals(const LinePairModel& m, double inlier_px, std::array<LineEvidence, 2>& ev) const;
    // grad_ = derivative of wide_ smoothed over 2 px each side (0 at the two ends); returns max |grad_|.
    float smoothed_gradient();
    std::vector<float> prof_;      // prof_rows_ x width samples (may be longer: reused between calls)
    int prof_rows_ = 0;
    std::vector<int> prof_y_;         // the row of each profile in prof_
    std::vector<char> prof_clipped_;  // 1: that profile is clipped white across its whole span
    std::vector<float> colmaj_;    // median_profile's samples, column-major
    std::vector<float> row_tmp_;
    std::vector<float> col_;
    std::vector<float> tmpl_;
    std::array<std::vector<float>, 2> tmpl_line_;
    struct Obs { double t, x, w; int line; };
    std::vector<Obs> obs_;
    std::vector<double> res_;
    std::vector<std::array<double, 4>> design_;  // fit_jointly: each observation's design row
    std::vector<double> noise_;
    std::vector<float> wide_, grad_;
    std::vector<float> wtmpl_, wgrad_;  // other_edge_beyond's median over the profiles' span
};

}  // namespace seamtrack::vision
