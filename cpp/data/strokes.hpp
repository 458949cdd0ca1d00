// Batched stroke preprocessing: arc-length resampling and normalisation.
//
// A batch of polylines is given flat: polyline i is the points
// offsets[i] .. offsets[i+1]-1 of xy (row-major (P, 2)).
//
// Resampling places n points at equal arc length along the polyline:
// with cumulative length s_k = sum_{j<k} |p_{j+1} - p_j| and total L, point j
// is the linear interpolation of the polyline at s = j L / (n - 1). A
// polyline of zero length gives n copies of its first point.
//
// Normalisation (optional) centres the resampled points on their mean and
// scales them by 1.5 / max_j ||q_j - mean||_inf, so the stroke fits the box
// [-1.5, 1.5]^2 with its aspect kept and touches the box on its longer side.
#pragma once

#include <cstdint>

namespace assocvae::data {

/// out: (count, n, 2) row-major. Throws InvalidArgument on a bad batch.
void resample_batch(const double* xy, std::int64_t num_points, const std::int64_t* offsets,
                    std::int64_t count, int n, bool normalize, double* out, int threads);

/// Resample one polyline of m points into n points (see above).
void resample_polyline(const double* xy, std::int64_t m, int n, double* out);

/// Centre on the mean and scale into [-1.5, 1.5]^2 in place (n points).
void normalize_points(double* pts, int n);

}  // namespace assocvae::data
