// Adaptive Randomized Hough Transform for the shared terms of the line pair.
//
// From eq 1 and its slope, x - (dx/dy)(y - hz) = 2c/(y - hz) + td does not
// involve S, so two edge pixels (of either line) give (c, td) in closed form
// (eqs 6-7, derived in docs/algorithm.md). In the LinePairModel form the same
// identity reads  eps*x - s*(1 + eps t) = eps*xc - b - 2k t/(1 + eps t),
// with s = dx/dy = -gy/gx from the gradient: linear in (b, k), finite at pitch 0.
#pragma once

#include <cstdint>
#include <vector>

#include "vision/internal/edge_image.hpp"
#include "vision/line_model.hpp"
#include "vision/random.hpp"

namespace seamtrack::vision {

struct ArhtOptions {
    int batch = 64;                 // pairs per adaptive round
    int max_pairs = 3000;           // hard cap on sampled pairs
    int min_votes = 40;             // a cluster needs at least this many votes...
    double min_share = 0.15;        // ...and this share of all votes to stop early
    double max_dir_diff_rad = 0.12; // "similar gradient direction" (mod pi)
    double min_dy_frac = 0.25;      // vertical separation of a pair, share of image height
    double radius_px = 5.0;         // circle radius in the vote plane (px of displacement at the image edge)
    double max_abs_slope = 1.2;     // votes with |b| beyond this are discarded
    double max_bend_px = 400.0;     // and bends beyond this (px at the image edge)
    double max_chord_mismatch = 0.05;
    double tangent_tolerance = 0.08;   // partner search half-width, px per px of row distance  // |chord slope - mean tangent slope| for a same-line pair
};

struct ArhtResult {
    bool ok = false;
    double b = 0, k = 0;   // into LinePairModel
    int votes_in_circle = 0;
    int votes_total = 0;
    int pairs_sampled = 0;
};

// (b, k) from one pair of edge pixels under `m` (its y0, xc, eps are used). Returns false when degenerate.
bool arht_pair_solution(const LinePairModel& m, double x1, double y1, double s1, double x2, double y2, double s2,
                        double& b, double& k);

class Arht {
public:
    // edges: one level's pixels (row-major, sorted by x within a row); level_rows: that level's height.
    ArhtResult run(const std::vector<EdgePixel>& edges, const LinePairModel& base, double image_height,
                   int level_rows, Rng& rng, const ArhtOptions& opt);

private:
    struct Vote { float u, v; };  // (b * h/2, k * (h/2)^2): px at the image edge

    // Fills cdf_ (cumulative gradient amplitude, for weighted sampling) and the row index.
    void index_edges(const std::vector<EdgePixel>& edges);
    // The partner of p (an element of edges): a pixel of a random row at least min_dy away
    // (the bounds run() keeps per row), near where p's tangent (slope s1) crosses that row,
    // with the gradient direction closest to p's; or nullptr.
    const EdgePixel* find_partner(const std::vector<EdgePixel>& edges, const EdgePixel& p, double s1,
                                  double pix, Rng& rng, const ArhtOptions& opt) const;
    // The guide table of cdf_ (index_edges calls it).
    void index_cdf();
    // An edge index drawn with probability proportional to its amplitude: the index
    // std::upper_bound(cdf_, u * total) gives (clamped to the last), found in a bucket.
    std::uint32_t sample_cdf(Rng& rng) const;
    // Mean shift of (cu, cv) over the votes within `cell` of it; returns the votes inside.
    int mean_shift(double cell, double& cu, double& cv) const;

    std::vector<double> cdf_;
    std::vector<double> thr_;            // guide table: bucket lower bounds of the cdf's values
    std::vector<std::uint32_t> guide_;   // first index above each bound (and the size)
    double guide_scale_ = 0;             // buckets per unit of cdf
    std::vector<float> row_y_;
    std::vector<std::uint32_t> row_start_;
    std::vector<std::uint32_t> pixel_row_;         // index into row_y_ of each pixel's row
    std::vector<std::uint32_t> band_lo_, band_hi_;  // per row: the partner rows' bounds (run())
    std::vector<Vote> votes_;
    std::vector<std::uint32_t> grid_;
};

}  // namespace seamtrack::vision
