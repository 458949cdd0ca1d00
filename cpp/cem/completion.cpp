#include "cem/completion.hpp"

#include <cmath>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"

namespace assocvae::cem {

Distance parse_distance(const std::string& name) {
  if (name == "euclidean") return Distance::Euclidean;
  if (name == "squared") return Distance::Squared;
  if (name == "mean_squared") return Distance::MeanSquared;
  ASSOCVAE_THROW(InvalidArgument,
                 "distance: must be one of 'euclidean', 'squared', 'mean_squared', got '", name,
                 "'");
}

const char* to_string(Distance d) {
  switch (d) {
    case Distance::Euclidean:
      return "euclidean";
    case Distance::Squared:
      return "squared";
    case Distance::MeanSquared:
      return "mean_squared";
  }
  return "unknown";
}

Snapshot parse_snapshot(const std::string& name) {
  if (name == "mean") return Snapshot::Mean;
  if (name == "best") return Snapshot::Best;
  ASSOCVAE_THROW(InvalidArgument, "snapshot: must be one of 'mean', 'best', got '", name, "'");
}

const char* to_string(Snapshot s) { return s == Snapshot::Mean ? "mean" : "best"; }

void CompletionOptions::validate() const {
  cem.validate();
  ASSOCVAE_CHECK(std::isfinite(eta) && eta > 0, "eta: must be finite and > 0, got ", eta);
  ASSOCVAE_CHECK(std::isfinite(initial_std) && initial_std > 0,
                 "initial_std: must be finite and > 0, got ", initial_std);
}

void BatchDecoder::decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  ASSOCVAE_CHECK(x.rows() == z.rows() && x.cols() == static_cast<Eigen::Index>(cols_.size()),
                 "decode_selected: output must be (", z.rows(), ", ", cols_.size(), ")");
  if (full_.rows() < z.rows() || full_.cols() != output_dim()) full_.resize(z.rows(), output_dim());
  auto f = full_.topRows(z.rows());
  decode(z, f);
  for (Eigen::Index i = 0; i < z.rows(); ++i)
    for (std::size_t k = 0; k < cols_.size(); ++k)
      x(i, static_cast<Eigen::Index>(k)) = f(i, cols_[k]);
}

void check_observation(CRef<VectorXf> observed, CRef<VectorXf> mask, int n) {
  ASSOCVAE_CHECK(observed.size() == n, "image: expected ", n, " values, got ", observed.size());
  ASSOCVAE_CHECK(mask.size() == n, "mask: expected ", n, " values, got ", mask.size());
  ASSOCVAE_CHECK(observed.allFinite(), "image: contains NaN or Inf");
  int visible = 0;
  for (int j = 0; j < n; ++j) {
    ASSOCVAE_CHECK(mask[j] == 0.0f || mask[j] == 1.0f, "mask: entries must be 0 or 1, got ",
                   mask[j], " at index ", j);
    visible += mask[j] == 1.0f;
  }
  ASSOCVAE_CHECK(visible > 0, "mask: every pixel is hidden (at least one must be visible)");
}

CompletionCost::CompletionCost(BatchDecoder& decoder, CRef<VectorXf> observed, CRef<VectorXf> mask,
                               double eta, Distance distance, int max_batch, double prior_weight)
    : decoder_(decoder),
      d_(decoder.latent_dim()),
      n_(decoder.output_dim()),
      eta_(eta),
      prior_weight_(prior_weight),
      distance_(distance) {
  ASSOCVAE_CHECK(d_ >= 1 && n_ >= 1, "completion: decoder has no dimensions");
  check_observation(observed, mask, n_);
  ASSOCVAE_CHECK(std::isfinite(eta) && eta > 0, "eta must be finite and > 0, got ", eta);
  ASSOCVAE_CHECK(std::isfinite(prior_weight) && prior_weight >= 0,
                 "prior_weight must be finite and >= 0, got ", prior_weight);
  ASSOCVAE_CHECK(max_batch >= 1, "completion: max_batch must be >= 1");
  for (int j = 0; j < n_; ++j)
    if (mask[j] == 1.0f) visible_.push_back(j);
  observed_.resize(static_cast<Eigen::Index>(visible_.size()));
  for (std::size_t k = 0; k < visible_.size(); ++k)
    observed_[static_cast<Eigen::Index>(k)] = observed[visible_[k]];
  decoder_.select_outputs(visible_);
  zf_.resize(max_batch, d_);
  xf_.resize(max_batch, static_cast<Eigen::Index>(visible_.size()));
}

double CompletionCost::distance(const float* x) const {
  // Four partial sums (independent chains), combined in a fixed order.
  double q[4] = {0.0, 0.0, 0.0, 0.0};
  const Eigen::Index nv = observed_.size();
  const float* o = observed_.data();
  Eigen::Index k = 0;
  for (; k + 4 <= nv; k += 4)
    for (int u = 0; u < 4; ++u) {
      const double e = static_cast<double>(x[k + u]) - static_cast<double>(o[k + u]);
      q[u] += e * e;
    }
  for (; k < nv; ++k) {
    const double e = static_cast<double>(x[k]) - static_cast<double>(o[k]);
    q[0] += e * e;
  }
  const double s = (q[0] + q[1]) + (q[2] + q[3]);
  switch (distance_) {
    case Distance::Euclidean:
      return std::sqrt(s);
    case Distance::Squared:
      return s;
    case Distance::MeanSquared:
      return s / static_cast<double>(visible_.size());
  }
  return s;
}

void CompletionCost::evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) {
  const Eigen::Index S = z.rows();
  ASSOCVAE_CHECK(z.cols() == d_, "completion: latent batch has ", z.cols(), " columns, expected ",
                 d_);
  ASSOCVAE_CHECK(S <= zf_.rows(), "completion: batch of ", S, " exceeds the workspace (",
                 zf_.rows(), ")");
  ASSOCVAE_CHECK(costs.size() == S, "completion: costs has ", costs.size(), " entries, expected ",
                 S);
  auto zf = zf_.topRows(S);
  auto xf = xf_.topRows(S);
  zf = z.cast<float>();
  decoder_.decode_selected(zf, xf);
  for (Eigen::Index i = 0; i < S; ++i) {
    const double prior = 0.5 * z.row(i).squaredNorm();
    const double data = distance(xf.row(i).data());
    costs[i] = prior_weight_ * prior + eta_ * data;
    if (costs[i] < seen_cost_) {
      seen_z_ = z.row(i).transpose();
      seen_cost_ = costs[i];
      seen_prior_ = prior;
      seen_data_ = data;
    }
  }
}

std::pair<double, double> CompletionCost::terms(CRef<VectorXd> z) {
  ASSOCVAE_CHECK(z.size() == d_, "completion: latent has ", z.size(), " entries, expected ", d_);
  if (seen_z_.size() == z.size() && seen_z_ == z) return {seen_prior_, seen_data_};
  zf_.row(0) = z.transpose().cast<float>();
  decoder_.decode_selected(zf_.topRows(1), xf_.topRows(1));
  return {0.5 * z.squaredNorm(), distance(xf_.row(0).data())};
}

CompletionResult complete(BatchDecoder& decoder, CRef<VectorXf> start, CRef<VectorXf> observed,
                          CRef<VectorXf> mask, const CompletionOptions& options) {
  const int d = decoder.latent_dim();
  const int n = decoder.output_dim();
  ASSOCVAE_CHECK(start.size() == d, "start: expected ", d, " latent values, got ", start.size());
  ASSOCVAE_CHECK(start.allFinite(), "start: contains NaN or Inf");
  options.validate();
  const int T = options.cem.iterations;
  CompletionCost cost(decoder, observed, mask, options.eta, options.distance,
                      std::max(options.cem.samples, T));
  Optimizer opt(d, options.cem);
  Result r = opt.minimize(cost, start.cast<double>(), VectorXd::Constant(d, options.initial_std));

  CompletionResult out;
  out.best_latent = r.best.cast<float>();
  out.best_cost = r.best_cost;
  out.start_cost = r.start_cost;
  out.iterations_run = r.iterations_run;
  out.converged = r.converged;
  out.evaluations = r.evaluations;
  out.best_cost_history = r.history.best_cost;
  out.mean_cost_history = r.history.mean_sample_cost;
  const auto [prior, data] = cost.terms(r.best);
  out.prior_term = prior;
  out.data_term = data;

  // Decode the snapshots and z* in two batches.
  const int Tr = r.iterations_run;
  out.iteration_latents =
      (options.snapshot == Snapshot::Mean ? r.history.mean : r.history.best_sample).cast<float>();
  out.iteration_images.resize(Tr, n);
  if (Tr > 0) decoder.decode(out.iteration_latents, out.iteration_images);
  RowMatrixXf zb = out.best_latent.transpose();
  RowMatrixXf xb(1, n);
  decoder.decode(zb, xb);
  out.decoded = xb.row(0).transpose();
  out.recovered =
      (mask.array() * observed.array() + (1.0f - mask.array()) * out.decoded.array()).matrix();
  return out;
}

SplitDecoder::SplitDecoder(const DecoderFactory& make_part, int threads,
                           std::unique_ptr<BatchDecoder> first)
    : pool_(&ThreadPool::shared(threads)) {
  parts_.resize(static_cast<std::size_t>(pool_->num_threads()));
  parts_.front() = first ? std::move(first) : make_part();
  for (std::size_t c = 1; c < parts_.size(); ++c) parts_[c] = make_part();
}

void SplitDecoder::decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  if (parts_.size() == 1 || z.rows() < 2) {
    parts_.front()->decode(z, x);
    return;
  }
  pool_->parallel_for(z.rows(), [&](std::ptrdiff_t b, std::ptrdiff_t e, int c) {
    parts_[static_cast<std::size_t>(c)]->decode(z.middleRows(b, e - b), x.middleRows(b, e - b));
  });
}

void SplitDecoder::select_outputs(const std::vector<int>& cols) {
  cols_ = cols;
  for (auto& p : parts_) p->select_outputs(cols);
}

void SplitDecoder::decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  if (parts_.size() == 1 || z.rows() < 2) {
    parts_.front()->decode_selected(z, x);
    return;
  }
  pool_->parallel_for(z.rows(), [&](std::ptrdiff_t b, std::ptrdiff_t e, int c) {
    parts_[static_cast<std::size_t>(c)]->decode_selected(z.middleRows(b, e - b),
                                                         x.middleRows(b, e - b));
  });
}

std::uint64_t item_seed(std::uint64_t seed, std::int64_t i) {
  return Rng::stream(seed, static_cast<std::uint64_t>(i)).next_u64();
}

std::vector<CompletionResult> complete_batch(const DecoderFactory& make_decoder,
                                             CRef<RowMatrixXf> starts, CRef<RowMatrixXf> observed,
                                             CRef<RowMatrixXf> masks,
                                             const CompletionOptions& options, int threads) {
  const Eigen::Index N = observed.rows();
  ASSOCVAE_CHECK(starts.rows() == N && masks.rows() == N, "complete_batch: starts (", starts.rows(),
                 "), images (", N, ") and masks (", masks.rows(),
                 ") must have the same number of rows");
  ASSOCVAE_CHECK(masks.cols() == observed.cols(), "complete_batch: masks have ", masks.cols(),
                 " columns, images ", observed.cols());
  options.validate();
  std::unique_ptr<BatchDecoder> probe = make_decoder();  // the first worker's decoder too
  {
    ASSOCVAE_CHECK(starts.cols() == probe->latent_dim(), "starts: expected ", probe->latent_dim(),
                   " latent values per row, got ", starts.cols());
    for (Eigen::Index i = 0; i < N; ++i) {
      try {
        check_observation(observed.row(i).transpose(), masks.row(i).transpose(),
                          probe->output_dim());
      } catch (const InvalidArgument& e) {
        ASSOCVAE_THROW(InvalidArgument, "item ", i, ": ", e.message());
      }
      ASSOCVAE_CHECK(starts.row(i).allFinite(), "starts: row ", i, " contains NaN or Inf");
    }
  }
  std::vector<CompletionResult> out(static_cast<std::size_t>(N));
  ThreadPool& pool = ThreadPool::shared(threads);
  if (N == 1 && pool.num_threads() > 1) {
    SplitDecoder split(make_decoder, threads, std::move(probe));
    CompletionOptions o = options;
    o.cem.seed = item_seed(options.cem.seed, 0);
    out[0] = complete(split, starts.row(0).transpose(), observed.row(0).transpose(),
                      masks.row(0).transpose(), o);
    return out;
  }
  const int T =
      static_cast<int>(std::min<Eigen::Index>(pool.num_threads(), std::max<Eigen::Index>(N, 1)));
  std::vector<std::unique_ptr<BatchDecoder>> decoders(static_cast<std::size_t>(T));
  decoders.front() = std::move(probe);
  for (std::size_t c = 1; c < decoders.size(); ++c) decoders[c] = make_decoder();
  // parallel_for gives chunk c (< T) the contiguous items [b, e); each chunk
  // owns decoder c.
  pool.parallel_for(N, [&](std::ptrdiff_t b, std::ptrdiff_t e, int c) {
    BatchDecoder& dec = *decoders[static_cast<std::size_t>(c)];
    for (std::ptrdiff_t i = b; i < e; ++i) {
      CompletionOptions o = options;
      o.cem.seed = item_seed(options.cem.seed, i);
      out[static_cast<std::size_t>(i)] = complete(
          dec, starts.row(i).transpose(), observed.row(i).transpose(), masks.row(i).transpose(), o);
    }
  });
  return out;
}

}  // namespace assocvae::cem
