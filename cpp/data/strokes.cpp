#include "data/strokes.hpp"

#include <algorithm>
#include <cmath>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::data {

void resample_polyline(const double* xy, std::int64_t m, int n, double* out) {
  double total = 0.0;
  for (std::int64_t k = 0; k + 1 < m; ++k)
    total += std::hypot(xy[2 * k + 2] - xy[2 * k], xy[2 * k + 3] - xy[2 * k + 1]);
  if (!(total > 0.0) || m < 2 || n < 2) {
    for (int j = 0; j < n; ++j) {
      out[2 * j] = xy[0];
      out[2 * j + 1] = xy[1];
    }
    return;
  }
  // Walk the polyline once: seg k spans [acc, acc + len_k].
  std::int64_t k = 0;
  double acc = 0.0;
  double len = std::hypot(xy[2] - xy[0], xy[3] - xy[1]);
  for (int j = 0; j < n; ++j) {
    const double s = (j == n - 1) ? total : total * j / (n - 1);
    while (k + 2 < m && acc + len < s) {
      acc += len;
      ++k;
      len = std::hypot(xy[2 * k + 2] - xy[2 * k], xy[2 * k + 3] - xy[2 * k + 1]);
    }
    double t = len > 0.0 ? (s - acc) / len : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    out[2 * j] = xy[2 * k] + t * (xy[2 * k + 2] - xy[2 * k]);
    out[2 * j + 1] = xy[2 * k + 1] + t * (xy[2 * k + 3] - xy[2 * k + 1]);
  }
}

void normalize_points(double* pts, int n) {
  double mx = 0.0, my = 0.0;
  for (int j = 0; j < n; ++j) {
    mx += pts[2 * j];
    my += pts[2 * j + 1];
  }
  mx /= n;
  my /= n;
  double r = 0.0;
  for (int j = 0; j < n; ++j) {
    pts[2 * j] -= mx;
    pts[2 * j + 1] -= my;
    r = std::max({r, std::abs(pts[2 * j]), std::abs(pts[2 * j + 1])});
  }
  if (r > 0.0) {
    const double s = 1.5 / r;
    for (int j = 0; j < 2 * n; ++j) pts[j] *= s;
  }
}

void resample_batch(const double* xy, std::int64_t num_points, const std::int64_t* offsets,
                    std::int64_t count, int n, bool normalize, double* out, int threads) {
  ASSOCVAE_CHECK(n >= 2, "n_points must be >= 2, got ", n);
  ASSOCVAE_CHECK(count >= 0, "negative polyline count");
  ASSOCVAE_CHECK(offsets[0] == 0, "offsets must start at 0, got ", offsets[0]);
  for (std::int64_t i = 0; i < count; ++i)
    ASSOCVAE_CHECK(offsets[i + 1] > offsets[i], "polyline ", i,
                   " is empty (offsets must increase strictly)");
  ASSOCVAE_CHECK(offsets[count] == num_points, "offsets must end at the number of points (",
                 num_points, "), got ", offsets[count]);
  ThreadPool::shared(threads).parallel_for(count, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t i = b; i < e; ++i) {
      double* o = out + static_cast<std::int64_t>(i) * 2 * n;
      resample_polyline(xy + 2 * offsets[i], offsets[i + 1] - offsets[i], n, o);
      if (normalize) normalize_points(o, n);
    }
  });
}

}  // namespace assocvae::data
