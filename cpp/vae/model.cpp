#include "vae/model.hpp"

#include <algorithm>
#include <cmath>
#include <type_traits>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"
#include "vae/ops.hpp"
#include "vae/simd.hpp"

namespace assocvae::vae {

void validate(const Architecture& a) {
  constexpr int L = Architecture::kMaxLatentDim;
  auto width = [](int w, const char* name) {
    ASSOCVAE_CHECK(w >= 1 && w <= Architecture::kMaxWidth, name, ": must be in [1, ",
                   Architecture::kMaxWidth, "], got ", w);
  };
  width(a.image_dim, "image_dim");
  width(a.motion_dim, "motion_dim");
  ASSOCVAE_CHECK(a.latent_dim >= 1 && a.latent_dim <= L, "latent_dim: must be in [1, ", L,
                 "], got ", a.latent_dim);
  for (int w : a.image_hidden) width(w, "image_hidden");
  for (int w : a.motion_hidden) width(w, "motion_hidden");
  ASSOCVAE_CHECK(std::isfinite(a.logvar_limit) && a.logvar_limit >= 0 &&
                     a.logvar_limit <= Architecture::kMaxLogvarLimit,
                 "logvar_limit: must be in [0, ", Architecture::kMaxLogvarLimit,
                 "] (0: unbounded), got ", a.logvar_limit);
}

void Architecture::validate() const { vae::validate(*this); }

namespace {
std::size_t hash_mix(std::size_t h, std::size_t v) {
  return h ^ (v + 0x9E3779B97F4A7C15ULL + (h << 6) + (h >> 2));
}
const char* mod_name(int m) { return m == 0 ? "image" : "motion"; }
}  // namespace

template <typename T>
ModelT<T>::ModelT(const Architecture& arch, std::uint64_t seed) : arch_(arch) {
  validate(arch_);
  isa_ = best_isa();
  std::size_t off = 0;
  signature_ = 1469598103934665603ULL;
  for (int m = 0; m < 2; ++m) {
    const int D = m == 0 ? arch_.image_dim : arch_.motion_dim;
    const std::vector<int>& hid = m == 0 ? arch_.image_hidden : arch_.motion_hidden;
    mod_begin_[m] = off;
    for (int dec = 0; dec < 2; ++dec) {
      std::vector<int> dims;
      if (!dec) {
        dims.push_back(D);
        dims.insert(dims.end(), hid.begin(), hid.end());
        dims.push_back(2 * arch_.latent_dim);
      } else {
        dims.push_back(arch_.latent_dim);
        dims.insert(dims.end(), hid.rbegin(), hid.rend());
        dims.push_back(D);
      }
      auto& net = nets_[2 * m + dec];
      for (std::size_t l = 0; l + 1 < dims.size(); ++l) {
        Layer L;
        L.in = dims[l];
        L.out = dims[l + 1];
        L.relu = l + 2 < dims.size();
        L.w = off;
        off += static_cast<std::size_t>(L.in) * L.out;
        L.b = off;
        off += L.out;
        net.push_back(L);
        const std::string base =
            std::string(mod_name(m)) + (dec ? "_decoder." : "_encoder.") + std::to_string(l);
        info_.push_back({base + ".weight", L.w, L.in, L.out});
        info_.push_back({base + ".bias", L.b, L.out, 0});
        max_width_ = std::max({max_width_, L.in, L.out});
        signature_ = hash_mix(hash_mix(signature_, L.in), L.out);
        signature_ = hash_mix(signature_, static_cast<std::size_t>(arch_.logvar_limit * 1e6));
      }
    }
    mod_end_[m] = off;
  }
  params_.assign(off, T(0));
  initialize(seed);
}

template <typename T>
int ModelT<T>::input_dim(Modality m) const {
  return m == Modality::Image ? arch_.image_dim : arch_.motion_dim;
}

template <typename T>
std::size_t ModelT<T>::modality_begin(Modality m) const {
  return mod_begin_[static_cast<int>(m)];
}
template <typename T>
std::size_t ModelT<T>::modality_end(Modality m) const {
  return mod_end_[static_cast<int>(m)];
}

template <typename T>
void ModelT<T>::set_isa(Isa isa) {
  ASSOCVAE_CHECK(isa_supported(isa), "this CPU does not support the ", isa_name(isa), " kernels");
  isa_ = isa;
}

template <typename T>
void ModelT<T>::initialize(std::uint64_t seed) {
  Rng rng(seed);
  std::fill(params_.begin(), params_.end(), T(0));
  for (int k = 0; k < 4; ++k) {
    const bool encoder = k % 2 == 0;
    const auto& net = nets_[k];
    for (std::size_t l = 0; l < net.size(); ++l) {
      const Layer& L = net[l];
      const bool heads = encoder && l + 1 == net.size();
      const int fan_out = heads ? arch_.latent_dim : L.out;
      const double a = std::sqrt(6.0 / (L.in + fan_out));
      T* w = params_.data() + L.w;
      for (std::size_t i = 0; i < static_cast<std::size_t>(L.in) * L.out; ++i)
        w[i] = static_cast<T>(rng.uniform(-a, a));
    }
  }
}

template <typename T>
WorkspaceT<T> ModelT<T>::make_workspace(int max_rows) const {
  ASSOCVAE_CHECK(max_rows >= 1, "max_rows must be >= 1, got ", max_rows);
  WorkspaceT<T> ws;
  ws.max_rows_ = max_rows;
  ws.signature_ = signature_;
  const std::size_t act = static_cast<std::size_t>(max_rows) * max_width_;
  ws.a_.assign(act, T(0));
  ws.b_.assign(act, T(0));
  ws.lat_.assign(static_cast<std::size_t>(max_rows) * 2 * arch_.latent_dim, T(0));
  ws.z_.assign(static_cast<std::size_t>(max_rows) * arch_.latent_dim, T(0));
  ws.pack_.assign(gemm_pack_size(max_rows, max_width_, max_width_, false), T(0));
  return ws;
}

// A workspace per thread and architecture, kept for the thread's lifetime
// (a few of them, most recently used first): a fresh one on every call
// (pack buffers of about 150 KB, above malloc's mmap threshold) cost page
// faults and zeroing on each call, 5-7 us of a one-row decode's 12 us.
// Calls on one thread never overlap, and the pool's workers each have
// their own.
template <typename T>
WorkspaceT<T>& ModelT<T>::thread_workspace(int rows) const {
  constexpr std::size_t kKept = 4;
  thread_local std::vector<WorkspaceT<T>> kept;
  auto it = std::find_if(kept.begin(), kept.end(),
                         [&](const WorkspaceT<T>& w) { return w.signature_ == signature_; });
  if (it == kept.end() || it->max_rows_ < rows) {
    if (it != kept.end()) kept.erase(it);
    if (kept.size() >= kKept) kept.pop_back();
    kept.insert(kept.begin(), make_workspace(rows));
  } else if (it != kept.begin()) {
    std::rotate(kept.begin(), it, it + 1);
  }
  return kept.front();
}

template <typename T>
void ModelT<T>::check_workspace(const WorkspaceT<T>& ws) const {
  ASSOCVAE_CHECK(ws.signature_ == signature_ && ws.max_rows_ > 0,
                 "workspace was not made by this model's architecture (use make_workspace)");
}

template <typename T>
const T* ModelT<T>::forward(Modality m, bool decoder, const T* x, int n, WorkspaceT<T>& ws) const {
  const auto& net = layers(m, decoder);
  const T* in = x;
  T* bufs[2] = {ws.a_.data(), ws.b_.data()};
  int which = 0;
  T* last = nullptr;
  for (const Layer& L : net) {
    T* out = bufs[which];
    last = out;
    which ^= 1;
    gemm<T>(isa_, false, false, n, L.out, L.in, in, L.in, params_.data() + L.w, L.out, out, L.out,
            false, ws.pack_.data());
    ops::bias_act(out, n, L.out, L.out, 0, L.out, params_.data() + L.b, L.relu);
    in = out;
  }
  if (!decoder && last)
    bound_logvar(last + arch_.latent_dim, n, 2 * arch_.latent_dim, arch_.latent_dim);
  return in;
}

template <typename T>
void ModelT<T>::bound_logvar(T* lv, int n, int stride, int cols) const {
  const T lim = static_cast<T>(arch_.logvar_limit);
  if (!(lim > T(0))) return;
  for (int i = 0; i < n; ++i) {
    T* r = lv + static_cast<std::ptrdiff_t>(i) * stride;
    for (int k = 0; k < cols; ++k) r[k] = lim * std::tanh(r[k] / lim);
  }
}

template <typename T>
void ModelT<T>::encode(Modality m, const T* x, int n, T* mean, T* log_var,
                       WorkspaceT<T>& ws) const {
  check_workspace(ws);
  const int D = input_dim(m), d = arch_.latent_dim;
  for (int r0 = 0; r0 < n; r0 += ws.max_rows_) {
    const int rows = std::min(ws.max_rows_, n - r0);
    const T* out = forward(m, false, x + static_cast<std::size_t>(r0) * D, rows, ws);
    for (int i = 0; i < rows; ++i) {
      const T* o = out + static_cast<std::size_t>(i) * 2 * d;
      std::copy(o, o + d, mean + static_cast<std::size_t>(r0 + i) * d);
      std::copy(o + d, o + 2 * d, log_var + static_cast<std::size_t>(r0 + i) * d);
    }
  }
}

template <typename T>
void ModelT<T>::decode(Modality m, const T* z, int n, T* out, WorkspaceT<T>& ws,
                       bool logits) const {
  check_workspace(ws);
  const int D = input_dim(m), d = arch_.latent_dim;
  for (int r0 = 0; r0 < n; r0 += ws.max_rows_) {
    const int rows = std::min(ws.max_rows_, n - r0);
    const T* y = forward(m, true, z + static_cast<std::size_t>(r0) * d, rows, ws);
    T* dst = out + static_cast<std::size_t>(r0) * D;
    const std::size_t cnt = static_cast<std::size_t>(rows) * D;
    if (m == Modality::Image && !logits) {
      if constexpr (std::is_same_v<T, float>) {
        simd::bias_sigmoid(isa_, static_cast<int>(cnt), y, nullptr, dst);
      } else {
        for (std::size_t i = 0; i < cnt; ++i) dst[i] = ops::sigmoid(y[i]);
      }
    } else {
      std::copy(y, y + cnt, dst);
    }
  }
}

template <typename T>
void ModelT<T>::elbo(Modality m, const T* x, int n, int n_samples, std::uint64_t seed, T* out,
                     WorkspaceT<T>& ws, std::uint64_t first_row) const {
  check_workspace(ws);
  ASSOCVAE_CHECK(n_samples >= 1, "n_samples must be >= 1, got ", n_samples);
  const int D = input_dim(m), d = arch_.latent_dim;
  const double log2pi = std::log(2.0 * 3.14159265358979323846);
  for (int r0 = 0; r0 < n; r0 += ws.max_rows_) {
    const int rows = std::min(ws.max_rows_, n - r0);
    const T* xr = x + static_cast<std::size_t>(r0) * D;
    const T* enc = forward(m, false, xr, rows, ws);
    std::copy(enc, enc + static_cast<std::size_t>(rows) * 2 * d, ws.lat_.data());
    // KL term per row (closed form), then Monte-Carlo reconstruction term.
    for (int i = 0; i < rows; ++i) {
      const T* mu = ws.lat_.data() + static_cast<std::size_t>(i) * 2 * d;
      const T* lv = mu + d;
      out[r0 + i] = static_cast<T>(-ops::kl_std_normal(mu, lv, d));
    }
    for (int s = 0; s < n_samples; ++s) {
      for (int i = 0; i < rows; ++i) {
        Rng rng = Rng::stream(seed, first_row + static_cast<std::uint64_t>(r0 + i));
        // sample s of row i: skip the draws of earlier samples
        for (int k = 0; k < s * d; ++k) rng.normal();
        const T* mu = ws.lat_.data() + static_cast<std::size_t>(i) * 2 * d;
        const T* lv = mu + d;
        T* z = ws.z_.data() + static_cast<std::size_t>(i) * d;
        for (int k = 0; k < d; ++k)
          z[k] = mu[k] + std::exp(T(0.5) * lv[k]) * static_cast<T>(rng.normal());
      }
      const T* y = forward(m, true, ws.z_.data(), rows, ws);
      for (int i = 0; i < rows; ++i) {
        const T* yi = y + static_cast<std::size_t>(i) * D;
        const T* xi = xr + static_cast<std::size_t>(i) * D;
        double ll;
        if (m == Modality::Image) {
          ll = -ops::bce_logits(yi, xi, D);
        } else {
          ll = -ops::half_sq_error(yi, xi, D) - 0.5 * D * log2pi;
        }
        out[r0 + i] += static_cast<T>(ll / n_samples);
      }
    }
  }
}

namespace {
// fn(begin, end) over contiguous row blocks of [0, n) (see encode_rows).
template <typename F>
void row_blocks(std::ptrdiff_t n, int threads, std::ptrdiff_t min_parallel, F&& fn) {
  const int t = resolve_threads(threads);
  if (t <= 1 || n < min_parallel) {
    fn(0, n);
    return;
  }
  ThreadPool::shared(t).parallel_for(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) { fn(b, e); });
}

int block_rows(std::ptrdiff_t b, std::ptrdiff_t e) {
  return static_cast<int>(std::min<std::ptrdiff_t>(256, e - b));
}
}  // namespace

template <typename T>
void ModelT<T>::encode_rows(Modality m, const T* x, std::ptrdiff_t n, T* mean, T* log_var,
                            int threads) const {
  const int D = input_dim(m), d = latent_dim();
  row_blocks(n, threads, kParallelRows, [&](std::ptrdiff_t b, std::ptrdiff_t e) {
    auto& ws = thread_workspace(block_rows(b, e));
    encode(m, x + b * D, static_cast<int>(e - b), mean + b * d, log_var + b * d, ws);
  });
}

template <typename T>
void ModelT<T>::decode_rows(Modality m, const T* z, std::ptrdiff_t n, T* out, bool logits,
                            int threads) const {
  const int D = input_dim(m), d = latent_dim();
  row_blocks(n, threads, kParallelRows, [&](std::ptrdiff_t b, std::ptrdiff_t e) {
    auto& ws = thread_workspace(block_rows(b, e));
    decode(m, z + b * d, static_cast<int>(e - b), out + b * D, ws, logits);
  });
}

template <typename T>
void ModelT<T>::cross_rows(Modality src, Modality dst, const T* x, std::ptrdiff_t n, T* out,
                           bool logits, int threads) const {
  const int Din = input_dim(src), Dout = input_dim(dst);
  row_blocks(n, threads, kParallelRows, [&](std::ptrdiff_t b, std::ptrdiff_t e) {
    auto& ws = thread_workspace(block_rows(b, e));
    // the means go to the workspace's latent rows (z_) and the log-variances
    // to its lat_, which forward() leaves alone, as elbo() does
    for (std::ptrdiff_t r = b; r < e; r += ws.max_rows_) {
      const int k = static_cast<int>(std::min<std::ptrdiff_t>(ws.max_rows_, e - r));
      encode(src, x + r * Din, k, ws.z_.data(), ws.lat_.data(), ws);
      decode(dst, ws.z_.data(), k, out + r * Dout, ws, logits);
    }
  });
}

template <typename T>
void ModelT<T>::elbo_rows(Modality m, const T* x, std::ptrdiff_t n, int n_samples,
                          std::uint64_t seed, T* out, int threads) const {
  ASSOCVAE_CHECK(n_samples >= 1, "n_samples: must be >= 1, got ", n_samples);
  const int D = input_dim(m);
  row_blocks(n, threads, kParallelRows, [&](std::ptrdiff_t b, std::ptrdiff_t e) {
    auto& ws = thread_workspace(block_rows(b, e));
    elbo(m, x + b * D, static_cast<int>(e - b), n_samples, seed, out + b, ws,
         static_cast<std::uint64_t>(b));
  });
}

template class ModelT<float>;
template class ModelT<double>;

}  // namespace assocvae::vae
