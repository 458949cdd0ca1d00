// The pen-path fit to the ink of small letter images (assocvae.inference.trace).
//
// A start path (the associative VAE's prediction, or a rule's) is moved onto
// the ink by alternating, `iterations` times:
//  1. every path point gets a target on the ink: the intensity-weighted
//     centroid of the ink pixels within a Gaussian window of `radius` pixels
//     (the stroke's ridge; the nearest ink pixel where the window holds almost
//     none), and every ink pixel pulls the path point nearest to it (weight
//     `coverage` times its intensity), so no ink is left unwritten;
//  2. the path is the least-squares solution of those pulls, a curvature
//     penalty (`smooth` times the squared second differences) and a weak pull
//     to the start path (`prior`), a pentadiagonal system solved by banded
//     Cholesky, then resampled to equal arc-length steps (resample_polyline of
//     data/strokes.hpp, as the training strokes are).
// With masks (1 = visible) only visible ink pulls, and a path point with no
// visible ink within 2 pixels keeps to the start path (weight max(prior, 1)).
// An image without (visible) ink returns the start path.
//
// Pixel coordinates are (column, row) with pixel k spanning [k, k + 1); the
// Gaussian window is cut where its weight is below e^-20 of its peak.
#pragma once

#include <cstdint>

namespace assocvae::data {

struct TraceOptions {
  int iterations = 30;      ///< alternations of targets and solve
  double radius = 0.8;      ///< Gaussian window of the ridge [pixels]
  double coverage = 1.0;    ///< weight of the ink pixels' pulls
  double smooth = 2.5;      ///< weight of the curvature penalty
  double prior = 0.01;      ///< weight of the pull to the start path
  double threshold = 0.15;  ///< pixels at or above it are ink
  void validate() const;
};

/// images (count, side*side) float32 in [0, 1], row-major, row 0 on top;
/// masks the same shape or null; start (count, points, 2) start paths in
/// pixels, already at equal arc-length steps; out (count, points, 2).
void fit_path_batch(const float* images, const float* masks, const double* start,
                    std::int64_t count, int side, int points, const TraceOptions& opt, double* out,
                    int threads);

/// Symmetric weighted Chamfer distance (pixels) between paths (count, points,
/// 2) and the images' ink (pixels >= threshold, visible where masks > 0.5):
/// half the mean distance from a path point to the nearest ink pixel plus half
/// the intensity-weighted mean distance from an ink pixel to the nearest path
/// point; side * sqrt(2) for an image without (visible) ink.
void path_ink_cost_batch(const float* images, const float* masks, const double* paths,
                         std::int64_t count, int side, int points, double threshold, double* out,
                         int threads);

}  // namespace assocvae::data
