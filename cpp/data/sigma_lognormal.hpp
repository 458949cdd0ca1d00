// Sigma-lognormal model of handwriting (Plamondon's kinematic theory).
//
// A stroke's pen velocity is a sum of K lognormal impulses. Component i,
// with parameters (D, t0, mu, sigma, theta_s, theta_e), contributes for
// t > t0, with tau = t - t0 and z = (ln tau - mu) / sigma,
//
//   lambda(t) = exp(-z^2 / 2) / (sigma sqrt(2 pi) tau)        (lognormal pdf)
//   Lambda(t) = (1 + erf(z / sqrt 2)) / 2                     (its cdf)
//   phi(t)    = theta_s + (theta_e - theta_s) Lambda(t)
//   v_i(t)    = D lambda(t) [cos phi(t), sin phi(t)]
//
// so each component traces a circular arc of length D turning from theta_s
// to theta_e, and its displacement has the closed form
//   p_i(t) = D / dtheta [sin phi - sin theta_s, cos theta_s - cos phi]
// (dtheta = theta_e - theta_s; D Lambda [cos theta_s, sin theta_s] when
// dtheta = 0), which the synthesis uses: positions are exact, no quadrature.
//
// Extraction fits the model to an observed velocity profile: speed peaks are
// located, each gets an initial lognormal (mode at the peak, width from the
// peak's half-height span, angles from the observed direction), then all 6K
// parameters are refined together by Levenberg-Marquardt on
//   E = sum_k || v_model(t_k) - v_obs(t_k) ||^2
// with the analytic Jacobian; while the fit is below the requested SNR a
// component is added at the largest residual speed peak and the whole set
// refitted. SNR = 10 log10( sum ||v_obs||^2 / sum ||v_obs - v_model||^2 ).
#pragma once

#include <cstdint>
#include <vector>

namespace assocvae::data {

/// One lognormal impulse (times in seconds, angles in radians).
struct Lognormal {
  double D, t0, mu, sigma, theta_s, theta_e;
};

static_assert(sizeof(Lognormal) == 6 * sizeof(double), "Lognormal is read from (M, 6) arrays");

/// Velocity of the components at time t (vx, vy).
void sigma_lognormal_velocity(const Lognormal* comps, int k, double t, double& vx, double& vy);

/// Gradient of one component's velocity at time t with respect to its
/// parameters (D, t0, mu, sigma, theta_s, theta_e): g[0][j] = d vx / d p_j,
/// g[1][j] = d vy / d p_j (zero before t0). With Lambda' = lambda:
///   d lambda/d t0 = lambda (1 + z/sigma) / tau,  d Lambda/d t0 = -lambda
///   d lambda/d mu = lambda z / sigma,            d Lambda/d mu = -lambda tau
///   d lambda/d sigma = lambda (z^2 - 1) / sigma, d Lambda/d sigma = -lambda tau z
///   d phi/d theta_s = 1 - Lambda,                d phi/d theta_e = Lambda.
void lognormal_velocity_gradient(const Lognormal& c, double t, double g[2][6]);

/// Displacement from the start (t -> -inf) at time t.
void sigma_lognormal_position(const Lognormal* comps, int k, double t, double& x, double& y);

/// Time span that holds the movement: [min t0 + exp(mu - 3 sigma), max t0 + exp(mu + 3 sigma)].
void sigma_lognormal_span(const Lognormal* comps, int k, double& t_begin, double& t_end);

/// Positions of each item (components comp_offsets[i] .. comp_offsets[i+1]-1)
/// at n equally spaced times over its span -> out (count, n, 2); with
/// `windows` (count, 2) = (t_begin, t_end) per item, over that window instead
/// (e.g. the observed interval of a fitted stroke).
void sigma_lognormal_synthesize(const Lognormal* comps, const std::int64_t* comp_offsets,
                                std::int64_t count, int n, double* out, int threads,
                                const double* windows = nullptr);

struct ExtractOptions {
  double target_snr_db = 20.0;  ///< stop adding components once reached
  int max_components = 16;
  int max_iterations = 60;  ///< Levenberg-Marquardt iterations per refit
  double smooth = 1.0;      ///< Gaussian smoothing of positions, in samples (0: none)
};

struct ExtractResult {
  std::vector<Lognormal> comps;
  double snr_db = 0.0;
};

/// Fit the model to the velocity of a stroke sampled at `rate` Hz
/// (xy: m points, row-major (m, 2), m >= 4). The time of point k is k / rate.
ExtractResult sigma_lognormal_extract(const double* xy, int m, double rate,
                                      const ExtractOptions& opt);

/// Observed velocity used by the extraction (smoothed central differences):
/// v (m, 2).
void stroke_velocity(const double* xy, int m, double rate, double smooth, double* v);

/// SNR (dB) of the model against the stroke's velocity.
double sigma_lognormal_snr(const Lognormal* comps, int k, const double* xy, int m, double rate,
                           double smooth);

/// Extract many strokes (stroke s = points offsets[s] .. offsets[s+1]-1) in
/// parallel; results in input order.
std::vector<ExtractResult> sigma_lognormal_extract_batch(const double* xy,
                                                         const std::int64_t* offsets,
                                                         const double* rates, std::int64_t count,
                                                         const ExtractOptions& opt, int threads);

}  // namespace assocvae::data
