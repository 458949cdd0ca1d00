// The associative VAE: one variational auto-encoder per modality (image x_v,
// motion x_m) whose latent Gaussians are tied together (paper eqs. 4-6).
//
// Networks (row-major weights W_l of shape in x out, biases b_l; a layer
// computes h_{l+1} = f(h_l W_l + b_l) with f = ReLU on hidden layers and the
// identity on the last):
//   encoder  x (D) -> hidden... -> [mu | r] (2d),  log sigma^2 = L tanh(r / L)
//            q(z|x) = N(mu, diag e^{log sigma^2})   (L = logvar_limit; L <= 0: log sigma^2 = r)
//   decoder  z (d) -> reversed hidden... -> output (D)
// Image output = logits l, p(x_v|z) = prod Bernoulli(sigmoid(l)); motion
// output = mean m, p(x_m|z) = N(m, I) (x_m standardised by the caller).
// Defaults: image 784-500-500-4, motion 147-200-200-4.
//
// Inference API (what other engines call; all const and thread-safe as long
// as each thread passes its own Workspace):
//   Workspace ws = model.make_workspace(max_rows);   // preallocated scratch
//   model.encode(Modality::Image, x, n, mean, log_var, ws);  // x: n x D, mean/log_var: n x d
//   model.decode(Modality::Image, z, n, out, ws);    // z: n x d -> out: n x D
//       (image: probabilities sigmoid(l) in (0,1); motion: the Gaussian mean;
//        logits=true returns the raw image logits)
//   model.elbo(Modality::Image, x, n, n_samples, seed, out, ws); // out: n, the ELBO per row
// Any n works: rows are processed in chunks of ws.max_rows(); a call
// allocates nothing. Workspaces are tied to the architecture they were made
// for (checked).
//
// Parameters live in one contiguous buffer (params()); param_info() names
// each weight/bias block ("image_encoder.0.weight", ...) with its offset and
// shape, which is how the Python side saves and loads a model.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "vae/gemm.hpp"

namespace assocvae::vae {

enum class Modality { Image = 0, Motion = 1 };

/// Layer widths of the two VAEs.
struct Architecture {
  static constexpr int kMaxWidth = 65536;     ///< bound on every layer width
  static constexpr int kMaxLatentDim = 4096;  ///< bound on latent_dim
  static constexpr double kMaxLogvarLimit = 1e4;
  int image_dim = 784;
  int motion_dim = 147;
  int latent_dim = 4;
  std::vector<int> image_hidden{500, 500};
  std::vector<int> motion_hidden{200, 200};
  /// Soft bound L on the encoders' log-variances: log sigma^2 = L tanh(r / L)
  /// of the raw output r (L = 0: log sigma^2 = r, unbounded). Keeps
  /// e^{+-log sigma^2} in the KL terms finite; the default 10 bounds sigma to
  /// [e^-5, e^5].
  double logvar_limit = 10.0;
  /// Throw InvalidArgument naming the first bad setting (see vae::validate).
  void validate() const;
};

/// One dense layer's place in the parameter buffer: W (in x out) then b (out).
struct Layer {
  int in = 0, out = 0;
  std::size_t w = 0, b = 0;  // offsets into params()
  bool relu = true;          // ReLU after this layer (false on the last layer)
};

/// Name, offset and shape of one parameter block.
struct ParamInfo {
  std::string name;
  std::size_t offset = 0;
  int rows = 0, cols = 0;  // cols = 0 for a bias vector (shape (rows,))
  std::size_t size() const { return static_cast<std::size_t>(rows) * (cols ? cols : 1); }
};

template <typename T>
class ModelT;

/// Scratch memory for inference calls of one thread.
template <typename T>
class WorkspaceT {
 public:
  WorkspaceT() = default;
  int max_rows() const { return max_rows_; }

 private:
  friend class ModelT<T>;
  int max_rows_ = 0;
  std::size_t signature_ = 0;
  std::vector<T> a_, b_, lat_, z_, pack_;
};

template <typename T>
class ModelT {
 public:
  /// Builds the networks and initialises them (Xavier-uniform weights, zero
  /// biases) from `seed`.
  explicit ModelT(const Architecture& arch = Architecture(), std::uint64_t seed = 0);

  const Architecture& architecture() const { return arch_; }
  int latent_dim() const { return arch_.latent_dim; }
  int input_dim(Modality m) const;
  /// The layers of the encoder or decoder of a modality.
  const std::vector<Layer>& layers(Modality m, bool decoder) const {
    return nets_[index(m, decoder)];
  }

  /// Xavier-uniform weights U(-a, a), a = sqrt(6 / (fan_in + fan_out)), zero
  /// biases. The encoder's last layer is two heads (mean, log-variance), each
  /// initialised with fan_out = d.
  void initialize(std::uint64_t seed);

  std::size_t num_params() const { return params_.size(); }
  T* params() { return params_.data(); }
  const T* params() const { return params_.data(); }
  const std::vector<ParamInfo>& param_info() const { return info_; }
  /// Offset range [begin, end) of the parameters of one modality (encoder + decoder).
  std::size_t modality_begin(Modality m) const;
  std::size_t modality_end(Modality m) const;

  /// GEMM micro-kernel family used by this model (default: best_isa()).
  Isa isa() const { return isa_; }
  void set_isa(Isa isa);

  /// Workspace for inference on up to max_rows rows per chunk.
  WorkspaceT<T> make_workspace(int max_rows = 256) const;

  /// q(z|x): mean and log-variance (n x d each) of n rows x (n x D).
  void encode(Modality m, const T* x, int n, T* mean, T* log_var, WorkspaceT<T>& ws) const;
  /// Decoder output for n latent rows z (n x d): image probabilities (or
  /// logits when logits=true), or the motion mean (standardised units).
  void decode(Modality m, const T* z, int n, T* out, WorkspaceT<T>& ws, bool logits = false) const;
  /// Evidence lower bound per row, E_q[log p(x|z)] - KL(q(z|x) || N(0, I)),
  /// averaged over n_samples >= 1 reparameterised draws from a seeded stream
  /// . The
  /// motion likelihood includes its -D/2 log(2 pi) constant. Row i draws
  /// from Rng::stream(seed, first_row + i), so a caller splitting a batch into
  /// pieces passes each piece's first row to get the same numbers.
  void elbo(Modality m, const T* x, int n, int n_samples, std::uint64_t seed, T* out,
            WorkspaceT<T>& ws, std::uint64_t first_row = 0) const;

  /// Batched inference over n rows on ThreadPool::shared(threads): the rows
  /// are split into contiguous blocks, one per thread (all on the calling
  /// thread with one thread or fewer than kParallelRows rows), each block
  /// with its own workspace of min(256, rows) rows. Every row is computed
  /// independently, so the numbers do not depend on the thread count
  /// (elbo_rows draws row i from Rng::stream(seed, i) whatever the split).
  static constexpr std::ptrdiff_t kParallelRows = 64;
  void encode_rows(Modality m, const T* x, std::ptrdiff_t n, T* mean, T* log_var,
                   int threads) const;
  void decode_rows(Modality m, const T* z, std::ptrdiff_t n, T* out, bool logits,
                   int threads) const;
  void elbo_rows(Modality m, const T* x, std::ptrdiff_t n, int n_samples, std::uint64_t seed,
                 T* out, int threads) const;
  /// Eq. (6) from src to dst in one pass: decode(dst, mean of q(z|x)) for n
  /// rows x of src (n x input_dim(src)) into out (n x input_dim(dst)); the
  /// same numbers as encode_rows then decode_rows, without the round trip
  /// (one workspace, no log-variance output).
  void cross_rows(Modality src, Modality dst, const T* x, std::ptrdiff_t n, T* out, bool logits,
                  int threads) const;

  /// Apply one network (encoder or decoder) to n <= ws.max_rows() rows;
  /// returns a pointer to the output inside the workspace.
  const T* forward(Modality m, bool decoder, const T* x, int n, WorkspaceT<T>& ws) const;

  std::size_t signature() const { return signature_; }
  /// Map raw encoder outputs to log-variances in place (n values).
  void bound_logvar(T* lv, int n, int stride, int cols) const;

 private:
  static int index(Modality m, bool decoder) { return 2 * static_cast<int>(m) + (decoder ? 1 : 0); }
  void check_workspace(const WorkspaceT<T>& ws) const;
  // The calling thread's workspace of at least `rows` rows for this
  // architecture, kept between the *_rows calls (see model.cpp).
  WorkspaceT<T>& thread_workspace(int rows) const;

  Architecture arch_;
  std::vector<Layer> nets_[4];  // image enc, image dec, motion enc, motion dec
  std::vector<ParamInfo> info_;
  std::vector<T> params_;
  std::size_t mod_begin_[2] = {0, 0}, mod_end_[2] = {0, 0};
  int max_width_ = 0;
  std::size_t signature_ = 0;
  Isa isa_ = Isa::Generic;
};

using Model = ModelT<float>;
using Workspace = WorkspaceT<float>;

/// Checks an architecture (positive widths, at most 65536 per layer).
void validate(const Architecture& arch);

}  // namespace assocvae::vae
