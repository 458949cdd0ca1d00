// k-means for the GMM initialisation: greedy k-means++ seeding and Lloyd
// iterations on the abt() GEMM kernel, with Hamerly's bounds to skip rows
// whose label cannot change (see gmm.hpp).
//
// Determinism: a row's distances come from abt() on that row alone (its
// result does not depend on the other rows of the block, nor on the thread),
// labels and bounds are per row, the centre sums run over the rows in row
// order (the columns split between tasks), and every scalar sum runs over
// fixed 4096-row chunks combined in chunk order. Nothing depends on the
// thread count.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"
#include "gmm/gmm.hpp"
#include "gmm/kernel.hpp"

namespace assocvae::gmm {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::ptrdiff_t kSumChunk = 4096;

/// Rows per distance block: about 1 MiB of centred rows, a function of D only.
std::ptrdiff_t block_rows(std::ptrdiff_t D) {
  return std::clamp<std::ptrdiff_t>(131072 / std::max<std::ptrdiff_t>(D, 1), 64, 1024);
}

/// sum_i f(i) over [0, n) in fixed chunks combined in chunk order.
template <class F>
double ordered_sum(std::ptrdiff_t n, ThreadPool& pool, F&& f) {
  const auto nc = (n + kSumChunk - 1) / kSumChunk;
  std::vector<double> part(static_cast<std::size_t>(nc), 0.0);
  pool.for_each_dynamic(nc, [&](std::ptrdiff_t c) {
    double s = 0.0;
    const auto e = std::min(n, (c + 1) * kSumChunk);
    for (auto i = c * kSumChunk; i < e; ++i) s += f(i);
    part[c] = s;
  });
  double s = 0.0;
  for (double p : part) s += p;
  return s;
}

/// X seen from its column means m: the centred squared norms |x_i - m|^2 and
/// the products (x_i - m) (c - m)^T for packed centred centres.
struct Centred {
  CRef<RowMatrixXd> X;
  Eigen::RowVectorXd m;
  Eigen::VectorXd xsq;
  ThreadPool& pool;

  Centred(CRef<RowMatrixXd> X_, ThreadPool& p) : X(X_), pool(p) {
    const auto N = X.rows(), D = X.cols();
    // Column sums in row order, the columns split into blocks (any split
    // gives the same sums).
    m.setZero(D);
    const std::ptrdiff_t T = pool.num_threads();
    const std::ptrdiff_t w = std::max<std::ptrdiff_t>(8, ((D + T - 1) / T + 7) / 8 * 8);
    const auto nb = (D + w - 1) / w;
    pool.for_each_dynamic(nb, [&](std::ptrdiff_t b) {
      const auto d0 = b * w, wc = std::min(w, D - d0);
      auto seg = m.segment(d0, wc);
      for (Eigen::Index i = 0; i < N; ++i) seg += X.row(i).segment(d0, wc);
    });
    m /= static_cast<double>(N);
    xsq.resize(N);
    pool.for_each_dynamic((N + 255) / 256, [&](std::ptrdiff_t c) {
      const auto e = std::min<std::ptrdiff_t>(N, (c + 1) * 256);
      for (auto i = c * 256; i < e; ++i) xsq(i) = (X.row(i) - m).squaredNorm();
    });
  }

  /// Pack the centred rows of C; csq gets their squared norms.
  void pack(const RowMatrixXd& C, PackedBt& P, Eigen::VectorXd& csq) const {
    RowMatrixXd Cc = C.rowwise() - m;
    csq = Cc.rowwise().squaredNorm();
    P.pack(Cc);
  }

  /// G (n x P.rows(), row stride ldg) = (X[rows] - m) Cc^T for n rows
  /// (rows == nullptr: the contiguous rows r0 .. r0 + n - 1).
  void cross(const std::ptrdiff_t* rows, std::ptrdiff_t r0, std::ptrdiff_t n, const PackedBt& P,
             double* G, std::ptrdiff_t ldg) const {
    thread_local RowMatrixXd A;
    const auto D = X.cols();
    if (A.rows() < n || A.cols() != D) A.resize(std::max<std::ptrdiff_t>(n, A.rows()), D);
    for (std::ptrdiff_t j = 0; j < n; ++j) A.row(j) = X.row(rows ? rows[j] : r0 + j) - m;
    abt(A.data(), D, n, P, G, ldg);
  }
};

/// Mean variance of X's columns: mean_i |x_i - m|^2 / D.
double mean_variance(const Centred& c) {
  const auto N = c.X.rows();
  return ordered_sum(N, c.pool, [&](std::ptrdiff_t i) { return c.xsq(i); }) /
         (static_cast<double>(N) * static_cast<double>(c.X.cols()));
}

/// Per-row Hamerly state of Lloyd's iterations.
struct Bounds {
  std::vector<int> label;
  Eigen::VectorXd upper;  ///< >= distance to the assigned centre
  Eigen::VectorXd lower;  ///< <= distance to every other centre
};

/// Assign rows to their nearest centre. With `all`, every row is computed;
/// otherwise a row whose bounds prove its label is kept after tightening its
/// upper bound to the exact distance. Returns the number of labels changed.
std::ptrdiff_t assign(const Centred& cx, const RowMatrixXd& C, bool all, Bounds& b) {
  const auto N = cx.X.rows();
  const auto K = C.rows();
  PackedBt P;
  Eigen::VectorXd csq;
  cx.pack(C, P, csq);
  const double cmax = csq.maxCoeff();
  // Candidates: rows that need their distances recomputed, per fixed chunk.
  const auto nc = (N + kSumChunk - 1) / kSumChunk;
  std::vector<std::vector<std::ptrdiff_t>> act(static_cast<std::size_t>(nc));
  cx.pool.for_each_dynamic(nc, [&](std::ptrdiff_t c) {
    auto& a = act[c];
    a.clear();
    const auto e = std::min(N, (c + 1) * kSumChunk);
    for (auto i = c * kSumChunk; i < e; ++i) {
      if (!all) {
        // rounding slack of the GEMM-formed distances the bounds came from
        const double slack = 1e-6 * std::sqrt(cx.xsq(i) + cmax);
        if (b.upper(i) + slack < b.lower(i)) continue;
        b.upper(i) = (cx.X.row(i) - C.row(b.label[i])).norm();
        if (b.upper(i) + slack < b.lower(i)) continue;
      }
      a.push_back(i);
    }
  });
  std::vector<std::ptrdiff_t> rows;
  for (auto& a : act) rows.insert(rows.end(), a.begin(), a.end());
  const auto n_act = static_cast<std::ptrdiff_t>(rows.size());
  const auto BR = block_rows(cx.X.cols());
  const auto nb = (n_act + BR - 1) / BR;
  std::vector<std::ptrdiff_t> changed(static_cast<std::size_t>(nb), 0);
  cx.pool.for_each_dynamic(nb, [&](std::ptrdiff_t blk) {
    thread_local RowMatrixXd G;
    const auto j0 = blk * BR, n = std::min(BR, n_act - j0);
    if (G.rows() < n || G.cols() != K) G.resize(std::max<std::ptrdiff_t>(n, G.rows()), K);
    cx.cross(rows.data() + j0, 0, n, P, G.data(), K);
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      const auto i = rows[j0 + j];
      const double xs = cx.xsq(i);
      double best = kInf, second = kInf;
      int bk = 0;
      for (Eigen::Index k = 0; k < K; ++k) {
        const double d = xs + csq(k) - 2.0 * G(j, k);
        if (d < best) {
          second = best;
          best = d;
          bk = static_cast<int>(k);
        } else if (d < second) {
          second = d;
        }
      }
      if (b.label[i] != bk) ++changed[blk];
      b.label[i] = bk;
      b.upper(i) = std::sqrt(std::max(best, 0.0));
      b.lower(i) = K > 1 ? std::sqrt(std::max(second, 0.0)) : kInf;
    }
  });
  return std::accumulate(changed.begin(), changed.end(), std::ptrdiff_t{0});
}

/// Centres as the means of their rows (row-order sums, columns split into
/// blocks); empty clusters take the rows farthest from their centres. Returns
/// the number of clusters relocated; rows moved get bounds that force a recomputation.
int update_centres(const Centred& cx, const RowMatrixXd& C, Bounds& b, RowMatrixXd& Cn) {
  const auto N = cx.X.rows(), D = cx.X.cols();
  const auto K = C.rows();
  std::vector<std::ptrdiff_t> count(static_cast<std::size_t>(K), 0);
  for (Eigen::Index i = 0; i < N; ++i) ++count[b.label[i]];
  Cn.setZero(K, D);
  const std::ptrdiff_t T = cx.pool.num_threads();
  const std::ptrdiff_t l2 = std::max<std::ptrdiff_t>(8, (1 << 20) / (8 * std::max<std::ptrdiff_t>(K, 1)) / 8 * 8);
  const std::ptrdiff_t w = std::min(l2, std::max<std::ptrdiff_t>(8, ((D + T - 1) / T + 7) / 8 * 8));
  const auto nb = (D + w - 1) / w;
  cx.pool.for_each_dynamic(nb, [&](std::ptrdiff_t blk) {
    const auto d0 = blk * w, wc = std::min(w, D - d0);
    for (Eigen::Index i = 0; i < N; ++i) Cn.row(b.label[i]).segment(d0, wc) += cx.X.row(i).segment(d0, wc);
  });
  int relocated = 0;
  std::vector<int> empty;
  for (Eigen::Index k = 0; k < K; ++k)
    if (count[k] == 0) empty.push_back(static_cast<int>(k));
  if (!empty.empty()) {
    // Farthest rows from their (old) centres first, ties by row index.
    Eigen::VectorXd far(N);
    cx.pool.for_each_dynamic((N + 255) / 256, [&](std::ptrdiff_t c) {
      const auto e = std::min<std::ptrdiff_t>(N, (c + 1) * 256);
      for (auto i = c * 256; i < e; ++i) far(i) = (cx.X.row(i) - C.row(b.label[i])).squaredNorm();
    });
    std::vector<std::ptrdiff_t> order(static_cast<std::size_t>(N));
    std::iota(order.begin(), order.end(), std::ptrdiff_t{0});
    std::stable_sort(order.begin(), order.end(),
                     [&](std::ptrdiff_t a, std::ptrdiff_t c) { return far(a) > far(c); });
    std::size_t next = 0;
    for (int k : empty) {
      while (next < order.size() && count[b.label[order[next]]] <= 1) ++next;
      if (next == order.size()) break;
      const auto i = order[next++];
      const int old = b.label[i];
      Cn.row(old) -= cx.X.row(i);
      --count[old];
      Cn.row(k) = cx.X.row(i);
      count[k] = 1;
      b.label[i] = k;
      b.upper(i) = kInf;
      b.lower(i) = 0.0;  // its old bound was for the centres other than `old`
      ++relocated;
    }
  }
  for (Eigen::Index k = 0; k < K; ++k) {
    if (count[k] > 0)
      Cn.row(k) /= static_cast<double>(count[k]);
    else
      Cn.row(k) = C.row(k);
  }
  return relocated;
}

KMeansResult lloyd(const Centred& cx, RowMatrixXd C, int max_iter, double tol) {
  const auto N = cx.X.rows();
  const auto K = C.rows();
  KMeansResult res;
  Bounds b;
  b.label.assign(static_cast<std::size_t>(N), -1);
  b.upper.setConstant(N, kInf);
  b.lower.setZero(N);
  const double tol_abs = tol * mean_variance(cx);
  assign(cx, C, true, b);
  bool strict = false;
  RowMatrixXd Cn;
  Eigen::VectorXd shift(K);
  for (int it = 1; it <= max_iter; ++it) {
    res.n_iter = it;
    res.relocated += update_centres(cx, C, b, Cn);
    for (Eigen::Index k = 0; k < K; ++k) shift(k) = (Cn.row(k) - C.row(k)).norm();
    const double total = shift.squaredNorm();
    C.swap(Cn);
    // Bounds follow the centres: the assigned one moved by shift(a), any
    // other by at most the largest shift of the others.
    Eigen::Index k1 = 0;
    const double s1 = shift.maxCoeff(&k1);
    double s2 = 0.0;
    for (Eigen::Index k = 0; k < K; ++k)
      if (k != k1) s2 = std::max(s2, shift(k));
    for (Eigen::Index i = 0; i < N; ++i) {
      b.upper(i) += shift(b.label[i]);
      b.lower(i) -= b.label[i] == k1 ? s2 : s1;
    }
    const auto changed = assign(cx, C, false, b);
    if (changed == 0) {
      strict = true;
      break;
    }
    if (total <= tol_abs) break;
  }
  res.converged = strict || res.n_iter < max_iter;
  if (max_iter == 0) res.converged = true;
  // The labels are those of the final centres (the last assign() ran on C).
  res.labels = std::move(b.label);
  res.inertia = ordered_sum(N, cx.pool, [&](std::ptrdiff_t i) {
    return (cx.X.row(i) - C.row(res.labels[i])).squaredNorm();
  });
  res.centres = std::move(C);
  return res;
}

void check_kmeans(CRef<RowMatrixXd> X, int K) {
  ASSOCVAE_CHECK(X.rows() > 0 && X.cols() > 0, "X: is empty");
  ASSOCVAE_CHECK(K >= 1, "n_clusters: must be >= 1, got ", K);
  ASSOCVAE_CHECK(X.rows() >= K, "X: n_samples=", X.rows(), " must be >= n_clusters=", K);
  ASSOCVAE_CHECK(all_finite(X), "X: contains NaN or Inf");
}

std::vector<std::ptrdiff_t> seeds_impl(const Centred& cx, int K, std::uint64_t seed,
                                       int n_trials) {
  const auto N = cx.X.rows();
  const int L = n_trials > 0 ? n_trials : 2 + static_cast<int>(std::floor(std::log(static_cast<double>(K))));
  Rng rng(seed);
  std::vector<std::ptrdiff_t> seeds;
  seeds.reserve(static_cast<std::size_t>(K));
  seeds.push_back(static_cast<std::ptrdiff_t>(rng.below(static_cast<std::uint64_t>(N))));
  const auto BR = block_rows(cx.X.cols());
  const auto nb = (N + BR - 1) / BR;
  // Squared distances of all rows to the rows `cand` of X (N x L).
  RowMatrixXd dc;
  auto distances = [&](const std::vector<std::ptrdiff_t>& cand) {
    const auto Lc = static_cast<Eigen::Index>(cand.size());
    RowMatrixXd C(Lc, cx.X.cols());
    for (Eigen::Index j = 0; j < Lc; ++j) C.row(j) = cx.X.row(cand[j]);
    PackedBt P;
    Eigen::VectorXd csq;
    cx.pack(C, P, csq);
    dc.resize(N, Lc);
    cx.pool.for_each_dynamic(nb, [&](std::ptrdiff_t blk) {
      const auto r0 = blk * BR, n = std::min(BR, N - r0);
      cx.cross(nullptr, r0, n, P, dc.data() + r0 * Lc, Lc);
      for (auto i = r0; i < r0 + n; ++i)
        for (Eigen::Index j = 0; j < Lc; ++j)
          dc(i, j) = std::max(cx.xsq(i) + csq(j) - 2.0 * dc(i, j), 0.0);
    });
  };
  distances(seeds);
  Eigen::VectorXd closest = dc.col(0);
  std::vector<double> cum(static_cast<std::size_t>(N));
  std::vector<std::ptrdiff_t> cand(static_cast<std::size_t>(L));
  for (int k = 1; k < K; ++k) {
    // D^2 sampling by inverse CDF over the running sum (row order).
    double acc = 0.0;
    std::ptrdiff_t last_pos = -1;
    for (Eigen::Index i = 0; i < N; ++i) {
      acc += closest(i);
      cum[i] = acc;
      if (closest(i) > 0.0) last_pos = i;
    }
    for (int j = 0; j < L; ++j) {
      if (last_pos < 0) {  // every row sits on a seed: uniform
        cand[j] = static_cast<std::ptrdiff_t>(rng.below(static_cast<std::uint64_t>(N)));
        continue;
      }
      const double u = rng.uniform() * acc;
      auto it = std::upper_bound(cum.begin(), cum.end(), u);
      cand[j] = std::min<std::ptrdiff_t>(it - cum.begin(), last_pos);
    }
    distances(cand);
    // The candidate that leaves the least potential sum_i min(D_i^2, d_ij).
    int best = 0;
    double best_pot = kInf;
    for (int j = 0; j < L; ++j) {
      const double pot = ordered_sum(N, cx.pool, [&](std::ptrdiff_t i) {
        return std::min(closest(i), dc(i, j));
      });
      if (pot < best_pot) {
        best_pot = pot;
        best = j;
      }
    }
    closest = closest.cwiseMin(dc.col(best));
    seeds.push_back(cand[best]);
  }
  return seeds;
}

}  // namespace

std::vector<std::ptrdiff_t> kmeanspp_seeds(CRef<RowMatrixXd> X, int K, std::uint64_t seed,
                                           int threads, int n_trials) {
  check_kmeans(X, K);
  Centred cx(X, ThreadPool::shared(threads));
  return seeds_impl(cx, K, seed, n_trials);
}

KMeansResult kmeans_from(CRef<RowMatrixXd> X, const RowMatrixXd& centres, int max_iter,
                         double tol, int threads) {
  check_kmeans(X, static_cast<int>(centres.rows()));
  ASSOCVAE_CHECK(centres.cols() == X.cols(), "centres: expected ", X.cols(), " columns, got ",
                 centres.cols());
  ASSOCVAE_CHECK(all_finite(centres), "centres: contains NaN or Inf");
  ASSOCVAE_CHECK(max_iter >= 0, "max_iter: must be >= 0, got ", max_iter);
  ASSOCVAE_CHECK(tol >= 0.0, "tol: must be >= 0, got ", tol);
  Centred cx(X, ThreadPool::shared(threads));
  return lloyd(cx, centres, max_iter, tol);
}

KMeansResult kmeans(CRef<RowMatrixXd> X, int K, int max_iter, double tol, std::uint64_t seed,
                    int threads) {
  check_kmeans(X, K);
  ASSOCVAE_CHECK(max_iter >= 0, "max_iter: must be >= 0, got ", max_iter);
  ASSOCVAE_CHECK(tol >= 0.0, "tol: must be >= 0, got ", tol);
  Centred cx(X, ThreadPool::shared(threads));
  const auto seeds = seeds_impl(cx, K, seed, 0);
  RowMatrixXd C(K, X.cols());
  for (int k = 0; k < K; ++k) C.row(k) = X.row(seeds[k]);
  return lloyd(cx, std::move(C), max_iter, tol);
}

std::vector<int> kmeans_labels(CRef<RowMatrixXd> X, int K, int kmeans_iter, std::uint64_t seed,
                               int threads, double tol) {
  return kmeans(X, K, kmeans_iter, tol, seed, threads).labels;
}

void initial_resp(CRef<RowMatrixXd> X, int K, const FitOptions& opt, std::uint64_t seed,
                  RowMatrixXd& resp) {
  check_kmeans(X, K);
  const auto N = X.rows();
  if (opt.init == InitMethod::Random) {
    // sklearn: uniform [0, 1) responsibilities, each row normalised.
    Rng rng(seed);
    resp.resize(N, K);
    for (Eigen::Index i = 0; i < N; ++i) {
      for (int k = 0; k < K; ++k) resp(i, k) = rng.uniform();
      resp.row(i) /= resp.row(i).sum();
    }
    return;
  }
  std::vector<int> labels;
  if (opt.init == InitMethod::KMeans) {
    labels = kmeans(X, K, opt.kmeans_iter, opt.kmeans_tol, seed, opt.threads).labels;
  } else {
    Centred cx(X, ThreadPool::shared(opt.threads));
    std::vector<std::ptrdiff_t> idx;
    if (opt.init == InitMethod::KMeansPlusPlus) {
      idx = seeds_impl(cx, K, seed, 0);
    } else {  // RandomFromData: K distinct rows (partial Fisher-Yates)
      Rng rng(seed);
      std::vector<std::ptrdiff_t> perm(static_cast<std::size_t>(N));
      std::iota(perm.begin(), perm.end(), std::ptrdiff_t{0});
      for (int k = 0; k < K; ++k) {
        const auto j = k + static_cast<std::ptrdiff_t>(rng.below(static_cast<std::uint64_t>(N - k)));
        std::swap(perm[k], perm[j]);
      }
      idx.assign(perm.begin(), perm.begin() + K);
    }
    RowMatrixXd C(K, X.cols());
    for (int k = 0; k < K; ++k) C.row(k) = X.row(idx[k]);
    labels = lloyd(cx, std::move(C), 0, 0.0).labels;
  }
  resp.setZero(N, K);
  for (Eigen::Index i = 0; i < N; ++i) resp(i, labels[i]) = 1.0;
}

}  // namespace assocvae::gmm
