#include "cem/vae_completion.hpp"

#include <algorithm>
#include <memory>
#include <utility>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "vae/gemm.hpp"
#include "vae/ops.hpp"
#include "vae/simd.hpp"

namespace assocvae::cem {

VaeImageDecoder::VaeImageDecoder(const vae::Model& model, int max_rows, int threads)
    : model_(model), max_rows_(std::max(1, max_rows)) {
  int width = 1;
  for (const vae::Layer& L : model_.layers(vae::Modality::Image, true))
    width = std::max({width, L.in, L.out});
  stride_ = width;
  act_a_.assign(static_cast<std::size_t>(max_rows_) * width, 0.0f);
  act_b_.assign(static_cast<std::size_t>(max_rows_) * width, 0.0f);
  if (resolve_threads(threads) > 1) {
    pool_ = &ThreadPool::shared(threads);
    ranks_ = pool_->num_threads();
  }
  pack_.resize(static_cast<std::size_t>(ranks_));
  for (auto& p : pack_) p.assign(vae::gemm_pack_size(max_rows_, width, width, false), 0.0f);
}

void VaeImageDecoder::select_outputs(const std::vector<int>& cols) {
  const auto& net = model_.layers(vae::Modality::Image, true);
  const vae::Layer& last = net.back();
  const int nv = static_cast<int>(cols.size());
  for (int c : cols)
    ASSOCVAE_CHECK(c >= 0 && c < last.out, "select_outputs: column ", c, " out of range");
  cols_ = cols;
  const std::size_t size = static_cast<std::size_t>(last.in) * nv;
  if (size > w_sel_size_) {
    w_sel_.reset(new float[size]);  // every entry is written below
    w_sel_size_ = size;
  }
  b_sel_.resize(static_cast<std::size_t>(nv));
  // The selected columns as runs of consecutive columns (an occluded image's
  // visible pixels come in runs along its rows), each copied whole per row.
  std::vector<std::pair<int, int>> runs;  // (first selected index, length)
  for (int k = 0; k < nv; ++k) {
    if (k > 0 && cols[k] == cols[k - 1] + 1)
      ++runs.back().second;
    else
      runs.emplace_back(k, 1);
  }
  const float* W = model_.params() + last.w;
  const float* b = model_.params() + last.b;
  float* dst = w_sel_.get();
  auto gather = [&](int r, int R) {  // rows [in r / R, in (r + 1) / R) of the weights
    for (int i = last.in * r / R; i < last.in * (r + 1) / R; ++i) {
      const float* row = W + static_cast<std::size_t>(i) * last.out;
      float* out = dst + static_cast<std::size_t>(i) * nv;
      for (const auto& [k, len] : runs) std::copy_n(row + cols[k], len, out + k);
    }
  };
  if (pool_)
    pool_->run_team(pool_->team_size(ranks_), gather);
  else
    gather(0, 1);
  for (int k = 0; k < nv; ++k) b_sel_[static_cast<std::size_t>(k)] = b[cols[k]];
}

namespace {
// Rank r's columns [c0, c1) of n, in blocks of the GEMM's split granularity.
void rank_cols(int n, int r, int R, int& c0, int& c1) {
  const int blocks = (n + vae::kSplitAlign - 1) / vae::kSplitAlign;
  c0 = std::min(n, blocks * r / R * vae::kSplitAlign);
  c1 = std::min(n, blocks * (r + 1) / R * vae::kSplitAlign);
}
}  // namespace

void VaeImageDecoder::run(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x, const float* w_last,
                          const float* b_last, int cols) {
  const auto& net = model_.layers(vae::Modality::Image, true);
  const vae::Isa isa = model_.isa();
  const int d = latent_dim();
  const float* P = model_.params();
  for (Eigen::Index r0 = 0; r0 < z.rows(); r0 += max_rows_) {
    const int n = static_cast<int>(std::min<Eigen::Index>(max_rows_, z.rows() - r0));
    // Row i of every layer's activations sits at i * S in the buffers (S the
    // widest layer), so that ranks working on different rows never touch
    // each other's data, whichever layer each is at.
    const std::ptrdiff_t S = stride_;
    float* z0 = act_a_.data();  // the latent rows (z may be strided)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < d; ++j) z0[i * S + j] = z(r0 + i, j);
    // Several rows per rank: the rows are split, each rank runs every layer
    // on its own rows (no barrier). Fewer: each layer's columns are split
    // and the ranks meet after each layer. Either way each element is the
    // GEMM's one chain, so the output does not depend on the split.
    auto body = [&](int r, int R) {
      const bool by_rows = n >= 2 * R;
      const int i0 = by_rows ? n * r / R : 0, i1 = by_rows ? n * (r + 1) / R : n;
      float* pack = pack_[static_cast<std::size_t>(r)].data();
      const float* in = act_a_.data();
      float* bufs[2] = {act_b_.data(), act_a_.data()};
      int which = 0;
      for (std::size_t l = 0; l < net.size(); ++l) {
        const vae::Layer& L = net[l];
        const bool last = l + 1 == net.size();
        const int width = last ? cols : L.out;
        const float* W = last ? w_last : P + L.w;
        const float* bias = last ? b_last : P + L.b;
        float* out = bufs[which];
        which ^= 1;
        int c0 = 0, c1 = width;
        if (!by_rows) rank_cols(width, r, R, c0, c1);
        const int rows = i1 - i0;
        if (c1 > c0 && rows > 0) {
          vae::gemm<float>(isa, false, false, rows, c1 - c0, L.in, in + i0 * S, static_cast<int>(S),
                           W + c0, width, out + i0 * S + c0, static_cast<int>(S), false, pack);
          if (!last) {
            vae::ops::bias_act(out + i0 * S, rows, width, static_cast<int>(S), c0, c1, bias,
                               L.relu);
          } else {  // probabilities straight into x's rows (contiguous: row-major)
            for (int i = i0; i < i1; ++i)
              vae::simd::bias_sigmoid(isa, c1 - c0, out + i * S + c0, bias + c0, &x(r0 + i, c0));
          }
        }
        if (!last && !by_rows) barrier_.wait();  // the next layer reads all columns
        in = out;
      }
    };
    if (!pool_) {
      body(0, 1);
      continue;
    }
    const int R = pool_->team_size(ranks_);
    barrier_.reset(R);
    pool_->run_team(R, body);
  }
}

void VaeImageDecoder::decode_selected(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  const int nv = static_cast<int>(cols_.size());
  ASSOCVAE_CHECK(z.cols() == latent_dim() && x.rows() == z.rows() && x.cols() == nv,
                 "VaeImageDecoder::decode_selected: shapes do not fit");
  ASSOCVAE_CHECK(static_cast<std::size_t>(nv) == b_sel_.size(),
                 "decode_selected before select_outputs");
  run(z, x, w_sel_.get(), b_sel_.data(), nv);
}

int VaeImageDecoder::latent_dim() const { return model_.latent_dim(); }
int VaeImageDecoder::output_dim() const { return model_.input_dim(vae::Modality::Image); }

void VaeImageDecoder::decode(CRef<RowMatrixXf> z, Eigen::Ref<RowMatrixXf> x) {
  ASSOCVAE_CHECK(z.cols() == latent_dim() && x.rows() == z.rows() && x.cols() == output_dim(),
                 "VaeImageDecoder: shapes (", z.rows(), ", ", z.cols(), ") -> (", x.rows(), ", ",
                 x.cols(), ") do not fit the model");
  const vae::Layer& last = model_.layers(vae::Modality::Image, true).back();
  run(z, x, model_.params() + last.w, model_.params() + last.b, last.out);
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
    vae::Workspace ws =
        model.make_workspace(static_cast<int>(std::min<std::ptrdiff_t>(e - b, 256)));
    model.encode(vae::Modality::Image, x.data() + b * D, static_cast<int>(e - b),
                 mean.data() + b * d, log_var.data() + b * d, ws);
  });
  return mean;
}

std::vector<CompletionResult> complete_batch_vae(const vae::Model& model, CRef<RowMatrixXf> starts,
                                                 CRef<RowMatrixXf> observed,
                                                 CRef<RowMatrixXf> masks,
                                                 const CompletionOptions& options, int threads) {
  const int rows = std::max(options.cem.samples, options.cem.iterations);
  // One image: one decoder whose layers are split by columns over the
  // threads (each thread reads its part of the weights only). Several: one
  // single-threaded decoder per thread, images split over the threads.
  const bool one = starts.rows() == 1 && resolve_threads(threads) > 1;
  DecoderFactory make = [&]() -> std::unique_ptr<BatchDecoder> {
    return std::make_unique<VaeImageDecoder>(model, rows, one ? threads : 1);
  };
  return complete_batch(make, starts, observed, masks, options, one ? 1 : threads);
}

}  // namespace assocvae::cem
