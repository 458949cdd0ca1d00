// Completion of a partially observed input by search in a latent space
// (the paper's eq. (8)):
//
//   z* = argmin_z  -log p0(z) + eta * D(x(z), x~; m)
//
// with p0 = N(0, I) the latent prior, so -log p0(z) = 0.5 ||z||^2 + (d/2) log 2pi
// (the constant is dropped), x(z) the decoder's output for z, x~ the observed
// input and m in {0, 1}^n its visibility mask (1 = visible). The distance over
// the visible entries V = {j : m_j = 1} is one of
//
//   euclidean     : sqrt(sum_{j in V} (x_j - x~_j)^2)       (eq. 8 as written)
//   squared       : sum_{j in V} (x_j - x~_j)^2
//   mean_squared  : (1/|V|) sum_{j in V} (x_j - x~_j)^2
//
// The search is the cross-entropy method (cem.hpp) started at a given latent
// (the encoder mean of the observed input). The recovered input keeps the
// visible entries of x~ and fills the hidden ones from x(z*).
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "cem/cem.hpp"
#include "common/eigen.hpp"
#include "common/parallel.hpp"

namespace assocvae::cem {

/// A batched decoder: rows of z (S, latent_dim) -> rows of x (S, output_dim).
/// decode may use internal workspaces (one instance per thread).
///
/// The completion cost needs only the visible outputs: select_outputs(cols)
/// announces them once, and decode_selected then writes x (S, cols.size())
/// with x(i, k) = decode(z)(i, cols[k]). The default decodes everything and
/// gathers (through a buffer that grows on first use); a decoder may compute
/// only the selected outputs (the VAE adapter skips the hidden pixels' share
/// of its last layer).
class BatchDecoder {
 public:
  virtual ~BatchDecoder() = default;
  virtual int latent_dim() const = 0;
  virtual int output_dim() const = 0;
  virtual void decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) = 0;
  /// cols: increasing indices in [0, output_dim()).
  virtual void select_outputs(const std::vector<int>& cols) { cols_ = cols; }
  virtual void decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x);

 protected:
  std::vector<int> cols_;

 private:
  RowMatrixXf full_;
};

enum class Distance { Euclidean, Squared, MeanSquared };

/// "euclidean" | "squared" | "mean_squared" -> Distance (InvalidArgument naming `distance`
/// otherwise).
Distance parse_distance(const std::string& name);
const char* to_string(Distance d);

/// The objective of eq. (8) as a BatchCost over latents.
class CompletionCost : public BatchCost {
 public:
  /// `observed` and `mask` have decoder.output_dim() entries; mask entries
  /// must be exactly 0 or 1 with at least one 1. `max_batch` bounds the batch
  /// sizes evaluate() will see (workspaces are sized once).
  CompletionCost(BatchDecoder& decoder, CRef<VectorXf> observed, CRef<VectorXf> mask, double eta,
                 Distance distance, int max_batch, double prior_weight = 1.0);

  int dim() const override { return d_; }
  void evaluate(CRef<RowMatrixXd> z, Eigen::Ref<VectorXd> costs) override;

  /// The two terms separately for one latent: (0.5 ||z||^2, D(x(z), x~; m)).
  /// The terms of the cheapest latent evaluate() has seen are kept, so for
  /// that latent (the search's result) nothing is decoded again.
  std::pair<double, double> terms(CRef<VectorXd> z);
  int visible_count() const { return static_cast<int>(visible_.size()); }

 private:
  double distance(const float* x) const;  // x: the visible outputs, in order

  BatchDecoder& decoder_;
  int d_, n_;
  VectorXf observed_;  // visible entries of the observation, in order
  std::vector<int> visible_;
  double eta_, prior_weight_;
  Distance distance_;
  RowMatrixXf zf_, xf_;
  // The cheapest latent evaluated so far (the first of equal costs; none
  // while seen_z_ is empty, as no cost is below infinity) and its terms.
  VectorXd seen_z_;
  double seen_cost_ = std::numeric_limits<double>::infinity(), seen_prior_ = 0.0, seen_data_ = 0.0;
};

/// Which latent the per-iteration image is decoded from.
enum class Snapshot { Mean, Best };
/// "mean" | "best" (InvalidArgument naming `snapshot` otherwise).
Snapshot parse_snapshot(const std::string& name);
const char* to_string(Snapshot s);

struct CompletionOptions {
  Options cem;        ///< the search (seed included)
  double eta = 30.0;  ///< weight of the data term (> 0)
  Distance distance = Distance::Euclidean;
  double initial_std = 1.0;  ///< std of the first proposal around the start (> 0)
  Snapshot snapshot =
      Snapshot::Mean;  ///< proposal mean after each refit, or the iteration's best sample
  /// Throw InvalidArgument naming the first bad setting (the search's included).
  void validate() const;
};

struct CompletionResult {
  VectorXf best_latent;  ///< z*
  double best_cost = 0.0;
  double prior_term = 0.0;        ///< 0.5 ||z*||^2
  double data_term = 0.0;         ///< D(x(z*), x~; m)
  VectorXf decoded;               ///< x(z*)
  VectorXf recovered;             ///< m * x~ + (1 - m) * x(z*)
  RowMatrixXf iteration_images;   ///< (T, n): decoded snapshot latent of each iteration
  RowMatrixXf iteration_latents;  ///< (T, d): that latent
  VectorXd best_cost_history;     ///< (T)
  VectorXd mean_cost_history;     ///< (T): average sample cost per iteration
  double start_cost = 0.0;
  int iterations_run = 0;
  bool converged = false;
  long evaluations = 0;
};

/// Run the completion from latent `start` (float32 latents, as the decoder's).
CompletionResult complete(BatchDecoder& decoder, CRef<VectorXf> start, CRef<VectorXf> observed,
                          CRef<VectorXf> mask, const CompletionOptions& options);

/// One decoder instance per worker thread.
using DecoderFactory = std::function<std::unique_ptr<BatchDecoder>()>;

/// A decoder that splits each batch into contiguous row blocks decoded in
/// parallel on a thread pool, one part decoder per block (rows are decoded
/// independently, so the result does not depend on the split).
class SplitDecoder : public BatchDecoder {
 public:
  /// `first`, when given, is the first part (the others come from make_part).
  SplitDecoder(const DecoderFactory& make_part, int threads,
               std::unique_ptr<BatchDecoder> first = nullptr);
  int latent_dim() const override { return parts_.front()->latent_dim(); }
  int output_dim() const override { return parts_.front()->output_dim(); }
  void decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override;
  void select_outputs(const std::vector<int>& cols) override;
  void decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override;

 private:
  ThreadPool* pool_;
  std::vector<std::unique_ptr<BatchDecoder>> parts_;
};

/// Seed of item i of a batch run with seed `seed`: Rng::stream(seed, i).next_u64().
std::uint64_t item_seed(std::uint64_t seed, std::int64_t i);

/// Complete N inputs (rows of starts (N, d), observed (N, n), masks (N, n)) in
/// parallel on ThreadPool::shared(threads) (a single input with each decoded
/// batch split over the threads by a SplitDecoder); item i runs with
/// options.cem.seed = item_seed(options.cem.seed, i), so results do not depend
/// on the thread count. Every input is checked before any search starts.
std::vector<CompletionResult> complete_batch(const DecoderFactory& make_decoder,
                                             CRef<RowMatrixXf> starts, CRef<RowMatrixXf> observed,
                                             CRef<RowMatrixXf> masks,
                                             const CompletionOptions& options, int threads);

/// Check observed/mask for a decoder of output size n (shape, finiteness, binary
/// mask with at least one visible entry); throws InvalidArgument.
void check_observation(CRef<VectorXf> observed, CRef<VectorXf> mask, int n);

}  // namespace assocvae::cem
