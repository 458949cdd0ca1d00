#include "data/trace.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "data/strokes.hpp"

namespace assocvae::data {

void TraceOptions::validate() const {
  ASSOCVAE_CHECK(iterations >= 0 && iterations <= 10000, "iterations must be in [0, 10000]");
  ASSOCVAE_CHECK(radius >= 0.05 && radius <= 28.0, "radius must be in [0.05, 28]");
  ASSOCVAE_CHECK(coverage >= 0 && coverage <= 1e6, "coverage must be in [0, 1e6]");
  ASSOCVAE_CHECK(smooth >= 0 && smooth <= 1e6, "smooth must be in [0, 1e6]");
  ASSOCVAE_CHECK(prior >= 0 && prior <= 1e6, "prior must be in [0, 1e6]");
  ASSOCVAE_CHECK(threshold > 0 && threshold <= 1, "threshold must be in (0, 1]");
}

namespace {

// The bands of smooth * D^T D, D the (T-2) x T second-difference matrix.
void curvature_bands(int t, double smooth, std::vector<double>& b0, std::vector<double>& b1,
                     std::vector<double>& b2) {
  b0.assign(t, 0.0), b1.assign(t, 0.0), b2.assign(t, 0.0);
  const double c[3] = {1.0, -2.0, 1.0};
  for (int r = 0; r + 2 < t; ++r)
    for (int a = 0; a < 3; ++a)
      for (int b = a; b < 3; ++b) {
        const double v = smooth * c[a] * c[b];
        const int i = r + a, off = b - a;
        (off == 0 ? b0 : off == 1 ? b1 : b2)[i] += v;
      }
}

// Solve the symmetric positive definite pentadiagonal system with diagonal d,
// first and second off-diagonals e, f for two right-hand sides rhs (t, 2),
// in place: banded Cholesky L L^T, L lower with bandwidth 2.
void solve_penta(int t, std::vector<double>& d, std::vector<double>& e, std::vector<double>& f,
                 double* rhs) {
  // factor: L(i,i) = d[i], L(i+1,i) = e[i], L(i+2,i) = f[i] after the loop
  for (int i = 0; i < t; ++i) {
    double lii = d[i];
    if (i >= 1) lii -= e[i - 1] * e[i - 1];
    if (i >= 2) lii -= f[i - 2] * f[i - 2];
    ASSOCVAE_CHECK(lii > 0, "fit_path: the path's system is not positive definite");
    lii = std::sqrt(lii);
    d[i] = lii;
    if (i + 1 < t) {
      double l = e[i];
      if (i >= 1) l -= f[i - 1] * e[i - 1];
      e[i] = l / lii;
    }
    if (i + 2 < t) f[i] = f[i] / lii;
  }
  for (int c = 0; c < 2; ++c) {
    for (int i = 0; i < t; ++i) {  // L y = b
      double v = rhs[2 * i + c];
      if (i >= 1) v -= e[i - 1] * rhs[2 * (i - 1) + c];
      if (i >= 2) v -= f[i - 2] * rhs[2 * (i - 2) + c];
      rhs[2 * i + c] = v / d[i];
    }
    for (int i = t - 1; i >= 0; --i) {  // L^T x = y
      double v = rhs[2 * i + c];
      if (i + 1 < t) v -= e[i] * rhs[2 * (i + 1) + c];
      if (i + 2 < t) v -= f[i] * rhs[2 * (i + 2) + c];
      rhs[2 * i + c] = v / d[i];
    }
  }
}

// The ink of one image: pixel centres and intensities.
void gather_ink(const float* img, const float* mask, int side, double threshold,
                std::vector<double>& cx, std::vector<double>& cy, std::vector<double>& w) {
  cx.clear(), cy.clear(), w.clear();
  for (int k = 0; k < side * side; ++k) {
    const float v = (mask != nullptr && !(mask[k] > 0.5f)) ? 0.0f : img[k];
    if (v >= threshold) {
      cx.push_back(k % side + 0.5);
      cy.push_back(k / side + 0.5);
      w.push_back(v);
    }
  }
}

struct Work {
  std::vector<double> cx, cy, w;           // ink pixel centres and intensities
  std::vector<double> d2;                  // (T, P) squared distances
  std::vector<double> p, p0, target, rhs;  // (T, 2)
  std::vector<double> pull_w, a, diag, e, f;
  std::vector<double> k0, k1, k2;  // curvature bands
};

void fit_one(const float* img, const float* mask, const double* start, int side, int t,
             const TraceOptions& opt, Work& ws, double* out) {
  gather_ink(img, mask, side, opt.threshold, ws.cx, ws.cy, ws.w);
  const int np = static_cast<int>(ws.w.size());
  std::copy(start, start + 2 * t, out);
  if (np == 0 || opt.iterations == 0) return;
  ws.p0.assign(start, start + 2 * t);
  ws.p.assign(start, start + 2 * t);
  ws.d2.resize(static_cast<std::size_t>(t) * np);
  ws.target.resize(2 * t), ws.rhs.resize(2 * t);
  ws.pull_w.resize(t), ws.a.resize(t), ws.diag.resize(t), ws.e.resize(t), ws.f.resize(t);
  const double inv2r2 = 0.5 / (opt.radius * opt.radius);
  const double cut = 20.0 / inv2r2;  // weight e^-20 of the peak
  const bool hidden = mask != nullptr;
  curvature_bands(t, opt.smooth, ws.k0, ws.k1, ws.k2);  // the same every iteration
  for (int it = 0; it < opt.iterations; ++it) {
    // 1. the ridge near each path point, the nearest ink pixel as a fallback
    for (int i = 0; i < t; ++i) {
      const double px = ws.p[2 * i], py = ws.p[2 * i + 1];
      double* row = ws.d2.data() + static_cast<std::size_t>(i) * np;
      double ks = 0, sx = 0, sy = 0, best = std::numeric_limits<double>::infinity();
      int nearest = 0;
      for (int j = 0; j < np; ++j) {
        const double dx = px - ws.cx[j], dy = py - ws.cy[j];
        const double dd = dx * dx + dy * dy;
        row[j] = dd;
        if (dd < best) best = dd, nearest = j;
        if (dd < cut) {
          const double k = ws.w[j] * std::exp(-dd * inv2r2);
          ks += k, sx += k * ws.cx[j], sy += k * ws.cy[j];
        }
      }
      if (ks > 1e-3) {
        ws.target[2 * i] = sx / ks, ws.target[2 * i + 1] = sy / ks;
      } else {
        ws.target[2 * i] = ws.cx[nearest], ws.target[2 * i + 1] = ws.cy[nearest];
      }
      ws.a[i] = (hidden && best > 4.0) ? 0.0 : 1.0;
    }
    // 2. each ink pixel pulls its nearest path point
    std::fill(ws.pull_w.begin(), ws.pull_w.end(), 0.0);
    for (int i = 0; i < t; ++i) {
      ws.rhs[2 * i] = ws.a[i] * ws.target[2 * i];
      ws.rhs[2 * i + 1] = ws.a[i] * ws.target[2 * i + 1];
    }
    for (int j = 0; j < np; ++j) {
      int bi = 0;
      double bd = ws.d2[j];
      for (int i = 1; i < t; ++i) {
        const double dd = ws.d2[static_cast<std::size_t>(i) * np + j];
        if (dd < bd) bd = dd, bi = i;
      }
      const double g = opt.coverage * ws.w[j];
      ws.pull_w[bi] += g;
      ws.rhs[2 * bi] += g * ws.cx[j];
      ws.rhs[2 * bi + 1] += g * ws.cy[j];
    }
    for (int i = 0; i < t; ++i) {
      const double pw = ws.a[i] > 0 ? opt.prior : std::max(opt.prior, 1.0);
      ws.diag[i] = ws.k0[i] + ws.a[i] + ws.pull_w[i] + pw;
      ws.e[i] = ws.k1[i];
      ws.f[i] = ws.k2[i];
      ws.rhs[2 * i] += pw * ws.p0[2 * i];
      ws.rhs[2 * i + 1] += pw * ws.p0[2 * i + 1];
    }
    solve_penta(t, ws.diag, ws.e, ws.f, ws.rhs.data());
    resample_polyline(ws.rhs.data(), t, t, ws.p.data());  // data/strokes.hpp
  }
  std::copy(ws.p.begin(), ws.p.end(), out);
}

}  // namespace

void fit_path_batch(const float* images, const float* masks, const double* start,
                    std::int64_t count, int side, int points, const TraceOptions& opt, double* out,
                    int threads) {
  opt.validate();
  ASSOCVAE_CHECK(side >= 1 && side <= 4096, "side must be in [1, 4096]");
  ASSOCVAE_CHECK(points >= 3, "points must be at least 3");
  const std::size_t npx = static_cast<std::size_t>(side) * side;
  const std::size_t stride = static_cast<std::size_t>(points) * 2;
  ThreadPool::shared(threads).for_each_dynamic(count, [&](std::ptrdiff_t i) {
    thread_local Work ws;
    fit_one(images + i * npx, masks != nullptr ? masks + i * npx : nullptr, start + i * stride,
            side, points, opt, ws, out + i * stride);
  });
}

void path_ink_cost_batch(const float* images, const float* masks, const double* paths,
                         std::int64_t count, int side, int points, double threshold, double* out,
                         int threads) {
  ASSOCVAE_CHECK(side >= 1 && side <= 4096, "side must be in [1, 4096]");
  ASSOCVAE_CHECK(points >= 1, "points must be at least 1");
  ASSOCVAE_CHECK(threshold > 0 && threshold <= 1, "threshold must be in (0, 1]");
  const std::size_t npx = static_cast<std::size_t>(side) * side;
  ThreadPool::shared(threads).for_each_dynamic(count, [&](std::ptrdiff_t i) {
    thread_local std::vector<double> cx, cy, w, to_path;
    gather_ink(images + i * npx, masks != nullptr ? masks + i * npx : nullptr, side, threshold, cx,
               cy, w);
    const int np = static_cast<int>(w.size());
    if (np == 0) {
      out[i] = side * std::sqrt(2.0);
      return;
    }
    const double* p = paths + static_cast<std::size_t>(i) * points * 2;
    to_path.assign(np, std::numeric_limits<double>::infinity());
    double to_ink = 0.0;
    for (int t = 0; t < points; ++t) {
      double best = std::numeric_limits<double>::infinity();
      for (int j = 0; j < np; ++j) {
        const double dx = p[2 * t] - cx[j], dy = p[2 * t + 1] - cy[j];
        const double dd = dx * dx + dy * dy;
        best = std::min(best, dd);
        to_path[j] = std::min(to_path[j], dd);
      }
      to_ink += std::sqrt(best);
    }
    double sw = 0.0, sd = 0.0;
    for (int j = 0; j < np; ++j) sw += w[j], sd += w[j] * std::sqrt(to_path[j]);
    out[i] = 0.5 * (to_ink / points + sd / std::max(sw, 1e-12));
  });
}

}  // namespace assocvae::data
