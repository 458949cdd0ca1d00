// Completion with the associative VAE's image decoder (vae/model.hpp): the
// BatchDecoder adapter, and the whole pipeline for a batch of occluded images
// (encode the occluded images -> start latents -> CEM completion).
#pragma once

#include <vector>

#include "cem/completion.hpp"
#include "vae/model.hpp"

namespace assocvae::cem {

/// The VAE's image decoder (probabilities sigmoid(logits)) as a BatchDecoder,
/// with its own preallocated workspace (one instance per thread).
class VaeImageDecoder : public BatchDecoder {
 public:
  VaeImageDecoder(const vae::Model& model, int max_rows);
  int latent_dim() const override;
  int output_dim() const override;
  void decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) override;

 private:
  const vae::Model& model_;
  vae::Workspace ws_;
  RowMatrixXf zc_, xc_;  // used only for non-contiguous arguments
};

/// Encoder means of the rows of images (N, D) under the VAE's image encoder.
RowMatrixXf encode_image_means(const vae::Model& model, CRef<RowMatrixXf> images, int threads);

/// complete_batch with the VAE's image decoder; starts (N, d) (e.g. from
/// encode_image_means of the occluded images).
std::vector<CompletionResult> complete_batch_vae(const vae::Model& model, CRef<RowMatrixXf> starts,
                                                 CRef<RowMatrixXf> observed, CRef<RowMatrixXf> masks,
                                                 const CompletionOptions& options, int threads);

}  // namespace assocvae::cem
