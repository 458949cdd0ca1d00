// k-means for the GMM initialisation: greedy k-means++ seeding (its
// distances in float, narrow_dots_f32) and Lloyd iterations on the abt()
// GEMM kernel, with Hamerly's bounds to skip rows whose label cannot change
// (see gmm.hpp).
//
// Determinism: a row's distances come from abt() or narrow_dots_f32() on
// that row alone (its result does not depend on the other rows of the
// block, nor on the thread),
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

/// Lloyd's running centre sums: S (K x D) and counts for the labels `label`.
struct Sums {
  RowMatrixXd S;
  std::vector<std::ptrdiff_t> count;
  std::vector<int> label;  ///< empty: not formed yet
};

/// Centres as the means of their rows; empty clusters take the rows farthest
/// from their centres. The sums are formed once (row-order sums, columns
/// split into blocks) and then follow the rows whose label changed (taken
/// out of the old sum and added to the new one, in row order, columns split
/// into blocks), instead of a pass over every row per iteration. Returns the
/// number of clusters relocated; rows moved get bounds that force a
/// recomputation.
int update_centres(const Centred& cx, const RowMatrixXd& C, Bounds& b, RowMatrixXd& Cn, Sums& s) {
  const auto N = cx.X.rows(), D = cx.X.cols();
  const auto K = C.rows();
  const std::ptrdiff_t T = cx.pool.num_threads();
  const std::ptrdiff_t l2 =
      std::max<std::ptrdiff_t>(8, (1 << 20) / (8 * std::max<std::ptrdiff_t>(K, 1)) / 8 * 8);
  const std::ptrdiff_t w = std::min(l2, std::max<std::ptrdiff_t>(8, ((D + T - 1) / T + 7) / 8 * 8));
  const auto nb = (D + w - 1) / w;
  if (s.label.empty()) {
    s.count.assign(static_cast<std::size_t>(K), 0);
    for (Eigen::Index i = 0; i < N; ++i) ++s.count[b.label[i]];
    s.S.setZero(K, D);
    cx.pool.for_each_dynamic(nb, [&](std::ptrdiff_t blk) {
      const auto d0 = blk * w, wc = std::min(w, D - d0);
      for (Eigen::Index i = 0; i < N; ++i)
        s.S.row(b.label[i]).segment(d0, wc) += cx.X.row(i).segment(d0, wc);
    });
    s.label = b.label;
  } else {
    std::vector<std::ptrdiff_t> moved;
    for (Eigen::Index i = 0; i < N; ++i)
      if (b.label[i] != s.label[i]) moved.push_back(i);
    cx.pool.for_each_dynamic(nb, [&](std::ptrdiff_t blk) {
      const auto d0 = blk * w, wc = std::min(w, D - d0);
      for (auto i : moved) {
        s.S.row(s.label[i]).segment(d0, wc) -= cx.X.row(i).segment(d0, wc);
        s.S.row(b.label[i]).segment(d0, wc) += cx.X.row(i).segment(d0, wc);
      }
    });
    for (auto i : moved) {
      --s.count[s.label[i]];
      ++s.count[b.label[i]];
      s.label[i] = b.label[i];
    }
  }
  auto& count = s.count;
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
      s.S.row(old) -= cx.X.row(i);
      --count[old];
      s.S.row(k) = cx.X.row(i);
      count[k] = 1;
      b.label[i] = k;
      s.label[i] = k;
      b.upper(i) = kInf;
      b.lower(i) = 0.0;  // its old bound was for the centres other than `old`
      ++relocated;
    }
  }
  Cn.resize(K, D);
  for (Eigen::Index k = 0; k < K; ++k) {
    if (count[k] > 0)
      Cn.row(k) = s.S.row(k) / static_cast<double>(count[k]);
    else
      Cn.row(k) = C.row(k);
  }
  return relocated;
}

/// Lloyd from centres C (the first assignment computes every row).
KMeansResult lloyd(const Centred& cx, RowMatrixXd C, int max_iter, double tol) {
  const auto N = cx.X.rows();
  const auto K = C.rows();
  KMeansResult res;
  Bounds b;
  b.label.assign(static_cast<std::size_t>(N), -1);
  b.upper.setConstant(N, kInf);
  b.lower.setZero(N);
  assign(cx, C, true, b);
  const double tol_abs = tol * mean_variance(cx);
  bool strict = false;
  RowMatrixXd Cn;
  Sums sums;
  Eigen::VectorXd shift(K);
  for (int it = 1; it <= max_iter; ++it) {
    res.n_iter = it;
    res.relocated += update_centres(cx, C, b, Cn, sums);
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

/// 2-means split of the rows `rows` (mean mu): the halves' centres, which
/// rows go to the second (side), and the drop in the sum of squared distances.
struct Split {
  double gain = 0.0;
  Eigen::RowVectorXd c0, c1;
  std::vector<char> side;
};

Split split2(const Centred& cx, const std::vector<std::ptrdiff_t>& rows,
             const Eigen::RowVectorXd& mu) {
  Split sp;
  const auto n = static_cast<std::ptrdiff_t>(rows.size());
  if (n < 2) return sp;
  const auto& X = cx.X;
  // Deterministic start: the row farthest from the mean, then the row
  // farthest from it.
  auto farthest = [&](const Eigen::RowVectorXd& from) {
    std::ptrdiff_t f = 0;
    double fd = -1.0;
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      const double d = (X.row(rows[j]) - from).squaredNorm();
      if (d > fd) {
        fd = d;
        f = j;
      }
    }
    return f;
  };
  double sse = 0.0;
  for (auto i : rows) sse += (X.row(i) - mu).squaredNorm();
  Eigen::RowVectorXd c0 = X.row(rows[farthest(mu)]);
  Eigen::RowVectorXd c1 = X.row(rows[farthest(c0)]);
  std::vector<char> side(static_cast<std::size_t>(n), 0);
  double split_sse = sse;
  for (int it = 0; it < 30; ++it) {
    bool changed = it == 0;
    Eigen::RowVectorXd s0 = Eigen::RowVectorXd::Zero(X.cols()), s1 = s0;
    std::ptrdiff_t n1 = 0;
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      const char v = (X.row(rows[j]) - c1).squaredNorm() < (X.row(rows[j]) - c0).squaredNorm();
      changed |= v != side[j];
      side[j] = v;
      if (v) {
        s1 += X.row(rows[j]);
        ++n1;
      } else {
        s0 += X.row(rows[j]);
      }
    }
    if (n1 == 0 || n1 == n) return sp;
    c0 = s0 / static_cast<double>(n - n1);
    c1 = s1 / static_cast<double>(n1);
    if (!changed) break;
  }
  split_sse = 0.0;
  for (std::ptrdiff_t j = 0; j < n; ++j)
    split_sse += (X.row(rows[j]) - (side[j] ? c1 : c0)).squaredNorm();
  sp.gain = sse - split_sse;
  sp.c0 = std::move(c0);
  sp.c1 = std::move(c1);
  sp.side = std::move(side);
  return sp;
}

/// Split-and-merge moves on a Lloyd fixed point (C, labels): while the best
/// 2-means split of one cluster lowers the sum of squared distances by more
/// than merging the cheapest pair of two others raises it (by
/// n_a n_b / (n_a + n_b) |c_a - c_b|^2), merge that pair and split that
/// cluster, at most max_moves times. Every move lowers the k-means cost,
/// which Lloyd's iterations from the result lower further. It repairs what
/// Lloyd cannot: two centres in one cluster and one centre over two. Returns
/// the number of moves.
int split_merge(const Centred& cx, RowMatrixXd& C, std::vector<int>& labels, int max_moves) {
  const auto N = cx.X.rows();
  const int K = static_cast<int>(C.rows());
  if (K < 3 || max_moves <= 0) return 0;
  std::vector<std::vector<std::ptrdiff_t>> members(static_cast<std::size_t>(K));
  for (Eigen::Index i = 0; i < N; ++i) members[labels[i]].push_back(i);
  std::vector<Split> sp(static_cast<std::size_t>(K));
  auto resplit = [&](std::ptrdiff_t k) { sp[k] = split2(cx, members[k], C.row(k)); };
  cx.pool.for_each_dynamic(K, resplit);
  // Merge costs from the pairwise squared centre distances.
  RowMatrixXd d2(K, K);
  auto dist_row = [&](std::ptrdiff_t a) {
    for (int c = 0; c < K; ++c) d2(a, c) = d2(c, a) = (C.row(a) - C.row(c)).squaredNorm();
  };
  cx.pool.for_each_dynamic(K, [&](std::ptrdiff_t a) {
    for (int c = 0; c < K; ++c) d2(a, c) = (C.row(a) - C.row(c)).squaredNorm();
  });
  int moves = 0;
  while (moves < max_moves) {
    int c = -1;
    for (int k = 0; k < K; ++k)
      if (sp[k].gain > 0.0 && (c < 0 || sp[k].gain > sp[c].gain)) c = k;
    if (c < 0) break;
    int ma = -1, mb = -1;
    double cost = kInf;
    for (int a = 0; a < K; ++a) {
      if (a == c || members[a].empty()) continue;
      const double na = static_cast<double>(members[a].size());
      for (int b2 = a + 1; b2 < K; ++b2) {
        if (b2 == c || members[b2].empty()) continue;
        const double nb = static_cast<double>(members[b2].size());
        const double m = na * nb / (na + nb) * d2(a, b2);
        if (m < cost) {
          cost = m;
          ma = a;
          mb = b2;
        }
      }
    }
    if (ma < 0 || !(sp[c].gain > cost * (1.0 + 1e-9))) break;
    // Merge mb into ma (rows in row order), then split c into c and mb.
    const double na = static_cast<double>(members[ma].size());
    const double nb = static_cast<double>(members[mb].size());
    C.row(ma) = (na * C.row(ma) + nb * C.row(mb)) / (na + nb);
    std::vector<std::ptrdiff_t> merged;
    std::merge(members[ma].begin(), members[ma].end(), members[mb].begin(), members[mb].end(),
               std::back_inserter(merged));
    members[ma] = std::move(merged);
    for (auto i : members[ma]) labels[i] = ma;
    Split s = std::move(sp[c]);
    std::vector<std::ptrdiff_t> keep, move;
    for (std::size_t j = 0; j < members[c].size(); ++j)
      (s.side[j] ? move : keep).push_back(members[c][j]);
    members[c] = std::move(keep);
    members[mb] = std::move(move);
    for (auto i : members[mb]) labels[i] = mb;
    C.row(c) = s.c0;
    C.row(mb) = s.c1;
    for (int k : {ma, mb, c}) {
      resplit(k);
      dist_row(k);
    }
    ++moves;
  }
  return moves;
}

void check_kmeans(CRef<RowMatrixXd> X, int K) {
  ASSOCVAE_CHECK(X.rows() > 0 && X.cols() > 0, "X: is empty");
  ASSOCVAE_CHECK(K >= 1, "n_clusters: must be >= 1, got ", K);
  ASSOCVAE_CHECK(X.rows() >= K, "X: n_samples=", X.rows(), " must be >= n_clusters=", K);
  ASSOCVAE_CHECK(all_finite(X), "X: contains NaN or Inf");
}

/// Greedy k-means++ with triangle-inequality pruning: row i, whose nearest
/// seed s_i lies at sqrt(D_i^2), cannot get closer to a candidate c with
/// |s_i - c| >= 2 sqrt(D_i^2) (then |x_i - c| >= |s_i - c| - |x_i - s_i| >=
/// |x_i - s_i|), so only the other rows get their distances computed. The
/// distances to the few candidates of a step come from a float copy of the
/// centred rows (narrow_dots_f32: half the memory traffic of doubles, the
/// seeding's cost, and about 1e-6 relative error, which only steers the
/// sampling); the pruning allows for that error. Every row's nearest seed
/// goes to `labels` when given.
std::vector<std::ptrdiff_t> seeds_impl(const Centred& cx, int K, std::uint64_t seed, int n_trials,
                                       std::vector<int>* labels = nullptr) {
  const auto N = cx.X.rows(), D = cx.X.cols();
  const int L =
      n_trials > 0 ? n_trials : 2 + static_cast<int>(std::floor(std::log(static_cast<double>(K))));
  Rng rng(seed);
  std::vector<std::ptrdiff_t> seeds;
  seeds.reserve(static_cast<std::size_t>(K));
  seeds.push_back(static_cast<std::ptrdiff_t>(rng.below(static_cast<std::uint64_t>(N))));
  const auto BR = block_rows(D);
  // The centred rows in float, and a pointer to each.
  RowMatrixXf Xf(N, D);
  std::vector<const float*> ptr(static_cast<std::size_t>(N));
  cx.pool.for_each_dynamic((N + 255) / 256, [&](std::ptrdiff_t c) {
    const auto e = std::min<std::ptrdiff_t>(N, (c + 1) * 256);
    for (auto i = c * 256; i < e; ++i) {
      Xf.row(i) = (cx.X.row(i) - cx.m).cast<float>();
      ptr[i] = Xf.row(i).data();
    }
  });
  std::vector<int> label(static_cast<std::size_t>(N), 0);
  Eigen::VectorXd near2(N);  // D_i^2, squared distance to the nearest seed
  RowMatrixXd dc;            // rows x L squared distances of the computed rows
  std::vector<const float*> sel;
  std::vector<float> bt;
  // Squared distances of the rows `rows` (nullptr: all) to the rows `cand` of X.
  auto distances = [&](const std::vector<std::ptrdiff_t>& cand, const std::ptrdiff_t* rows,
                       std::ptrdiff_t n_rows) {
    const int Lc = static_cast<int>(cand.size());
    bt.assign(static_cast<std::size_t>(D) * 8, 0.0f);
    Eigen::VectorXd csq(Lc);
    for (int j = 0; j < Lc; ++j) {
      double s2 = 0.0;
      for (Eigen::Index p = 0; p < D; ++p) {
        const float v = Xf(cand[j], p);
        bt[static_cast<std::size_t>(p) * 8 + j] = v;
        s2 += static_cast<double>(v) * v;
      }
      csq(j) = s2;
    }
    dc.resize(n_rows, Lc);
    sel.resize(static_cast<std::size_t>(n_rows));
    for (std::ptrdiff_t r = 0; r < n_rows; ++r) sel[r] = ptr[rows ? rows[r] : r];
    const auto nb = (n_rows + BR - 1) / BR;
    cx.pool.for_each_dynamic(nb, [&](std::ptrdiff_t blk) {
      const auto r0 = blk * BR, n = std::min(BR, n_rows - r0);
      narrow_dots_f32(sel.data() + r0, n, bt.data(), D, Lc, dc.data() + r0 * Lc, Lc);
      for (auto r = r0; r < r0 + n; ++r) {
        const double xs = cx.xsq(rows ? rows[r] : r);
        for (int j = 0; j < Lc; ++j) dc(r, j) = std::max(xs + csq(j) - 2.0 * dc(r, j), 0.0);
      }
    });
  };
  distances(seeds, nullptr, N);
  near2 = dc.col(0);
  std::vector<double> cum(static_cast<std::size_t>(N));
  std::vector<std::ptrdiff_t> cand(static_cast<std::size_t>(L));
  std::vector<std::ptrdiff_t> slot(static_cast<std::size_t>(N));  // row -> computed row, or -1
  RowMatrixXd sc;  // seeds x L distances (not squared) from the seeds to the candidates
  const auto nc = (N + kSumChunk - 1) / kSumChunk;
  std::vector<std::vector<std::ptrdiff_t>> act(static_cast<std::size_t>(nc));
  std::vector<std::ptrdiff_t> rows;
  for (int k = 1; k < K; ++k) {
    // D^2 sampling by inverse CDF over the running sum (row order).
    double acc = 0.0;
    std::ptrdiff_t last_pos = -1;
    for (Eigen::Index i = 0; i < N; ++i) {
      acc += near2(i);
      cum[i] = acc;
      if (near2(i) > 0.0) last_pos = i;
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
    sc.resize(k, L);
    cx.pool.for_each_dynamic(k, [&](std::ptrdiff_t s) {
      for (int j = 0; j < L; ++j) sc(s, j) = (cx.X.row(seeds[s]) - cx.X.row(cand[j])).norm();
    });
    // Rows some candidate may come closer to than their nearest seed (the
    // slack covers the float distances' error).
    cx.pool.for_each_dynamic(nc, [&](std::ptrdiff_t c) {
      auto& a = act[c];
      a.clear();
      const auto e = std::min(N, (c + 1) * kSumChunk);
      for (auto i = c * kSumChunk; i < e; ++i) {
        const double r = std::sqrt(near2(i));
        const double slack = 1e-3 * std::sqrt(cx.xsq(i)) + 1e-300;
        bool need = false;
        for (int j = 0; j < L && !need; ++j) need = sc(label[i], j) < 2.0 * r + slack;
        if (need) a.push_back(i);
      }
    });
    rows.clear();
    for (auto& a : act) rows.insert(rows.end(), a.begin(), a.end());
    const auto n_rows = static_cast<std::ptrdiff_t>(rows.size());
    std::fill(slot.begin(), slot.end(), -1);
    for (std::ptrdiff_t r = 0; r < n_rows; ++r) slot[rows[r]] = r;
    distances(cand, rows.data(), n_rows);
    // The candidate that leaves the least potential sum_i min(D_i^2, d_ij).
    int best = 0;
    double best_pot = kInf;
    for (int j = 0; j < L; ++j) {
      const double pot = ordered_sum(N, cx.pool, [&](std::ptrdiff_t i) {
        const auto r = slot[i];
        return r < 0 ? near2(i) : std::min(near2(i), dc(r, j));
      });
      if (pot < best_pot) {
        best_pot = pot;
        best = j;
      }
    }
    for (std::ptrdiff_t r = 0; r < n_rows; ++r) {
      const auto i = rows[r];
      if (dc(r, best) < near2(i)) {
        near2(i) = dc(r, best);
        label[i] = k;
      }
    }
    seeds.push_back(cand[best]);
  }
  if (labels) *labels = std::move(label);
  return seeds;
}

}  // namespace

std::vector<std::ptrdiff_t> kmeanspp_seeds(CRef<RowMatrixXd> X, int K, std::uint64_t seed,
                                           int threads, int n_trials) {
  check_kmeans(X, K);
  Centred cx(X, ThreadPool::shared(threads));
  return seeds_impl(cx, K, seed, n_trials);
}

KMeansResult kmeans_from(CRef<RowMatrixXd> X, const RowMatrixXd& centres, int max_iter, double tol,
                         int threads) {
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
                    int threads, bool refine) {
  check_kmeans(X, K);
  ASSOCVAE_CHECK(max_iter >= 0, "max_iter: must be >= 0, got ", max_iter);
  ASSOCVAE_CHECK(tol >= 0.0, "tol: must be >= 0, got ", tol);
  Centred cx(X, ThreadPool::shared(threads));
  const auto seeds = seeds_impl(cx, K, seed, 0);
  RowMatrixXd C(K, X.cols());
  for (int k = 0; k < K; ++k) C.row(k) = X.row(seeds[k]);
  KMeansResult res = lloyd(cx, std::move(C), max_iter, tol);
  // Split-and-merge rounds, each followed by Lloyd, while they improve.
  const int cap = std::max(1, (K + 9) / 10);
  for (int round = 0; refine && max_iter > 0 && round < 3; ++round) {
    const int moves = split_merge(cx, res.centres, res.labels, cap);
    if (moves == 0) break;
    KMeansResult next = lloyd(cx, res.centres, max_iter, tol);
    next.moves = res.moves + moves;
    next.n_iter += res.n_iter;
    next.relocated += res.relocated;
    res = std::move(next);
  }
  return res;
}

std::vector<int> kmeans_labels(CRef<RowMatrixXd> X, int K, int kmeans_iter, std::uint64_t seed,
                               int threads, double tol, bool refine) {
  return kmeans(X, K, kmeans_iter, tol, seed, threads, refine).labels;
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
    labels =
        kmeans(X, K, opt.kmeans_iter, opt.kmeans_tol, seed, opt.threads, opt.kmeans_refine).labels;
  } else {
    Centred cx(X, ThreadPool::shared(opt.threads));
    std::vector<std::ptrdiff_t> idx;
    if (opt.init == InitMethod::KMeansPlusPlus) {
      idx = seeds_impl(cx, K, seed, 0, &labels);  // every row's nearest seed
    } else {  // RandomFromData: K distinct rows (partial Fisher-Yates)
      Rng rng(seed);
      std::vector<std::ptrdiff_t> perm(static_cast<std::size_t>(N));
      std::iota(perm.begin(), perm.end(), std::ptrdiff_t{0});
      for (int k = 0; k < K; ++k) {
        const auto j =
            k + static_cast<std::ptrdiff_t>(rng.below(static_cast<std::uint64_t>(N - k)));
        std::swap(perm[k], perm[j]);
      }
      idx.assign(perm.begin(), perm.begin() + K);
    }
    if (labels.empty()) {
      RowMatrixXd C(K, X.cols());
      for (int k = 0; k < K; ++k) C.row(k) = X.row(idx[k]);
      labels = lloyd(cx, std::move(C), 0, 0.0).labels;
    }
  }
  resp.setZero(N, K);
  for (Eigen::Index i = 0; i < N; ++i) resp(i, labels[i]) = 1.0;
}

}  // namespace assocvae::gmm
