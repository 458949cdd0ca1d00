// Training of the associative VAE (paper eqs. 4-5) with a hand-written
// backward pass and Adam.
//
// Per minibatch of b rows, with z_v = mu_v + sigma_v * eps_v (and the same
// for motion), the minimised loss is the batch mean of
//   L = w_v (BCE(x_v, dec_v(z_v)) + c_v KL(q_v || N(0,I)))
//     + w_m (1/2 ||x_m - dec_m(z_m)||^2 + c_m KL(q_m || N(0,I)))
//     + lambda L_assoc,
// with c_v = kl_weight_v, c_m = kl_weight_m (1 in the paper's eq. 4; the
// authors' code sums the motion reconstruction and L_assoc over the batch
// instead of averaging them, which is w_m -> B w_m, c_m -> 1/B, lambda -> B lambda),
//   L_assoc = KL(q_v || q_m) + KL(q_m || q_v)     (Assoc::Symmetric, eq. 5)
//           = KL(q_v || q_m)                      (Assoc::Forward)
// between the diagonal Gaussians q_v = q(z|x_v), q_m = q(z|x_m). With only one
// modality's data the other terms vanish (a plain VAE) and only that
// modality's networks change.
//
// Adam (Kingma & Ba, as in PyTorch): m <- b1 m + (1-b1) g, v <- b2 v + (1-b2) g^2,
// theta <- theta - lr/(1-b1^t) * m / (sqrt(v)/sqrt(1-b2^t) + eps).
//
// Threads: the step runs as one parallel region on the project's ThreadPool
// (one region per epoch); every product is split over the threads by output
// columns (forward) or by weight rows (backward: each thread computes, for its
// rows of W, dW and the matching columns of the input gradient, and updates
// those rows with Adam at once), with a spin barrier between layers. The
// split never changes how an element is computed, so the weights are
// identical for the same seed whatever the thread count. A training step
// allocates nothing: all buffers are made when the trainer is built.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "common/parallel.hpp"
#include "vae/model.hpp"

namespace assocvae::vae {

enum class Assoc { Symmetric = 0, Forward = 1 };
/// "symmetric" | "forward" (InvalidArgument naming `assoc` otherwise).
Assoc parse_assoc(const std::string& name);
const char* to_string(Assoc a);

/// Training settings: the one definition of every default (the Python layer
/// reads them from the bound struct).
struct TrainOptions {
  static constexpr int kMaxBatchSize = 1 << 20;
  static constexpr int kMaxThreads = 1024;
  double w_v = 50.0;          ///< weight of the image VAE loss
  double w_m = 1.0;           ///< weight of the motion VAE loss
  double assoc_weight = 8.0;  ///< lambda
  double kl_weight_v = 1.0;   ///< c_v: weight of the image prior KL inside the image loss
  double kl_weight_m = 1.0;   ///< c_m: weight of the motion prior KL inside the motion loss
  Assoc assoc = Assoc::Symmetric;
  double lr = 1e-3;  ///< the paper states 1e-4; the authors' code uses 1e-3
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  int batch_size = 64;
  int threads = 0;  ///< 0: all hardware threads
  /// Throw InvalidArgument naming the first bad setting.
  void validate() const;
};

/// Batch-mean loss terms (unweighted) and the weighted total.
struct Losses {
  double total = 0, recon_image = 0, kl_image = 0, recon_motion = 0, kl_motion = 0, assoc = 0;
  long rows = 0;
};

struct EpochResult {
  Losses losses;         ///< row-weighted mean over the steps that ran
  int steps = 0;         ///< steps completed (updates applied)
  bool finite = true;    ///< false: a loss term became NaN/Inf, training stopped
  std::string bad_term;  ///< which term ("recon_image", ..., "assoc")
  int bad_step = -1;     ///< step within the epoch whose loss was not finite
};

template <typename T>
class TrainerT {
 public:
  TrainerT(ModelT<T>& model, const TrainOptions& options);
  ~TrainerT();
  TrainerT(const TrainerT&) = delete;
  TrainerT& operator=(const TrainerT&) = delete;

  /// One epoch over n rows (xv: n x D_v or null, xm: n x D_m or null; not
  /// both null): shuffle with `seed`, minibatches of batch_size (the last one
  /// may be smaller), one Adam step each. A step whose loss is not finite is
  /// not applied and ends the epoch (result.finite = false).
  EpochResult train_epoch(const T* xv, const T* xm, std::size_t n, std::uint64_t seed);

  /// Mean losses over n rows in order, one reparameterised draw per row from
  /// `seed` (no update).
  Losses evaluate(const T* xv, const T* xm, std::size_t n, std::uint64_t seed);

  /// Loss and gradient (into grad()) of one batch of b <= batch_size rows
  /// with the given noise eps (b x d per present modality); no update. This
  /// is the code path of a training step, exposed for gradient checks.
  Losses loss_and_grad(const T* xv, const T* xm, int b, const T* eps_v, const T* eps_m);

  const std::vector<T>& grad() const { return grad_; }
  const ModelT<T>& model() const { return model_; }
  long step_count() const { return t_; }
  const TrainOptions& options() const { return opt_; }
  void set_lr(double lr);
  int threads() const { return threads_; }

  /// Adam state, for checkpoints: the first and second moment estimates m1,
  /// m2 (one per parameter, in the model's parameter order) and the step
  /// count t of the bias corrections 1 - beta^t. Together with the model's
  /// parameters and the epoch seeds they determine all later updates.
  const std::vector<T>& adam_m1() const { return m1_; }
  const std::vector<T>& adam_m2() const { return m2_; }
  /// Restore a state read from adam_m1/adam_m2/step_count (same parameter count).
  void set_adam_state(const T* m1, const T* m2, std::size_t size, long steps);

 private:
  enum class Mode { Train, Grad, Eval };
  struct Net {
    std::vector<T*> act, delta;  // per layer output and its gradient (batch x out)
  };
  void region(const std::function<void(int, int)>& body);
  void barrier();
  // runs one step on the gathered batch; returns false when the loss is not finite
  bool step_body(int r, int R, int b, Mode mode, long t, Losses* losses);
  void gather(int r, int R, const T* const* data, const std::size_t* rows, int b);
  void forward_phase(int r, int R, int b, bool decoder);
  void backward_phase(int r, int R, int b, bool decoder, Mode mode, long t);
  void adam(std::size_t begin, std::size_t end, long t);
  AdamStepT<T> adam_step(long t) const;         // the scalars of step t
  std::size_t phase_depth(bool decoder) const;  // layers of the deeper active network

  ModelT<T>& model_;
  TrainOptions opt_;
  int threads_ = 1;
  ThreadPool* pool_ = nullptr;
  bool active_[2] = {false, false};
  int B_ = 64, d_ = 4;

  std::vector<T> grad_, m1_, m2_;
  std::vector<T> arena_;
  T* X_[2] = {nullptr, nullptr};
  T* Z_[2] = {nullptr, nullptr};
  T* E_[2] = {nullptr, nullptr};
  T* dZ_[2] = {nullptr, nullptr};
  Net enc_[2], dec_[2];
  std::vector<std::vector<T>> pack_;  // per thread
  std::vector<double> part_;          // per thread loss partials (padded)
  std::vector<std::size_t> perm_;
  long t_ = 0;

  int R_ = 1;
  SpinBarrier barrier_;
};

using Trainer = TrainerT<float>;

}  // namespace assocvae::vae
