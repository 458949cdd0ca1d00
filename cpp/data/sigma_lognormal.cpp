#include "data/sigma_lognormal.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::data {

namespace {

constexpr double kSqrt2Pi = 2.5066282746310002;
constexpr double kPi = 3.14159265358979323846;
constexpr double kMinSigma = 0.03, kMaxSigma = 2.0;

struct Eval {
  double lambda, Lambda;  // pdf, cdf
  double tau, z;
  bool active;
};

inline Eval eval(const Lognormal& c, double t) {
  Eval e{0.0, 0.0, t - c.t0, 0.0, false};
  if (e.tau <= 0.0) return e;
  e.z = (std::log(e.tau) - c.mu) / c.sigma;
  if (e.z < -12.0) return e;
  e.active = true;
  e.lambda = std::exp(-0.5 * e.z * e.z) / (c.sigma * kSqrt2Pi * e.tau);
  e.Lambda = 0.5 * std::erfc(-e.z / std::sqrt(2.0));
  return e;
}

}  // namespace

void sigma_lognormal_velocity(const Lognormal* comps, int k, double t, double& vx, double& vy) {
  vx = vy = 0.0;
  for (int i = 0; i < k; ++i) {
    const Eval e = eval(comps[i], t);
    if (!e.active) continue;
    const double phi = comps[i].theta_s + (comps[i].theta_e - comps[i].theta_s) * e.Lambda;
    vx += comps[i].D * e.lambda * std::cos(phi);
    vy += comps[i].D * e.lambda * std::sin(phi);
  }
}

void lognormal_velocity_gradient(const Lognormal& p, double t, double g[2][6]) {
  for (int q = 0; q < 6; ++q) g[0][q] = g[1][q] = 0.0;
  const Eval e = eval(p, t);
  if (!e.active) return;
  const double dth = p.theta_e - p.theta_s;
  const double phi = p.theta_s + dth * e.Lambda;
  const double cs = std::cos(phi), sn = std::sin(phi);
  const double lam = e.lambda;
  const double dl[3] = {lam * (1.0 + e.z / p.sigma) / e.tau, lam * e.z / p.sigma,
                        lam * (e.z * e.z - 1.0) / p.sigma};
  const double dL[3] = {-lam, -lam * e.tau, -lam * e.tau * e.z};
  g[0][0] = lam * cs;
  g[1][0] = lam * sn;
  for (int q = 0; q < 3; ++q) {
    const double dphi = dth * dL[q];
    g[0][1 + q] = p.D * (dl[q] * cs - lam * sn * dphi);
    g[1][1 + q] = p.D * (dl[q] * sn + lam * cs * dphi);
  }
  g[0][4] = -p.D * lam * sn * (1.0 - e.Lambda);
  g[1][4] = p.D * lam * cs * (1.0 - e.Lambda);
  g[0][5] = -p.D * lam * sn * e.Lambda;
  g[1][5] = p.D * lam * cs * e.Lambda;
}

void sigma_lognormal_position(const Lognormal* comps, int k, double t, double& x, double& y) {
  x = y = 0.0;
  for (int i = 0; i < k; ++i) {
    const Lognormal& c = comps[i];
    const Eval e = eval(c, t);
    if (!e.active) continue;
    const double dth = c.theta_e - c.theta_s;
    if (std::abs(dth) < 1e-9) {
      x += c.D * e.Lambda * std::cos(c.theta_s);
      y += c.D * e.Lambda * std::sin(c.theta_s);
    } else {
      const double phi = c.theta_s + dth * e.Lambda;
      x += c.D / dth * (std::sin(phi) - std::sin(c.theta_s));
      y += c.D / dth * (std::cos(c.theta_s) - std::cos(phi));
    }
  }
}

void sigma_lognormal_span(const Lognormal* comps, int k, double& t_begin, double& t_end) {
  t_begin = std::numeric_limits<double>::infinity();
  t_end = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < k; ++i) {
    t_begin = std::min(t_begin, comps[i].t0 + std::exp(comps[i].mu - 3.0 * comps[i].sigma));
    t_end = std::max(t_end, comps[i].t0 + std::exp(comps[i].mu + 3.0 * comps[i].sigma));
  }
}

void sigma_lognormal_synthesize(const Lognormal* comps, const std::int64_t* off, std::int64_t count,
                                int n, double* out, int threads, const double* windows) {
  ASSOCVAE_CHECK(n >= 2, "n must be >= 2");
  for (std::int64_t i = 0; i < count; ++i) {
    ASSOCVAE_CHECK(off[i + 1] > off[i], "item ", i, " has no component");
    for (std::int64_t j = off[i]; j < off[i + 1]; ++j) {
      const Lognormal& c = comps[j];
      ASSOCVAE_CHECK(std::isfinite(c.D) && std::isfinite(c.t0) && std::isfinite(c.mu) &&
                         std::isfinite(c.theta_s) && std::isfinite(c.theta_e),
                     "component ", j, " has a non-finite parameter");
      ASSOCVAE_CHECK(c.sigma > 0 && c.sigma <= 10, "component ", j,
                     ": sigma must be in (0, 10], got ", c.sigma);
      ASSOCVAE_CHECK(c.mu < 10, "component ", j, ": mu must be < 10, got ", c.mu);
    }
    if (windows)
      ASSOCVAE_CHECK(std::isfinite(windows[2 * i]) && std::isfinite(windows[2 * i + 1]) &&
                         windows[2 * i + 1] > windows[2 * i],
                     "window ", i, " must be finite with t_end > t_begin");
  }
  ThreadPool::shared(threads).parallel_for(count, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (std::ptrdiff_t i = b; i < e; ++i) {
      const Lognormal* c = comps + off[i];
      const int k = static_cast<int>(off[i + 1] - off[i]);
      double t0, t1;
      if (windows) {
        t0 = windows[2 * i];
        t1 = windows[2 * i + 1];
      } else {
        sigma_lognormal_span(c, k, t0, t1);
      }
      double* o = out + static_cast<std::int64_t>(i) * 2 * n;
      for (int j = 0; j < n; ++j) {
        const double t = t0 + (t1 - t0) * j / (n - 1);
        sigma_lognormal_position(c, k, t, o[2 * j], o[2 * j + 1]);
      }
    }
  });
}

void stroke_velocity(const double* xy, int m, double rate, double smooth, double* v) {
  std::vector<double> s(2 * static_cast<std::size_t>(m));
  if (smooth > 0) {
    const int rad = std::max(1, static_cast<int>(std::ceil(3 * smooth)));
    std::vector<double> w(2 * rad + 1);
    for (int j = -rad; j <= rad; ++j) w[j + rad] = std::exp(-0.5 * j * j / (smooth * smooth));
    for (int i = 0; i < m; ++i) {
      double ax = 0, ay = 0, ws = 0;
      for (int j = std::max(-rad, -i); j <= std::min(rad, m - 1 - i); ++j) {
        ax += w[j + rad] * xy[2 * (i + j)];
        ay += w[j + rad] * xy[2 * (i + j) + 1];
        ws += w[j + rad];
      }
      s[2 * i] = ax / ws;
      s[2 * i + 1] = ay / ws;
    }
  } else {
    std::copy(xy, xy + 2 * m, s.begin());
  }
  for (int i = 0; i < m; ++i) {
    const int a = std::max(i - 1, 0), b = std::min(i + 1, m - 1);
    const double dt = (b - a) / rate;
    v[2 * i] = (s[2 * b] - s[2 * a]) / dt;
    v[2 * i + 1] = (s[2 * b + 1] - s[2 * a + 1]) / dt;
  }
}

namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;

double snr_db(const std::vector<double>& vobs, const std::vector<double>& res) {
  double num = 0, den = 0;
  for (std::size_t i = 0; i < vobs.size(); ++i) {
    num += vobs[i] * vobs[i];
    den += res[i] * res[i];
  }
  if (den <= 0) return 200.0;
  if (num <= 0) return 0.0;
  return 10.0 * std::log10(num / den);
}

class Fitter {
 public:
  Fitter(const std::vector<double>& t, const std::vector<double>& v)
      : t_(t), v_(v), m_(static_cast<int>(t.size())) {}

  // residual r = v_model - v_obs (2m)
  void residual(const std::vector<Lognormal>& c, std::vector<double>& r) const {
    r.assign(2 * static_cast<std::size_t>(m_), 0.0);
    for (int k = 0; k < m_; ++k) {
      double vx, vy;
      sigma_lognormal_velocity(c.data(), static_cast<int>(c.size()), t_[k], vx, vy);
      r[2 * k] = vx - v_[2 * k];
      r[2 * k + 1] = vy - v_[2 * k + 1];
    }
  }

  double cost(const std::vector<Lognormal>& c, std::vector<double>& r) const {
    residual(c, r);
    double s = 0;
    for (double x : r) s += x * x;
    return s;
  }

  // Jacobian of the residual, (2m, 6K), parameters in struct order.
  void jacobian(const std::vector<Lognormal>& c, Mat& J) const {
    const int K = static_cast<int>(c.size());
    J.setZero(2 * m_, 6 * K);
    double g[2][6];
    for (int i = 0; i < K; ++i)
      for (int k = 0; k < m_; ++k) {
        if (t_[k] <= c[i].t0) continue;
        lognormal_velocity_gradient(c[i], t_[k], g);
        for (int q = 0; q < 6; ++q) {
          J(2 * k, 6 * i + q) = g[0][q];
          J(2 * k + 1, 6 * i + q) = g[1][q];
        }
      }
  }

  static void add(std::vector<Lognormal>& c, const Vec& d, std::vector<Lognormal>& out) {
    out = c;
    for (std::size_t i = 0; i < c.size(); ++i) {
      Lognormal& o = out[i];
      o.D = std::abs(o.D + d[6 * i]);
      o.t0 += d[6 * i + 1];
      o.mu += d[6 * i + 2];
      o.sigma = std::clamp(o.sigma + d[6 * i + 3], kMinSigma, kMaxSigma);
      o.theta_s += d[6 * i + 4];
      o.theta_e += d[6 * i + 5];
      o.mu = std::clamp(o.mu, -12.0, 5.0);
    }
  }

  double levenberg_marquardt(std::vector<Lognormal>& c, int iterations) const {
    std::vector<double> r, r2;
    double f = cost(c, r);
    double damping = 1e-3;
    Mat J, A;
    Vec g, d;
    std::vector<Lognormal> trial;
    for (int it = 0; it < iterations; ++it) {
      jacobian(c, J);
      Eigen::Map<const Vec> rv(r.data(), static_cast<Eigen::Index>(r.size()));
      A.noalias() = J.transpose() * J;
      g.noalias() = J.transpose() * rv;
      bool improved = false;
      for (int tries = 0; tries < 8; ++tries) {
        Mat M = A;
        for (Eigen::Index q = 0; q < M.rows(); ++q) M(q, q) += damping * (A(q, q) + 1e-12);
        d = M.ldlt().solve(-g);
        if (!d.allFinite()) {
          damping *= 10;
          continue;
        }
        add(c, d, trial);
        const double f2 = cost(trial, r2);
        if (f2 < f) {
          const double rel = (f - f2) / std::max(f, 1e-300);
          c.swap(trial);
          r.swap(r2);
          f = f2;
          damping = std::max(damping / 3.0, 1e-9);
          improved = true;
          if (rel < 1e-7) return f;
          break;
        }
        damping *= 4.0;
      }
      if (!improved) break;
    }
    return f;
  }

  // Initial lognormal for the speed bump at sample p of the field w (2m).
  Lognormal initial(const std::vector<double>& w, int p) const {
    std::vector<double> s(m_);
    for (int k = 0; k < m_; ++k) s[k] = std::hypot(w[2 * k], w[2 * k + 1]);
    const double half = 0.5 * s[p];
    int a = p, b = p;
    while (a > 0 && s[a - 1] > half && s[a - 1] <= s[a]) --a;
    while (b < m_ - 1 && s[b + 1] > half && s[b + 1] <= s[b]) ++b;
    const double dt = m_ > 1 ? t_[1] - t_[0] : 1.0;
    // interpolate the half-height crossings (or take the bump's edge)
    double ta = t_[a], tb = t_[b];
    if (a > 0 && s[a - 1] <= half && s[a] > s[a - 1])
      ta = t_[a] - dt * (s[a] - half) / (s[a] - s[a - 1]);
    else
      ta -= 0.5 * dt;
    if (b < m_ - 1 && s[b + 1] <= half && s[b] > s[b + 1])
      tb = t_[b] + dt * (s[b] - half) / (s[b] - s[b + 1]);
    else
      tb += 0.5 * dt;
    const double tm = t_[p];
    double rho = (tm - ta) / std::max(tb - ta, 1e-12);
    rho = std::clamp(rho, 0.05, 0.47);
    const double c = std::sqrt(2.0 * std::log(2.0));
    double a_ = std::log(1.0 / rho - 1.0);
    double sigma = std::clamp(a_ / c, 0.1, 0.8);
    a_ = sigma * c;
    const double tau_m = std::max((tb - ta) / (std::exp(a_) - std::exp(-a_)), 1e-6);
    Lognormal L;
    L.sigma = sigma;
    L.mu = std::log(tau_m) + sigma * sigma;
    L.t0 = tm - tau_m;
    const double lam_mode = std::exp(-0.5 * sigma * sigma) / (sigma * kSqrt2Pi * tau_m);
    L.D = s[p] / lam_mode;
    // angles from the observed direction at Lambda = 0.25 and 0.75
    const double th_p = std::atan2(w[2 * p + 1], w[2 * p]);
    auto angle_at = [&](double t) {
      double x = (t - t_[0]) / dt;
      int k = std::clamp(static_cast<int>(std::lround(x)), 0, m_ - 1);
      double th = std::atan2(w[2 * k + 1], w[2 * k]);
      while (th - th_p > kPi) th -= 2 * kPi;
      while (th - th_p < -kPi) th += 2 * kPi;
      return th;
    };
    const double t25 = L.t0 + std::exp(L.mu - 0.6745 * sigma);
    const double t75 = L.t0 + std::exp(L.mu + 0.6745 * sigma);
    double span = 2.0 * (angle_at(t75) - angle_at(t25));
    span = std::clamp(span, -kPi, kPi);
    L.theta_s = th_p - 0.5 * span;
    L.theta_e = th_p + 0.5 * span;
    return L;
  }

  int m() const { return m_; }

 private:
  const std::vector<double>& t_;
  const std::vector<double>& v_;
  int m_;
};

std::vector<int> speed_peaks(const std::vector<double>& w, int m, double rel) {
  std::vector<double> s(m);
  double smax = 0;
  for (int k = 0; k < m; ++k) {
    s[k] = std::hypot(w[2 * k], w[2 * k + 1]);
    smax = std::max(smax, s[k]);
  }
  std::vector<int> peaks;
  for (int k = 0; k < m; ++k) {
    const bool left = k == 0 || s[k] >= s[k - 1];
    const bool right = k == m - 1 || s[k] > s[k + 1];
    if (left && right && s[k] >= rel * smax) peaks.push_back(k);
  }
  return peaks;
}

}  // namespace

ExtractResult sigma_lognormal_extract(const double* xy, int m, double rate,
                                      const ExtractOptions& opt) {
  ASSOCVAE_CHECK(m >= 4, "a stroke needs at least 4 points to extract lognormals, got ", m);
  ASSOCVAE_CHECK(rate > 0 && std::isfinite(rate), "rate must be positive, got ", rate);
  std::vector<double> v(2 * static_cast<std::size_t>(m)), t(m);
  stroke_velocity(xy, m, rate, opt.smooth, v.data());
  for (int k = 0; k < m; ++k) t[k] = k / rate;
  Fitter fit(t, v);
  ExtractResult res;
  std::vector<double> r;
  double energy = 0;
  for (double x : v) energy += x * x;
  if (energy <= 0) {  // a pen that does not move: one tiny component
    res.comps.push_back({1e-9, -0.05, std::log(0.1), 0.3, 0.0, 0.0});
    res.snr_db = 0.0;
    return res;
  }
  for (int p : speed_peaks(v, m, 0.05)) {
    if (static_cast<int>(res.comps.size()) >= opt.max_components) break;
    res.comps.push_back(fit.initial(v, p));
  }
  if (res.comps.empty()) res.comps.push_back(fit.initial(v, 0));
  fit.levenberg_marquardt(res.comps, opt.max_iterations);
  fit.residual(res.comps, r);
  res.snr_db = snr_db(v, r);
  int stall = 0;
  while (res.snr_db < opt.target_snr_db &&
         static_cast<int>(res.comps.size()) < opt.max_components) {
    // add a component at the largest residual speed (negated residual = what is missing)
    std::vector<double> miss(r.size());
    for (std::size_t i = 0; i < r.size(); ++i) miss[i] = -r[i];
    int best = 0;
    double bs = -1;
    for (int k = 0; k < m; ++k) {
      const double s = std::hypot(miss[2 * k], miss[2 * k + 1]);
      if (s > bs) {
        bs = s;
        best = k;
      }
    }
    std::vector<Lognormal> trial = res.comps;
    trial.push_back(fit.initial(miss, best));
    fit.levenberg_marquardt(trial, opt.max_iterations / 2 + 1);
    std::vector<double> r2;
    fit.residual(trial, r2);
    const double s2 = snr_db(v, r2);
    if (s2 > res.snr_db + 0.1) {
      res.comps.swap(trial);
      r.swap(r2);
      res.snr_db = s2;
      stall = 0;
    } else if (++stall >= 2) {
      break;
    } else {
      res.comps.swap(trial);  // keep trying from the larger model
      r.swap(r2);
      res.snr_db = std::max(res.snr_db, s2);
    }
  }
  return res;
}

double sigma_lognormal_snr(const Lognormal* comps, int k, const double* xy, int m, double rate,
                           double smooth) {
  ASSOCVAE_CHECK(m >= 2 && rate > 0, "bad stroke for SNR");
  std::vector<double> v(2 * static_cast<std::size_t>(m)), r(2 * static_cast<std::size_t>(m));
  stroke_velocity(xy, m, rate, smooth, v.data());
  for (int j = 0; j < m; ++j) {
    double vx, vy;
    sigma_lognormal_velocity(comps, k, j / rate, vx, vy);
    r[2 * j] = vx - v[2 * j];
    r[2 * j + 1] = vy - v[2 * j + 1];
  }
  return snr_db(v, r);
}

std::vector<ExtractResult> sigma_lognormal_extract_batch(const double* xy,
                                                         const std::int64_t* offsets,
                                                         const double* rates, std::int64_t count,
                                                         const ExtractOptions& opt, int threads) {
  for (std::int64_t i = 0; i < count; ++i) {
    ASSOCVAE_CHECK(offsets[i + 1] - offsets[i] >= 4, "stroke ", i, " has fewer than 4 points");
    ASSOCVAE_CHECK(rates[i] > 0 && std::isfinite(rates[i]), "stroke ", i,
                   ": rate must be positive");
  }
  std::vector<ExtractResult> out(static_cast<std::size_t>(count));
  ThreadPool::shared(threads).for_each_dynamic(count, [&](std::ptrdiff_t i) {
    out[static_cast<std::size_t>(i)] = sigma_lognormal_extract(
        xy + 2 * offsets[i], static_cast<int>(offsets[i + 1] - offsets[i]), rates[i], opt);
  });
  return out;
}

}  // namespace assocvae::data
