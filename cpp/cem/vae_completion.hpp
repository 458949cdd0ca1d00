// Completion with the associative VAE's image decoder (vae/model.hpp): the
// BatchDecoder adapter, and the whole pipeline for a batch of occluded images
// (encode the occluded images -> start latents -> CEM completion).
#pragma once

#include <memory>
#include <vector>

#include "cem/completion.hpp"
#include "common/parallel.hpp"
#include "vae/model.hpp"

namespace assocvae::cem {

/// The VAE's image decoder (probabilities sigmoid(logits)) as a BatchDecoder,
/// with its own preallocated workspace (one instance per thread, or one
/// instance whose layers are split by columns over `threads` threads: every
/// thread computes its share of the columns of each layer, then they meet at a
/// barrier; the output does not depend on the split). decode_selected
/// restricts the last layer to the selected pixels (its weight columns
/// gathered once by select_outputs), so hidden pixels cost nothing.
class VaeImageDecoder : public BatchDecoder {
 public:
  VaeImageDecoder(const vae::Model& model, int max_rows, int threads = 1);
  int latent_dim() const override;
  int output_dim() const override;
  void decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override;
  void select_outputs(const std::vector<int>& cols) override;
  void decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override;

 private:
  // Decoder layers on rows of z, the last one with weights w_last (in x cols,
  // leading dimension cols) and biases b_last; x = sigmoid of the result.
  void run(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x, const float* w_last, const float* b_last,
           int cols);

  const vae::Model& model_;
  int max_rows_;
  int stride_ = 1;              // row stride of the activation buffers: the widest layer
  ThreadPool* pool_ = nullptr;  // column split when set
  int ranks_ = 1;
  SpinBarrier barrier_;
  // Last layer restricted to the selected columns: weights (in, |cols|), left
  // uninitialised until select_outputs writes every entry, and biases.
  std::unique_ptr<float[]> w_sel_;
  std::size_t w_sel_size_ = 0;
  std::vector<float> b_sel_;
  std::vector<float> act_a_, act_b_;
  std::vector<std::vector<float>> pack_;  // per rank
};

/// Encoder means of the rows of images (N, D) under the VAE's image encoder.
RowMatrixXf encode_image_means(const vae::Model& model, CRef<RowMatrixXf> images, int threads);

/// complete_batch with the VAE's image decoder; starts (N, d) (e.g. from
/// encode_image_means of the occluded images).
std::vector<CompletionResult> complete_batch_vae(const vae::Model& model, CRef<RowMatrixXf> starts,
                                                 CRef<RowMatrixXf> observed,
                                                 CRef<RowMatrixXf> masks,
                                                 const CompletionOptions& options, int threads);

}  // namespace assocvae::cem
