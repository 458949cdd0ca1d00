#include "cem/vae_completion.hpp"

#include <algorithm>
#include <memory>

#include "common/error.hpp"
#include "common/parallel.hpp"

namespace assocvae::cem {

VaeImageDecoder::VaeImageDecoder(const vae::Model& model, int max_rows)
    : model_(model), ws_(model.make_workspace(std::max(1, max_rows))) {}

int VaeImageDecoder::latent_dim() const { return model_.latent_dim(); }
int VaeImageDecoder::output_dim() const { return model_.input_dim(vae::Modality::Image); }

void VaeImageDecoder::decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  const int n = static_cast<int>(z.rows());
  ASSOCVAE_CHECK(z.cols() == latent_dim() && x.rows() == z.rows() && x.cols() == output_dim(),
                 "VaeImageDecoder: shapes (", z.rows(), ", ", z.cols(), ") -> (", x.rows(), ", ",
                 x.cols(), ") do not fit the model");
  const bool zc = z.outerStride() == z.cols() || n <= 1;
  const bool xc = x.outerStride() == x.cols() || n <= 1;
  if (zc && xc) {
    model_.decode(vae::Modality::Image, z.data(), n, x.data(), ws_);
    return;
  }
  zc_ = z;
  xc_.resize(n, output_dim());
  model_.decode(vae::Modality::Image, zc_.data(), n, xc_.data(), ws_);
  x = xc_;
}

RowMatrixXf encode_image_means(const vae::Model& model, CRef<RowMatrixXf> images, int threads) {
  const int D = model.input_dim(vae::Modality::Image);
  const int d = model.latent_dim();
  ASSOCVAE_CHECK(images.cols() == D, "images: expected ", D, " columns, got ", images.cols());
  ASSOCVAE_CHECK(images.allFinite(), "images: contains NaN or Inf");
  const Eigen::Index N = images.rows();
  RowMatrixXf x = images;  // contiguous copy
  RowMatrixXf mean(N, d), log_var(N, d);
  if (N == 0) return mean;
  ThreadPool& pool = ThreadPool::shared(threads);
  pool.parallel_for(N, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    vae::Workspace ws = model.make_workspace(static_cast<int>(std::min<std::ptrdiff_t>(e - b, 256)));
    model.encode(vae::Modality::Image, x.data() + b * D, static_cast<int>(e - b), mean.data() + b * d,
                 log_var.data() + b * d, ws);
  });
  return mean;
}

std::vector<CompletionResult> complete_batch_vae(const vae::Model& model, CRef<RowMatrixXf> starts,
                                                 CRef<RowMatrixXf> observed, CRef<RowMatrixXf> masks,
                                                 const CompletionOptions& options, int threads) {
  const int rows = std::max(options.cem.samples, options.cem.iterations);
  DecoderFactory make = [&]() -> std::unique_ptr<BatchDecoder> {
    return std::make_unique<VaeImageDecoder>(model, rows);
  };
  return complete_batch(make, starts, observed, masks, options, threads);
}

}  // namespace assocvae::cem
