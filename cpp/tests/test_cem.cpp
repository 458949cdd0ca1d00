#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "cem/cem.hpp"
#include "cem/completion.hpp"
#include "common/error.hpp"
#include "harness.hpp"

using namespace assocvae;
using namespace assocvae::cem;

namespace {

// f(z) = (z - c)^T A (z - c) with A diagonal and positive.
struct Quadratic : BatchCost {
  VectorXd c, a;
  long calls = 0;
  int dim() const override { return static_cast<int>(c.size()); }
  void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) override {
    ++calls;
    for (Eigen::Index i = 0; i < z.rows(); ++i)
      costs[i] = ((z.row(i).transpose() - c).array().square() * a.array()).sum();
  }
};

// Rosenbrock in 2-D: minimum 0 at (1, 1).
struct Rosenbrock : BatchCost {
  int dim() const override { return 2; }
  void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) override {
    for (Eigen::Index i = 0; i < z.rows(); ++i) {
      const double x = z(i, 0), y = z(i, 1);
      costs[i] = (1 - x) * (1 - x) + 100 * (y - x * x) * (y - x * x);
    }
  }
};

// Rotated, ill-conditioned quadratic: the full covariance should help.
struct Rotated : BatchCost {
  int dim() const override { return 2; }
  void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) override {
    for (Eigen::Index i = 0; i < z.rows(); ++i) {
      const double u = (z(i, 0) + z(i, 1)) / std::sqrt(2.0) - 1.0;
      const double v = (z(i, 0) - z(i, 1)) / std::sqrt(2.0);
      costs[i] = u * u + 400.0 * v * v;
    }
  }
};

struct NanCost : BatchCost {
  int dim() const override { return 1; }
  void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) override {
    for (Eigen::Index i = 0; i < z.rows(); ++i) costs[i] = std::nan("");
  }
};

// A linear-sigmoid decoder x = sigmoid(W z + b), used as a known generative map.
struct SigmoidDecoder : BatchDecoder {
  RowMatrixXf W;  // (n, d)
  VectorXf b;
  long decoded_rows = 0;  // rows decode() has been asked for
  int latent_dim() const override { return static_cast<int>(W.cols()); }
  int output_dim() const override { return static_cast<int>(W.rows()); }
  void decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override {
    decoded_rows += z.rows();
    for (Eigen::Index i = 0; i < z.rows(); ++i) {
      VectorXf a = W * z.row(i).transpose() + b;
      x.row(i) = (1.0f / (1.0f + (-a.array()).exp())).matrix().transpose();
    }
  }
};

SigmoidDecoder make_decoder(int n, int d, std::uint64_t seed) {
  Rng r(seed);
  SigmoidDecoder dec;
  dec.W.resize(n, d);
  dec.b.resize(n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) dec.W(i, j) = static_cast<float>(2.0 * r.normal());
    dec.b[i] = static_cast<float>(0.5 * r.normal());
  }
  return dec;
}

}  // namespace

ASSOCVAE_TEST(cem_quadratic_converges_elite_and_exponential) {
  for (auto w : {Weighting::Elite, Weighting::Exponential}) {
    for (auto cv : {CovarianceKind::Diagonal, CovarianceKind::Full}) {
      Quadratic q;
      q.c = VectorXd::LinSpaced(4, -1.0, 2.0);
      q.a = VectorXd::LinSpaced(4, 1.0, 4.0);
      Options o;
      o.samples = 40;
      o.iterations = 80;
      o.elite = 8;
      o.weighting = w;
      o.covariance = cv;
      o.smoothing = 0.7;  // plain elite refits collapse early in 4-D
      o.variance_floor = 1e-12;
      o.seed = 3;
      Optimizer opt(4, o);
      Result r = opt.minimize(q, VectorXd::Zero(4), VectorXd::Constant(4, 2.0));
      CHECK((r.best - q.c).cwiseAbs().maxCoeff() < 1e-3);
      CHECK(r.best_cost < 1e-5);
      CHECK(r.iterations_run == 80);
      CHECK(r.evaluations == 2 + 80 * 40);
      CHECK(q.calls == 82);
      // Best-so-far is monotone.
      for (int t = 1; t < r.iterations_run; ++t)
        CHECK(r.history.best_cost[t] <= r.history.best_cost[t - 1]);
    }
  }
}

ASSOCVAE_TEST(cem_rosenbrock_2d) {
  Rosenbrock f;
  Options o;
  o.samples = 50;
  o.iterations = 300;
  o.elite = 10;
  o.covariance = CovarianceKind::Full;
  // The floor keeps the search moving along the curved valley.
  o.variance_floor = 1e-3;
  o.seed = 11;
  Optimizer opt(2, o);
  Result r = opt.minimize(f, VectorXd::Constant(2, -1.0), VectorXd::Constant(2, 1.0));
  CHECK(r.best_cost < 1e-3);
  CHECK(std::abs(r.best[0] - 1.0) < 5e-2);
  CHECK(std::abs(r.best[1] - 1.0) < 1e-1);
  CHECK(r.start_cost > 100 * r.best_cost);
}

ASSOCVAE_TEST(cem_full_covariance_beats_diagonal_on_rotated_valley) {
  double cost[2];
  int k = 0;
  for (auto cv : {CovarianceKind::Diagonal, CovarianceKind::Full}) {
    Rotated f;
    Options o;
    o.samples = 20;
    o.iterations = 25;
    o.elite = 5;
    o.covariance = cv;
    o.variance_floor = 1e-14;
    double total = 0;
    for (int s = 0; s < 10; ++s) {
      o.seed = s;
      Optimizer opt(2, o);
      total += opt.minimize(f, VectorXd::Constant(2, -2.0), VectorXd::Constant(2, 1.0)).best_cost;
    }
    cost[k++] = total;
  }
  CHECK(cost[1] < cost[0]);
}

ASSOCVAE_TEST(cem_is_deterministic_for_a_seed) {
  Quadratic q;
  q.c = VectorXd::Constant(3, 0.5);
  q.a = VectorXd::Ones(3);
  Options o;
  o.seed = 42;
  Optimizer a(3, o), b(3, o);
  Result ra = a.minimize(q, VectorXd::Zero(3), VectorXd::Ones(3));
  Result rb = b.minimize(q, VectorXd::Zero(3), VectorXd::Ones(3));
  Result rc = a.minimize(q, VectorXd::Zero(3), VectorXd::Ones(3));  // reused instance
  CHECK(ra.best == rb.best && ra.best == rc.best);
  CHECK(ra.history.mean == rb.history.mean);
  o.seed = 43;
  Optimizer c(3, o);
  CHECK(c.minimize(q, VectorXd::Zero(3), VectorXd::Ones(3)).best != ra.best);
}

ASSOCVAE_TEST(cem_convergence_tests_stop_early) {
  Quadratic q;
  q.c = VectorXd::Zero(2);
  q.a = VectorXd::Ones(2);
  Options o;
  o.iterations = 500;
  o.std_tolerance = 1e-3;
  o.variance_floor = 0;
  Optimizer opt(2, o);
  Result r = opt.minimize(q, VectorXd::Ones(2), VectorXd::Ones(2));
  CHECK(r.converged);
  CHECK(r.iterations_run < 500);
  CHECK(r.history.max_std[r.iterations_run - 1] < 1e-3);
  // With a floor above the tolerance the std test can never fire; patience does.
  o.variance_floor = 1e-2;
  o.patience = 5;
  o.cost_tolerance = 1e-3;
  Optimizer opt2(2, o);
  Result r2 = opt2.minimize(q, VectorXd::Ones(2), VectorXd::Ones(2));
  CHECK(r2.converged);
  CHECK(r2.iterations_run < 500);
  CHECK(r2.history.mean.rows() == r2.iterations_run);
}

ASSOCVAE_TEST(cem_variance_floor_holds) {
  Quadratic q;
  q.c = VectorXd::Zero(3);
  q.a = VectorXd::Ones(3);
  for (auto cv : {CovarianceKind::Diagonal, CovarianceKind::Full}) {
    Options o;
    o.iterations = 60;
    o.variance_floor = 0.01;
    o.covariance = cv;
    Optimizer opt(3, o);
    Result r = opt.minimize(q, VectorXd::Ones(3), VectorXd::Ones(3));
    Eigen::SelfAdjointEigenSolver<MatrixXd> es(r.covariance);
    CHECK(es.eigenvalues().minCoeff() >= 0.01 - 1e-12);
  }
}

ASSOCVAE_TEST(cem_rejects_bad_settings) {
  Options o;
  o.samples = 1;
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  o = Options();
  o.elite = -1;
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  o.elite = 0;  // automatic: samples / 4, at least 2
  CHECK(o.elite_count() == 5);
  o.samples = 4;
  CHECK(o.elite_count() == 2);
  o.samples = 20;
  o.elite = 21;
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  o = Options();
  o.smoothing = 0;
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  o = Options();
  o.temperature = -1;
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  CHECK(parse_weighting(to_string(Weighting::Exponential)) == Weighting::Exponential);
  CHECK(parse_covariance(to_string(CovarianceKind::Full)) == CovarianceKind::Full);
  CHECK(parse_snapshot(to_string(Snapshot::Best)) == Snapshot::Best);
  CHECK(parse_distance(to_string(Distance::MeanSquared)) == Distance::MeanSquared);
  CHECK_THROWS(parse_weighting("softmax"), InvalidArgument);
  CHECK_THROWS(parse_snapshot("worst"), InvalidArgument);
  CompletionOptions co;
  co.eta = 0;
  CHECK_THROWS(co.validate(), InvalidArgument);
  o = Options();
  o.variance_floor = std::nan("");
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  o = Options();
  o.iterations = 0;
  CHECK_THROWS(Optimizer(2, o), InvalidArgument);
  CHECK_THROWS(Optimizer(0, Options()), InvalidArgument);

  Quadratic q;
  q.c = VectorXd::Zero(2);
  q.a = VectorXd::Ones(2);
  Optimizer opt(2, Options());
  CHECK_THROWS(opt.minimize(q, VectorXd::Zero(3), VectorXd::Ones(2)), InvalidArgument);
  CHECK_THROWS(opt.minimize(q, VectorXd::Zero(2), VectorXd::Zero(2)), InvalidArgument);
  VectorXd bad = VectorXd::Zero(2);
  bad[0] = std::nan("");
  CHECK_THROWS(opt.minimize(q, bad, VectorXd::Ones(2)), InvalidArgument);
  RowMatrixXd notpd(2, 2);
  notpd << 1, 2, 2, 1;
  CHECK_THROWS(opt.minimize_full(q, VectorXd::Zero(2), notpd), InvalidArgument);
  Quadratic q3;
  q3.c = VectorXd::Zero(3);
  q3.a = VectorXd::Ones(3);
  CHECK_THROWS(opt.minimize(q3, VectorXd::Zero(2), VectorXd::Ones(2)), InvalidArgument);
  NanCost nc;
  Optimizer opt1(1, Options());
  CHECK_THROWS(opt1.minimize(nc, VectorXd::Zero(1), VectorXd::Ones(1)), Error);
}

ASSOCVAE_TEST(cem_completion_cost_matches_formula) {
  SigmoidDecoder dec = make_decoder(30, 3, 5);
  VectorXf obs = VectorXf::LinSpaced(30, 0.0f, 1.0f);
  VectorXf mask = VectorXf::Ones(30);
  mask.segment(5, 10).setZero();
  RowMatrixXd z(2, 3);
  z << 0.1, -0.4, 0.7, 1.0, 0.0, -2.0;
  for (auto dist : {Distance::Euclidean, Distance::Squared, Distance::MeanSquared}) {
    CompletionCost c(dec, obs, mask, 3.0, dist, 4);
    VectorXd costs(2);
    c.evaluate(z, costs);
    RowMatrixXf x(2, 30);
    dec.decode(z.cast<float>(), x);
    for (int i = 0; i < 2; ++i) {
      double s = 0;
      for (int j = 0; j < 30; ++j)
        if (mask[j] == 1) s += std::pow(double(x(i, j)) - obs[j], 2);
      double D = dist == Distance::Euclidean ? std::sqrt(s)
                 : dist == Distance::Squared ? s
                                             : s / 20;
      CHECK_NEAR(costs[i], 0.5 * z.row(i).squaredNorm() + 3.0 * D, 1e-9);
    }
  }
}

ASSOCVAE_TEST(cem_completion_recovers_hidden_part_of_decoder_output) {
  // Observe a decoded image with a third of it hidden: the search should find
  // a latent whose decoded image matches the hidden part too.
  const int n = 60, d = 3;
  SigmoidDecoder dec = make_decoder(n, d, 9);
  VectorXf ztrue(d);
  ztrue << 0.6f, -0.3f, 0.4f;
  RowMatrixXf x(1, n);
  dec.decode(ztrue.transpose(), x);
  VectorXf obs = x.row(0).transpose();
  VectorXf mask = VectorXf::Ones(n);
  mask.segment(20, 20).setZero();
  VectorXf occluded = obs.cwiseProduct(mask);
  CompletionOptions o;
  o.eta = 200.0;
  o.distance = Distance::Squared;
  o.cem.iterations = 40;
  o.cem.seed = 1;
  VectorXf start = VectorXf::Zero(d);
  CompletionResult r = complete(dec, start, occluded, mask, o);
  CHECK((r.best_latent - ztrue).cwiseAbs().maxCoeff() < 0.05);
  const float hidden_err = (r.recovered - obs).segment(20, 20).cwiseAbs().maxCoeff();
  const float start_err = (occluded - obs).segment(20, 20).cwiseAbs().maxCoeff();
  CHECK(hidden_err < 0.05f);
  CHECK(hidden_err < start_err);
  // Visible entries are kept exactly.
  for (int j = 0; j < n; ++j)
    if (mask[j] == 1) CHECK(r.recovered[j] == occluded[j]);
  CHECK(r.iteration_images.rows() == 40 && r.iteration_images.cols() == n);
  CHECK(r.best_cost <= r.start_cost);
  CHECK_NEAR(r.best_cost, r.prior_term + o.eta * r.data_term, 1e-6 * (1 + r.best_cost));
  // The snapshot of the last iteration is the decoded proposal mean.
  RowMatrixXf last(1, n);
  dec.decode(r.iteration_latents.bottomRows(1), last);
  CHECK((last - r.iteration_images.bottomRows(1)).cwiseAbs().maxCoeff() == 0.0f);
}

ASSOCVAE_TEST(cem_completion_terms_of_the_cheapest_latent_are_kept) {
  // terms() of the cheapest latent evaluate() has seen decodes nothing and
  // returns what a fresh decode of it gives, to the bit; any other latent is
  // decoded afresh. A cheaper latent seen later takes the kept one's place.
  const int n = 40, d = 3;
  SigmoidDecoder dec = make_decoder(n, d, 4);
  VectorXf obs = VectorXf::LinSpaced(n, 0.1f, 0.9f), mask = VectorXf::Ones(n);
  mask.segment(5, 10).setZero();
  RowMatrixXd z(6, d);
  z << 0.3, -0.2, 0.5, 2.0, 1.0, -1.5, 0.0, 0.1, 0.0, -0.4, 0.2, 0.9, 3.0, 3.0, 3.0, 0.1, 0.1, -0.2;
  auto fresh_terms = [&](const VectorXd& zi) {
    CompletionCost fresh(dec, obs, mask, 30.0, Distance::Euclidean, 6);
    return fresh.terms(zi);
  };
  CompletionCost all(dec, obs, mask, 30.0, Distance::Euclidean, 6);
  VectorXd c(6);
  all.evaluate(z, c);
  std::vector<Eigen::Index> by_cost(6);
  for (Eigen::Index i = 0; i < 6; ++i) by_cost[i] = i;
  std::sort(by_cost.begin(), by_cost.end(), [&](auto a, auto b) { return c[a] > c[b]; });
  CHECK(c[by_cost.front()] > c[by_cost.back()]);
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    const VectorXd zi = z.row(i).transpose();
    const auto want = fresh_terms(zi);
    const long before = dec.decoded_rows;
    const auto got = all.terms(zi);
    CHECK(dec.decoded_rows == before + (i == by_cost.back() ? 0 : 1));
    CHECK(got.first == want.first);
    CHECK(got.second == want.second);
    CHECK_NEAR(c[i], want.first + 30.0 * want.second, 1e-9 * (1 + c[i]));
  }
  // One row at a time, dearest first: each is the cheapest so far when it comes.
  CompletionCost one_by_one(dec, obs, mask, 30.0, Distance::Euclidean, 6);
  VectorXd ci(1);
  for (std::size_t r = 0; r < by_cost.size(); ++r) {
    one_by_one.evaluate(z.row(by_cost[r]), ci);
    const long before = dec.decoded_rows;
    const auto got = one_by_one.terms(z.row(by_cost[r]).transpose());
    CHECK(dec.decoded_rows == before);
    CHECK(got.second == fresh_terms(z.row(by_cost[r]).transpose()).second);
    if (r > 0) {  // the one it replaced is decoded again
      const long at = dec.decoded_rows;
      one_by_one.terms(z.row(by_cost[r - 1]).transpose());
      CHECK(dec.decoded_rows == at + 1);
    }
  }
}

ASSOCVAE_TEST(cem_completion_rejects_bad_observation) {
  SigmoidDecoder dec = make_decoder(10, 2, 1);
  VectorXf obs = VectorXf::Zero(10), mask = VectorXf::Ones(10);
  CompletionOptions o;
  VectorXf start = VectorXf::Zero(2);
  CHECK_THROWS(complete(dec, start, obs, VectorXf::Zero(10), o), InvalidArgument);
  CHECK_THROWS(complete(dec, start, obs, VectorXf::Ones(9), o), InvalidArgument);
  VectorXf half = mask;
  half[3] = 0.5f;
  CHECK_THROWS(complete(dec, start, obs, half, o), InvalidArgument);
  VectorXf nan = obs;
  nan[2] = std::nanf("");
  CHECK_THROWS(complete(dec, start, nan, mask, o), InvalidArgument);
  CHECK_THROWS(complete(dec, VectorXf::Zero(3), obs, mask, o), InvalidArgument);
  o.eta = 0;
  CHECK_THROWS(complete(dec, start, obs, mask, o), InvalidArgument);
  o = CompletionOptions();
  o.initial_std = 0;
  CHECK_THROWS(complete(dec, start, obs, mask, o), InvalidArgument);
  CHECK_THROWS(parse_distance("l1"), InvalidArgument);
}

ASSOCVAE_TEST(cem_completion_batch_is_thread_independent) {
  const int n = 40, d = 2, N = 5;
  SigmoidDecoder proto = make_decoder(n, d, 3);
  DecoderFactory make = [&]() -> std::unique_ptr<BatchDecoder> {
    return std::make_unique<SigmoidDecoder>(proto);
  };
  Rng r(2);
  RowMatrixXf starts(N, d), obs(N, n), masks = RowMatrixXf::Ones(N, n);
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < d; ++j) starts(i, j) = static_cast<float>(r.normal());
    for (int j = 0; j < n; ++j) obs(i, j) = static_cast<float>(r.uniform());
    masks.block(i, 4 * i, 1, 8).setZero();
  }
  CompletionOptions o;
  o.cem.iterations = 6;
  o.cem.seed = 17;
  auto a = complete_batch(make, starts, obs, masks, o, 1);
  auto b = complete_batch(make, starts, obs, masks, o, 2);
  CHECK(a.size() == static_cast<std::size_t>(N));
  for (int i = 0; i < N; ++i) {
    CHECK(a[i].best_latent == b[i].best_latent);
    CHECK(a[i].iteration_images == b[i].iteration_images);
    CompletionOptions oi = o;
    oi.cem.seed = item_seed(17, i);
    auto s = complete(proto, starts.row(i).transpose(), obs.row(i).transpose(),
                      masks.row(i).transpose(), oi);
    CHECK(s.best_latent == a[i].best_latent);
  }
  // One input: the decoded batches are split over the threads, same result.
  auto one2 = complete_batch(make, starts.topRows(1), obs.topRows(1), masks.topRows(1), o, 2);
  CHECK(one2[0].best_latent == a[0].best_latent);
  CHECK(one2[0].best_cost_history == a[0].best_cost_history);
  // A bad row is reported with its index before any search.
  RowMatrixXf bad = masks;
  bad.row(3).setZero();
  try {
    complete_batch(make, starts, obs, bad, o, 1);
    CHECK(false);
  } catch (const InvalidArgument& e) {
    CHECK(std::string(e.what()).find("item 3") != std::string::npos);
  }
}
