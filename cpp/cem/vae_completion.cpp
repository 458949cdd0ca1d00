#include "cem/vae_completion.hpp"

#include <algorithm>
#include <memory>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "vae/gemm.hpp"
#include "vae/ops.hpp"

namespace assocvae::cem {

VaeImageDecoder::VaeImageDecoder(const vae::Model& model, int max_rows)
    : model_(model), max_rows_(std::max(1, max_rows)), ws_(model.make_workspace(max_rows_)) {
  int width = 1;
  for (const vae::Layer& L : model_.layers(vae::Modality::Image, true)) width = std::max({width, L.in, L.out});
  act_a_.assign(static_cast<std::size_t>(max_rows_) * width, 0.0f);
  act_b_.assign(static_cast<std::size_t>(max_rows_) * width, 0.0f);
  pack_.assign(vae::gemm_pack_size(max_rows_, width, width, false), 0.0f);
}

void VaeImageDecoder::select_outputs(const std::vector<int>& cols) {
  const auto& net = model_.layers(vae::Modality::Image, true);
  const vae::Layer& last = net.back();
  const int nv = static_cast<int>(cols.size());
  for (int c : cols) ASSOCVAE_CHECK(c >= 0 && c < last.out, "select_outputs: column ", c, " out of range");
  cols_ = cols;
  w_sel_.resize(static_cast<std::size_t>(last.in) * nv);
  b_sel_.resize(static_cast<std::size_t>(nv));
  const float* W = model_.params() + last.w;
  const float* b = model_.params() + last.b;
  for (int i = 0; i < last.in; ++i)
    for (int k = 0; k < nv; ++k)
      w_sel_[static_cast<std::size_t>(i) * nv + k] = W[static_cast<std::size_t>(i) * last.out + cols[k]];
  for (int k = 0; k < nv; ++k) b_sel_[static_cast<std::size_t>(k)] = b[cols[k]];
}

void VaeImageDecoder::decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  const int nv = static_cast<int>(cols_.size());
  const int d = latent_dim();
  ASSOCVAE_CHECK(z.cols() == d && x.rows() == z.rows() && x.cols() == nv,
                 "VaeImageDecoder::decode_selected: shapes do not fit");
  ASSOCVAE_CHECK(static_cast<std::size_t>(nv) == b_sel_.size(), "decode_selected before select_outputs");
  const auto& net = model_.layers(vae::Modality::Image, true);
  const vae::Isa isa = model_.isa();
  for (Eigen::Index r0 = 0; r0 < z.rows(); r0 += max_rows_) {
    const int n = static_cast<int>(std::min<Eigen::Index>(max_rows_, z.rows() - r0));
    // Latent rows into the first activation buffer (z may be strided).
    float* in = act_a_.data();
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < d; ++j) in[static_cast<std::size_t>(i) * d + j] = z(r0 + i, j);
    float* bufs[2] = {act_b_.data(), act_a_.data()};
    int which = 0;
    for (std::size_t l = 0; l + 1 < net.size(); ++l) {
      const vae::Layer& L = net[l];
      float* out = bufs[which];
      which ^= 1;
      vae::gemm<float>(isa, false, false, n, L.out, L.in, in, L.in, model_.params() + L.w, L.out, out,
                       L.out, false, pack_.data());
      vae::ops::bias_act(out, n, L.out, L.out, 0, L.out, model_.params() + L.b, L.relu);
      in = out;
    }
    const vae::Layer& last = net.back();
    float* out = bufs[which];
    vae::gemm<float>(isa, false, false, n, nv, last.in, in, last.in, w_sel_.data(), nv, out, nv, false,
                     pack_.data());
    vae::ops::bias_act(out, n, nv, nv, 0, nv, b_sel_.data(), false);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < nv; ++k)
        x(r0 + i, k) = vae::ops::sigmoid(out[static_cast<std::size_t>(i) * nv + k]);
  }
}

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
