// EM for Gaussian mixtures and sampling (see gmm.hpp; the initialisation is in kmeans.cpp).
#include "gmm/gmm.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numeric>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"
#include "gmm/kernel.hpp"

namespace assocvae::gmm {

namespace {

constexpr double kLog2Pi = 1.8378770664093454835606594728112;
constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kNegInf = -std::numeric_limits<double>::infinity();

using ColMap = Eigen::Map<Eigen::MatrixXd>;
using ConstColMap = Eigen::Map<const Eigen::MatrixXd>;

/// Columns per band of the triangular products (a multiple of both kernels'
/// panel widths, 8 and 16).
constexpr std::ptrdiff_t kBand = 96;

/// Rows per chunk of the E-step: about 1 MiB of doubles per chunk buffer,
/// a function of D only so that chunking never depends on the thread count.
std::ptrdiff_t chunk_rows(std::ptrdiff_t D) {
  return std::clamp<std::ptrdiff_t>(131072 / std::max<std::ptrdiff_t>(D, 1), 64, 1024);
}

/// Factor one covariance block; on failure add `reg` (x10 each time) to its
/// diagonal. Returns true when a repair was needed.
bool factor_full(Eigen::Ref<RowMatrixXd> cov, Eigen::Ref<RowMatrixXd> L, double& log_det_half,
                 double reg) {
  const auto D = cov.rows();
  bool repaired = false;
  for (int attempt = 0; attempt < 40; ++attempt) {
    bool finite = cov.allFinite();
    if (finite) {
      Eigen::LLT<Eigen::MatrixXd> llt(cov);
      if (llt.info() == Eigen::Success) {
        Eigen::MatrixXd l = llt.matrixL();
        L = l;
        double s = 0.0;
        bool ok = true;
        // Numerically singular: a pivot below D eps of the largest variance.
        const double floor = static_cast<double>(D) * kEps * cov.diagonal().cwiseAbs().maxCoeff();
        for (Eigen::Index d = 0; d < D; ++d) {
          if (!(l(d, d) * l(d, d) > floor)) ok = false;
          s += std::log(l(d, d));
        }
        if (ok && std::isfinite(s)) {
          log_det_half = s;
          return repaired;
        }
      }
    } else {
      ASSOCVAE_THROW(Error, "covariance has non-finite entries");
    }
    const double scale = std::max(1.0, cov.diagonal().cwiseAbs().maxCoeff());
    cov.diagonal().array() += reg * scale;
    reg *= 10.0;
    repaired = true;
  }
  ASSOCVAE_THROW(Error, "covariance could not be made positive definite");
}

struct Workspace {
  // CSR-like transpose of the non-zero responsibilities: per component, the
  // rows and weights of the samples it explains.
  std::vector<std::vector<std::ptrdiff_t>> rows;
  std::vector<std::vector<double>> vals;
  std::vector<RowMatrixXd> partial1, partial2;  // per pool slot (dense diag M-step)
  std::vector<Eigen::VectorXd> partial_nk;
  // Diagonal: the non-zero responsibilities row by row (CSR), in row blocks
  // of kCsrRows rows built in parallel.
  std::vector<std::vector<std::ptrdiff_t>> csr_ptr;
  std::vector<std::vector<int>> csr_col;
  std::vector<std::vector<double>> csr_val;
};

constexpr std::ptrdiff_t kCsrRows = 4096;

/// Columns per block of the sparse diagonal M-step: the K x w sums of both
/// moments (16 K w bytes) stay in L2 while X streams through once.
std::ptrdiff_t moment_block_cols(std::ptrdiff_t D, int K) {
  const std::ptrdiff_t w = (768 * 1024 / (16 * std::max(K, 1))) / 8 * 8;
  return std::clamp<std::ptrdiff_t>(w, 8, std::max<std::ptrdiff_t>(D, 8));
}

/// E-step core. mode 0: weighted log-probs; 1: log-responsibilities; 2: responsibilities.
void estep(const Mixture& mix, CRef<RowMatrixXd> X, RowMatrixXd& out, Eigen::VectorXd& lse,
           int mode, int threads) {
  const auto N = X.rows(), D = X.cols();
  const int K = mix.n_components();
  ASSOCVAE_CHECK(D == mix.n_features(), "X: expected ", mix.n_features(), " columns, got ", D);
  out.resize(N, K);
  lse.resize(N);
  const auto CH = chunk_rows(D);
  const Eigen::ArrayXd logw = mix.weights.array().log();
  const double cst = 0.5 * static_cast<double>(D) * kLog2Pi;

  // Diagonal: precompute W = [p_k, -2 mu_k p_k] (K x 2D) and c_k = sum mu^2 p.
  RowMatrixXd W;
  Eigen::VectorXd c;
  if (mix.type == CovType::Diag) {
    W.resize(K, 2 * D);
    W.leftCols(D) = mix.chol;
    W.rightCols(D) = -2.0 * mix.means.cwiseProduct(mix.chol);
    c = mix.means.cwiseAbs2().cwiseProduct(mix.chol).rowwise().sum();
  }
  PackedBt Wp;
  if (mix.type == CovType::Diag) Wp.pack(W);
  // Full: the Mahalanobis terms as one product per row chunk and component, as
  // scikit-learn does: y_k = x P_k - mu_k P_k with P_k = L_k^{-T} (Sigma_k = L_k L_k^T), so
  // ||y_k||^2 = (x - mu_k)^T Sigma_k^{-1} (x - mu_k). Bp[k] holds L_k^{-1}
  // (D x D, lower triangular), packed once; c_k = mu_k P_k. Its rows [c0, c1)
  // are zero past column c1, so each band of kBand columns of y_k is a product
  // over depth c1 only (abt_window): about half the multiplications, the
  // same bits.
  RowMatrixXd cP;
  std::unique_ptr<PackedBt[]> Bp;
  if (mix.type == CovType::Full) {
    Bp = std::make_unique<PackedBt[]>(static_cast<std::size_t>(K));
    cP.resize(K, D);
    RowMatrixXd Ik(D, D);
    for (int k = 0; k < K; ++k) {
      auto Lk = mix.chol.middleRows(static_cast<Eigen::Index>(k) * D, D);
      Ik.setIdentity();
      Lk.triangularView<Eigen::Lower>().solveInPlace(Ik);
      Ik.triangularView<Eigen::StrictlyUpper>().setZero();
      cP.row(k) = (Ik * mix.means.row(k).transpose()).transpose();
      Bp[static_cast<std::size_t>(k)].pack(Ik);
    }
  }
  ThreadPool& pool = ThreadPool::shared(threads);
  // Chunks are scheduled dynamically (every row's result is independent of
  // the thread that computes it): a core shared with another process then
  // slows the step by its share only, not by the slowest static half.
  const bool full = mix.type == CovType::Full;
  const auto n_chunks_e = (N + CH - 1) / CH;
  pool.for_each_dynamic(n_chunks_e, [&](std::ptrdiff_t ch) {
    thread_local RowMatrixXd Y;
    const auto r0 = ch * CH;
    const auto n = std::min(CH, N - r0);
    auto Xc = X.middleRows(r0, n);
    auto O = out.middleRows(r0, n);
    if (full) {
      if (Y.rows() != CH || Y.cols() != D) Y.resize(CH, D);  // one component at a time
      for (int k = 0; k < K; ++k) {                          // Y = x P_k, band by band
        const PackedBt& P = Bp[static_cast<std::size_t>(k)];
        for (std::ptrdiff_t c0 = 0; c0 < D; c0 += kBand) {
          const auto c1 = std::min<std::ptrdiff_t>(D, c0 + kBand);
          abt_window(Xc.data(), X.outerStride(), n, P, c0, c1, c1, Y.data() + c0, D);
        }
        for (Eigen::Index i = 0; i < n; ++i)
          O(i, k) =
              -0.5 * (Y.row(i) - cP.row(k)).squaredNorm() - cst - mix.log_det_half(k) + logw(k);
      }
    } else {
      abt_sq(Xc.data(), X.outerStride(), n, Wp, out.data() + r0 * K, K);  // O = [x^2, x] W^T
    }
    // Diagonal: O <- -0.5 (O + c) - cst - log_det_half + log w first; then
    // log-sum-exp and the mode's normalisation, row by row.
    const bool diag = mix.type == CovType::Diag;
    estep_rows(out.data() + r0 * K, n, K, K, diag ? c.data() : nullptr, mix.log_det_half.data(),
               logw.data(), cst, mode, lse.data() + r0);
  });
}

double mean_in_order(const Eigen::VectorXd& v, int threads) {
  // Chunked partial sums (chunk = fixed 4096 rows) combined in chunk order.
  const auto N = v.size();
  const std::ptrdiff_t CH = 4096;
  const auto nc = (N + CH - 1) / CH;
  std::vector<double> part(static_cast<std::size_t>(nc), 0.0);
  ThreadPool::shared(threads).parallel_for(nc, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (auto c = b; c < e; ++c) part[c] = v.segment(c * CH, std::min(CH, N - c * CH)).sum();
  });
  double s = 0.0;
  for (double p : part) s += p;
  return s / static_cast<double>(N);
}

int m_step_ws(CRef<RowMatrixXd> X, const RowMatrixXd& resp, CovType type, double reg_covar,
              Mixture& mix, int threads, int* empty_out, Workspace& ws) {
  const auto N = X.rows(), D = X.cols();
  const int K = static_cast<int>(resp.cols());
  ThreadPool& pool = ThreadPool::shared(threads);
  mix.type = type;
  mix.means.resize(K, D);
  mix.covariances.resize(type == CovType::Full ? K * D : K, D);
  mix.chol.resize(mix.covariances.rows(), D);
  mix.log_det_half.resize(K);

  std::ptrdiff_t nnz = 0;
  Eigen::VectorXd nk(K);
  const std::ptrdiff_t n_blocks = (N + kCsrRows - 1) / kCsrRows;
  if (type == CovType::Diag) {
    // Non-zero responsibilities row by row (CSR per row block, in parallel);
    // n_k summed over them in row order.
    ws.csr_ptr.resize(n_blocks);
    ws.csr_col.resize(n_blocks);
    ws.csr_val.resize(n_blocks);
    pool.for_each_dynamic(n_blocks, [&](std::ptrdiff_t b) {
      const auto r0 = b * kCsrRows, rn = std::min(kCsrRows, N - r0);
      auto& ptr = ws.csr_ptr[b];
      auto& col = ws.csr_col[b];
      auto& val = ws.csr_val[b];
      ptr.assign(1, 0);
      col.clear();
      val.clear();
      for (std::ptrdiff_t i = r0; i < r0 + rn; ++i) {
        const double* r = resp.data() + i * K;
        for (int k = 0; k < K; ++k)
          if (r[k] > 0.0) {
            col.push_back(k);
            val.push_back(r[k]);
          }
        ptr.push_back(static_cast<std::ptrdiff_t>(col.size()));
      }
    });
    nk.setZero();
    for (std::ptrdiff_t b = 0; b < n_blocks; ++b) {
      const auto& col = ws.csr_col[b];
      const auto& val = ws.csr_val[b];
      for (std::size_t e = 0; e < col.size(); ++e) nk(col[e]) += val[e];
      nnz += static_cast<std::ptrdiff_t>(col.size());
    }
    nk.array() += 10.0 * kEps;
  } else {
    // Transpose the non-zero responsibilities into per-component lists
    // (serial: a single pass over N x K, in row order).
    ws.rows.resize(K);
    ws.vals.resize(K);
    for (int k = 0; k < K; ++k) {
      ws.rows[k].clear();
      ws.vals[k].clear();
    }
    for (Eigen::Index i = 0; i < N; ++i) {
      const double* r = resp.data() + i * K;
      for (int k = 0; k < K; ++k)
        if (r[k] > 0.0) {
          ws.rows[k].push_back(i);
          ws.vals[k].push_back(r[k]);
          ++nnz;
        }
    }
    for (int k = 0; k < K; ++k) {
      double s = 0.0;
      for (double r : ws.vals[k]) s += r;
      nk(k) = s + 10.0 * kEps;
    }
  }
  int empty = 0;
  for (int k = 0; k < K; ++k)
    if (nk(k) < 1e-3) ++empty;
  if (empty_out) *empty_out = empty;
  mix.weights = nk / nk.sum();

  std::vector<int> repaired(static_cast<std::size_t>(K), 0);
  const bool dense_diag = type == CovType::Diag && nnz > N * static_cast<std::ptrdiff_t>(K) / 4;
  if (dense_diag) {
    // Dense responsibilities: per pool slot, GEMMs resp^T [X, X o X] over row
    // chunks, combined in slot order.
    const int T = pool.num_threads();
    ws.partial1.resize(T);
    ws.partial2.resize(T);
    for (int t = 0; t < T; ++t) {
      ws.partial1[t].setZero(K, D);
      ws.partial2[t].setZero(K, D);
    }
    const auto CH = chunk_rows(D);
    const auto n_chunks = (N + CH - 1) / CH;
    pool.parallel_for(n_chunks, [&](std::ptrdiff_t cb, std::ptrdiff_t ce, int slot) {
      thread_local RowMatrixXd sq;
      for (auto ch = cb; ch < ce; ++ch) {
        const auto r0 = ch * CH;
        const auto n = std::min(CH, N - r0);
        sq = X.middleRows(r0, n).cwiseAbs2();
        ws.partial1[slot].noalias() += resp.middleRows(r0, n).transpose() * X.middleRows(r0, n);
        ws.partial2[slot].noalias() += resp.middleRows(r0, n).transpose() * sq;
      }
    });
    for (int t = 1; t < T; ++t) {
      ws.partial1[0] += ws.partial1[t];
      ws.partial2[0] += ws.partial2[t];
    }
    for (int k = 0; k < K; ++k) {
      mix.means.row(k) = ws.partial1[0].row(k) / nk(k);
      mix.covariances.row(k) = ws.partial2[0].row(k) / nk(k) - mix.means.row(k).cwiseAbs2();
    }
  } else if (type == CovType::Diag) {
    // Sparse responsibilities: column blocks of w features, one per task;
    // each streams X's rows once (in row order) and adds r_ik x_i and
    // r_ik x_i^2 to component k's sums, held in L2. Every sum runs over the
    // samples in row order whatever the thread count or block width.
    const std::ptrdiff_t w = moment_block_cols(D, K);
    const std::ptrdiff_t n_col_blocks = (D + w - 1) / w;
    pool.for_each_dynamic(n_col_blocks, [&](std::ptrdiff_t cb) {
      const std::ptrdiff_t d0 = cb * w, wc = std::min(w, D - d0);
      // Sums of component k at k * ls (ls a multiple of 8), 64-byte aligned:
      // whole-vector updates never straddle cache lines.
      const std::ptrdiff_t ls = (wc + 7) / 8 * 8;
      thread_local std::vector<double> sums;
      sums.assign(static_cast<std::size_t>(2 * K * ls + 8), 0.0);
      double* s1 = sums.data();
      while (reinterpret_cast<std::uintptr_t>(s1) % 64 != 0) ++s1;
      double* s2 = s1 + K * ls;
      for (std::ptrdiff_t b = 0; b < n_blocks; ++b) {
        const auto r0 = b * kCsrRows;
        accumulate_moments(X.data() + r0 * X.outerStride() + d0, X.outerStride(), wc,
                           static_cast<std::ptrdiff_t>(ws.csr_ptr[b].size()) - 1,
                           ws.csr_ptr[b].data(), ws.csr_col[b].data(), ws.csr_val[b].data(), s1, s2,
                           ls);
      }
      for (int k = 0; k < K; ++k) {
        Eigen::Map<const Eigen::RowVectorXd> a(s1 + k * ls, wc), q(s2 + k * ls, wc);
        auto mean = mix.means.row(k).segment(d0, wc);
        mean = a / nk(k);
        mix.covariances.row(k).segment(d0, wc) = q / nk(k) - mean.cwiseAbs2();
      }
    });
  }

  pool.for_each_dynamic(K, [&](std::ptrdiff_t k) {
    if (type == CovType::Diag) {
      auto v = mix.covariances.row(k);
      v.array() += reg_covar;
      const double vmax = v.cwiseAbs().maxCoeff();
      const double floor = static_cast<double>(D) * kEps * vmax;
      for (Eigen::Index d = 0; d < D; ++d) {
        if (!(v(d) > floor)) {  // (numerically) singular feature: regularise
          v(d) = std::max(v(d), 0.0) + std::max(reg_covar, 1e-10) * std::max(1.0, vmax);
          repaired[k] = 1;
        }
      }
      mix.chol.row(k) = v.cwiseInverse();
      mix.log_det_half(k) = 0.5 * v.array().log().sum();
      return;
    }
    const auto& rows = ws.rows[k];
    const auto& vals = ws.vals[k];
    const auto m = static_cast<std::ptrdiff_t>(rows.size());
    // Full covariance: mean, then the centred scatter by rank-k updates of
    // gathered rows sqrt(r_ik) (x_i - mu_k), CH rows at a time.
    Eigen::RowVectorXd mu = Eigen::RowVectorXd::Zero(D);
    for (std::ptrdiff_t j = 0; j < m; ++j) mu.noalias() += vals[j] * X.row(rows[j]);
    mu /= nk(k);
    mix.means.row(k) = mu;
    // S = Z^T Z for Z the weighted centred rows, as Zt Zt^T over chunks of
    // CH gathered rows, Zt = Z^T (D x CH). Only the lower triangle is
    // multiplied, kBand rows of S at a time (abt_window over columns [0, r1)),
    // and mirrored: S_ij and S_ji are the same products in the same order, so
    // this is the matrix that both triangles gave.
    const auto CH = chunk_rows(D);
    thread_local RowMatrixXd Zt, S, Sc;  // Sc: one band of S's rows
    thread_local PackedBt Zp;            // its buffers kept from chunk to chunk
    if (Zt.rows() != D || Zt.cols() != CH) Zt.resize(D, CH);
    S.setZero(D, D);
    Sc.resize(kBand, D);
    std::ptrdiff_t fill = 0;
    for (std::ptrdiff_t j = 0; j <= m; ++j) {
      if (fill == CH || (j == m && fill > 0)) {
        Zp.pack(Zt.leftCols(fill));
        for (std::ptrdiff_t r0 = 0; r0 < D; r0 += kBand) {
          const auto r1 = std::min<std::ptrdiff_t>(D, r0 + kBand);
          abt_window(Zt.data() + r0 * CH, CH, r1 - r0, Zp, 0, r1, fill, Sc.data(), D);
          S.block(r0, 0, r1 - r0, r1) += Sc.topLeftCorner(r1 - r0, r1);
        }
        fill = 0;
      }
      if (j == m) break;
      Zt.col(fill++) = (std::sqrt(vals[j]) * (X.row(rows[j]) - mu)).transpose();
    }
    S.triangularView<Eigen::StrictlyUpper>() = S.transpose();
    auto cov = mix.covariances.middleRows(k * D, D);
    cov = S / nk(k);
    cov.diagonal().array() += reg_covar;
    repaired[k] = factor_full(cov, mix.chol.middleRows(k * D, D), mix.log_det_half(k),
                              std::max(reg_covar, 1e-10))
                      ? 1
                      : 0;
  });
  return std::accumulate(repaired.begin(), repaired.end(), 0);
}

FitResult run_em(CRef<RowMatrixXd> X, Mixture mix, const FitOptions& opt, int init,
                 const Progress& progress, Workspace& ws, RowMatrixXd& resp, int repaired0,
                 int empty0) {
  FitResult res;
  res.repaired = repaired0;
  res.empty = empty0;
  Eigen::VectorXd lse;
  double lb = kNegInf;
  for (int it = 1; it <= opt.max_iter; ++it) {
    const double prev = lb;
    estep(mix, X, resp, lse, 2, opt.threads);
    lb = mean_in_order(lse, opt.threads);
    if (!std::isfinite(lb))
      ASSOCVAE_THROW(Error, "EM: the log-likelihood became non-finite at iteration ", it);
    res.history.push_back(lb);
    int empty = 0;
    res.repaired += m_step_ws(X, resp, mix.type, opt.reg_covar, mix, opt.threads, &empty, ws);
    res.empty = empty;
    res.n_iter = it;
    const bool stop = progress && !progress(init, it, lb);
    if (std::abs(lb - prev) < opt.tol) {
      res.converged = true;
      break;
    }
    if (stop) break;
  }
  res.lower_bound = lb;
  res.mixture = std::move(mix);
  return res;
}

void check_data(CRef<RowMatrixXd> X, int K) {
  ASSOCVAE_CHECK(X.rows() > 0 && X.cols() > 0, "X: is empty");
  ASSOCVAE_CHECK(K >= 1, "n_components: must be >= 1, got ", K);
  ASSOCVAE_CHECK(X.rows() >= K, "X: n_samples=", X.rows(), " must be >= n_components=", K);
  ASSOCVAE_CHECK(all_finite(X), "X: contains NaN or Inf");
}

}  // namespace

void FitOptions::validate() const {
  ASSOCVAE_CHECK(max_iter >= 1, "max_iter: must be >= 1, got ", max_iter);
  ASSOCVAE_CHECK(std::isfinite(tol) && tol >= 0.0, "tol: must be finite and >= 0, got ", tol);
  ASSOCVAE_CHECK(std::isfinite(reg_covar) && reg_covar >= 0.0,
                 "reg_covar: must be finite and >= 0, got ", reg_covar);
  ASSOCVAE_CHECK(n_init >= 1, "n_init: must be >= 1, got ", n_init);
  ASSOCVAE_CHECK(kmeans_iter >= 0, "kmeans_iter: must be >= 0, got ", kmeans_iter);
  ASSOCVAE_CHECK(std::isfinite(kmeans_tol) && kmeans_tol >= 0.0,
                 "kmeans_tol: must be finite and >= 0, got ", kmeans_tol);
  ASSOCVAE_CHECK(threads >= 0, "threads: must be >= 0 (0: all hardware threads), got ", threads);
}

InitMethod parse_init(const std::string& name) {
  if (name == "kmeans") return InitMethod::KMeans;
  if (name == "k-means++") return InitMethod::KMeansPlusPlus;
  if (name == "random") return InitMethod::Random;
  if (name == "random_from_data") return InitMethod::RandomFromData;
  ASSOCVAE_THROW(InvalidArgument,
                 "init_params: must be one of 'kmeans', 'k-means++', 'random', "
                 "'random_from_data', got '",
                 name, "'");
}

const char* to_string(InitMethod m) {
  switch (m) {
    case InitMethod::KMeans:
      return "kmeans";
    case InitMethod::KMeansPlusPlus:
      return "k-means++";
    case InitMethod::Random:
      return "random";
    case InitMethod::RandomFromData:
      return "random_from_data";
  }
  return "unknown";
}

CovType parse_cov_type(const std::string& name) {
  if (name == "full") return CovType::Full;
  if (name == "diag") return CovType::Diag;
  ASSOCVAE_THROW(InvalidArgument, "covariance_type: must be one of 'full', 'diag', got '", name,
                 "'");
}

double Mixture::n_parameters() const {
  const double K = n_components(), D = n_features();
  const double cov = type == CovType::Full ? K * D * (D + 1) / 2 : K * D;
  return cov + K * D + K - 1;
}

void Mixture::validate() const {
  const auto K = means.rows(), D = means.cols();
  ASSOCVAE_CHECK(K >= 1 && D >= 1, "mixture: means must be a non-empty K x D matrix");
  ASSOCVAE_CHECK(weights.size() == K, "weights: expected ", K, " entries, got ", weights.size());
  ASSOCVAE_CHECK(weights.allFinite() && (weights.array() > 0).all(),
                 "weights: must be finite and positive");
  ASSOCVAE_CHECK(std::abs(weights.sum() - 1.0) < 1e-6, "weights: must sum to 1, got ",
                 weights.sum());
  ASSOCVAE_CHECK(all_finite(means), "means: contains NaN or Inf");
  const auto rows = type == CovType::Full ? K * D : K;
  ASSOCVAE_CHECK(covariances.rows() == rows && covariances.cols() == D,
                 "covariances: expected shape ", type == CovType::Full ? "(K, D, D)" : "(K, D)");
  ASSOCVAE_CHECK(all_finite(covariances), "covariances: contains NaN or Inf");
  if (type == CovType::Diag)
    ASSOCVAE_CHECK((covariances.array() > 0).all(), "covariances: diagonal variances must be > 0");
  else
    for (Eigen::Index k = 0; k < K; ++k) {
      auto b = covariances.middleRows(k * D, D);
      ASSOCVAE_CHECK((b - b.transpose()).cwiseAbs().maxCoeff() <=
                         1e-8 * std::max(1.0, b.cwiseAbs().maxCoeff()),
                     "covariances[", k, "]: not symmetric");
    }
}

int Mixture::refresh(double extra_reg) {
  const int K = n_components();
  const auto D = n_features();
  chol.resize(covariances.rows(), D);
  log_det_half.resize(K);
  int repaired = 0;
  for (int k = 0; k < K; ++k) {
    if (type == CovType::Full) {
      repaired += factor_full(covariances.middleRows(k * D, D), chol.middleRows(k * D, D),
                              log_det_half(k), extra_reg);
    } else {
      auto v = covariances.row(k);
      ASSOCVAE_CHECK(v.allFinite(), "covariances: contains NaN or Inf");
      bool rep = false;
      for (Eigen::Index d = 0; d < D; ++d)
        if (!(v(d) > 0.0)) {
          v(d) = extra_reg;
          rep = true;
        }
      repaired += rep;
      chol.row(k) = v.cwiseInverse();
      log_det_half(k) = 0.5 * v.array().log().sum();
    }
  }
  return repaired;
}

void weighted_log_prob(const Mixture& mix, CRef<RowMatrixXd> X, RowMatrixXd& out,
                       Eigen::VectorXd& lse, bool normalize, int threads) {
  ASSOCVAE_CHECK(all_finite(X), "X: contains NaN or Inf");
  estep(mix, X, out, lse, normalize ? 1 : 0, threads);
}

int m_step(CRef<RowMatrixXd> X, const RowMatrixXd& resp, CovType type, double reg_covar,
           Mixture& mix, int threads, int* empty) {
  ASSOCVAE_CHECK(resp.rows() == X.rows() && resp.cols() >= 1, "resp: expected ", X.rows(), " rows");
  Workspace ws;
  return m_step_ws(X, resp, type, reg_covar, mix, threads, empty, ws);
}

FitResult fit(CRef<RowMatrixXd> X, int K, CovType type, const FitOptions& opt,
              const Progress& progress) {
  check_data(X, K);
  opt.validate();
  Workspace ws;
  RowMatrixXd resp;
  FitResult best;
  bool have = false;
  for (int init = 0; init < opt.n_init; ++init) {
    Rng r = Rng::stream(opt.seed, static_cast<std::uint64_t>(init));
    initial_resp(X, K, opt, r.next_u64(), resp);
    Mixture mix;
    int empty = 0;
    const int rep = m_step_ws(X, resp, type, opt.reg_covar, mix, opt.threads, &empty, ws);
    FitResult res = run_em(X, std::move(mix), opt, init, progress, ws, resp, rep, empty);
    if (!have || res.lower_bound > best.lower_bound) {
      best = std::move(res);
      best.best_init = init;
      have = true;
    }
  }
  return best;
}

FitResult fit_from(CRef<RowMatrixXd> X, const Mixture& start, const FitOptions& opt,
                   const Progress& progress) {
  check_data(X, start.n_components());
  opt.validate();
  start.validate();
  ASSOCVAE_CHECK(X.cols() == start.n_features(), "X: expected ", start.n_features(),
                 " columns, got ", X.cols());
  Mixture mix = start;
  const int rep = mix.refresh(std::max(opt.reg_covar, 1e-10));
  Workspace ws;
  RowMatrixXd resp;
  return run_em(X, std::move(mix), opt, 0, progress, ws, resp, rep, 0);
}

void sample(const Mixture& mix, int n, std::uint64_t seed, RowMatrixXd& X,
            std::vector<int>& labels) {
  ASSOCVAE_CHECK(n >= 1, "n_samples: must be >= 1, got ", n);
  const int K = mix.n_components();
  const auto D = mix.n_features();
  ASSOCVAE_CHECK(mix.chol.rows() == mix.covariances.rows(), "mixture: not factored");
  Rng rng(seed);
  X.resize(n, D);
  labels.assign(static_cast<std::size_t>(n), 0);
  Eigen::VectorXd cum(K);
  std::partial_sum(mix.weights.data(), mix.weights.data() + K, cum.data());
  Eigen::VectorXd z(D);
  for (int i = 0; i < n; ++i) {
    const double u = rng.uniform() * cum(K - 1);
    int k = 0;
    while (k < K - 1 && cum(k) <= u) ++k;
    labels[i] = k;
    for (Eigen::Index d = 0; d < D; ++d) z(d) = rng.normal();
    if (mix.type == CovType::Full)
      X.row(i) = mix.means.row(k) +
                 (mix.chol.middleRows(k * D, D).triangularView<Eigen::Lower>() * z).transpose();
    else
      X.row(i) =
          mix.means.row(k).array() + mix.covariances.row(k).array().sqrt() * z.transpose().array();
  }
}

}  // namespace assocvae::gmm
