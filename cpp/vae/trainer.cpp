#include "vae/trainer.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"
#include "vae/ops.hpp"
#include "vae/simd.hpp"

namespace assocvae::vae {

namespace {
constexpr int kPad = 8;  // doubles per thread slot (one cache line)

// Thread r's share [begin, end) of n columns, in blocks of kSplitAlign.
inline void split_cols(int n, int r, int R, int& b, int& e) {
  const int blocks = (n + kSplitAlign - 1) / kSplitAlign;
  b = std::min(n, blocks * r / R * kSplitAlign);
  e = std::min(n, blocks * (r + 1) / R * kSplitAlign);
}
inline void split_rows(int n, int r, int R, int& b, int& e) {
  b = static_cast<int>(static_cast<long>(n) * r / R);
  e = static_cast<int>(static_cast<long>(n) * (r + 1) / R);
}
}  // namespace

Assoc parse_assoc(const std::string& name) {
  if (name == "symmetric") return Assoc::Symmetric;
  if (name == "forward") return Assoc::Forward;
  ASSOCVAE_THROW(InvalidArgument, "assoc: must be one of 'symmetric', 'forward', got '", name, "'");
}

const char* to_string(Assoc a) { return a == Assoc::Symmetric ? "symmetric" : "forward"; }

void TrainOptions::validate() const {
  auto weight = [](double w, const char* name) {
    ASSOCVAE_CHECK(std::isfinite(w) && w >= 0, name, ": must be finite and >= 0, got ", w);
  };
  weight(w_v, "w_v");
  weight(w_m, "w_m");
  weight(assoc_weight, "assoc_weight");
  weight(kl_weight_v, "kl_weight_v");
  weight(kl_weight_m, "kl_weight_m");
  ASSOCVAE_CHECK(std::isfinite(lr) && lr > 0, "lr: must be finite and > 0, got ", lr);
  ASSOCVAE_CHECK(beta1 >= 0 && beta1 < 1, "beta1: must be in [0, 1), got ", beta1);
  ASSOCVAE_CHECK(beta2 >= 0 && beta2 < 1, "beta2: must be in [0, 1), got ", beta2);
  ASSOCVAE_CHECK(std::isfinite(eps) && eps > 0, "eps: must be finite and > 0, got ", eps);
  ASSOCVAE_CHECK(batch_size >= 1 && batch_size <= kMaxBatchSize, "batch_size: must be in [1, ",
                 kMaxBatchSize, "], got ", batch_size);
  ASSOCVAE_CHECK(threads >= 0 && threads <= kMaxThreads, "threads: must be in [0, ", kMaxThreads,
                 "] (0: all hardware threads), got ", threads);
}

template <typename T>
TrainerT<T>::TrainerT(ModelT<T>& model, const TrainOptions& o) : model_(model), opt_(o) {
  o.validate();
  threads_ = resolve_threads(o.threads);
  if (threads_ > 1) pool_ = &ThreadPool::shared(threads_);
  B_ = o.batch_size;
  d_ = model.latent_dim();
  const std::size_t P = model.num_params();
  grad_.assign(P, T(0));
  m1_.assign(P, T(0));
  m2_.assign(P, T(0));

  // One arena for every batch buffer.
  std::size_t total = 0;
  auto count = [&](std::size_t cols) { total += static_cast<std::size_t>(B_) * cols + 16; };
  for (int m = 0; m < 2; ++m) {
    const Modality mod = static_cast<Modality>(m);
    count(model.input_dim(mod));
    for (int k = 0; k < 4; ++k) count(d_);
    for (int dec = 0; dec < 2; ++dec)
      for (const Layer& L : model.layers(mod, dec)) {
        count(L.out);
        count(L.out);
      }
  }
  arena_.assign(total, T(0));
  T* p = arena_.data();
  auto take = [&](std::size_t cols) {
    T* q = p;
    p += static_cast<std::size_t>(B_) * cols + 16;
    return q;
  };
  int maxw = 1;
  for (int m = 0; m < 2; ++m) {
    const Modality mod = static_cast<Modality>(m);
    X_[m] = take(model.input_dim(mod));
    Z_[m] = take(d_);
    E_[m] = take(d_);
    dZ_[m] = take(d_);
    take(d_);
    for (int dec = 0; dec < 2; ++dec) {
      Net& net = dec ? dec_[m] : enc_[m];
      for (const Layer& L : model.layers(mod, dec)) {
        net.act.push_back(take(L.out));
        net.delta.push_back(take(L.out));
        maxw = std::max({maxw, L.in, L.out});
      }
    }
  }
  pack_.resize(threads_);
  for (auto& pk : pack_)
    pk.assign(gemm_pack_size(std::max(B_, maxw), std::max(B_, maxw), maxw), T(0));
  part_.assign(static_cast<std::size_t>(threads_) * kPad, 0.0);
}

template <typename T>
TrainerT<T>::~TrainerT() = default;

template <typename T>
void TrainerT<T>::set_lr(double lr) {
  ASSOCVAE_CHECK(std::isfinite(lr) && lr > 0, "lr must be > 0, got ", lr);
  opt_.lr = lr;
}

template <typename T>
void TrainerT<T>::set_adam_state(const T* m1, const T* m2, std::size_t size, long steps) {
  ASSOCVAE_CHECK(size == m1_.size(), "Adam state: expected ", m1_.size(), " moments, got ", size);
  ASSOCVAE_CHECK(steps >= 0, "Adam state: step count must be >= 0, got ", steps);
  for (std::size_t i = 0; i < size; ++i)
    ASSOCVAE_CHECK(std::isfinite(m1[i]) && std::isfinite(m2[i]) && m2[i] >= 0,
                   "Adam state: moment ", i, " is not finite (or m2 < 0)");
  std::copy(m1, m1 + size, m1_.begin());
  std::copy(m2, m2 + size, m2_.begin());
  t_ = steps;
}

template <typename T>
void TrainerT<T>::region(const std::function<void(int, int)>& body) {
  // The ranks meet at barriers, so they must run concurrently; a pool called
  // from inside one of its own workers gives one rank (same results: the
  // split does not change them).
  R_ = pool_ ? pool_->team_size(threads_) : 1;
  barrier_.reset(R_);
  if (R_ == 1) {
    body(0, 1);
    return;
  }
  pool_->run_team(R_, body);
}

template <typename T>
void TrainerT<T>::barrier() {
  barrier_.wait();
}

template <typename T>
void TrainerT<T>::gather(int r, int R, const T* const* data, const std::size_t* rows, int b) {
  int i0, i1;
  split_rows(b, r, R, i0, i1);
  for (int m = 0; m < 2; ++m) {
    if (!active_[m]) continue;
    const int D = model_.input_dim(static_cast<Modality>(m));
    for (int i = i0; i < i1; ++i)
      std::memcpy(X_[m] + static_cast<std::size_t>(i) * D, data[m] + rows[i] * D, sizeof(T) * D);
  }
}

template <typename T>
std::size_t TrainerT<T>::phase_depth(bool decoder) const {
  std::size_t depth = 0;
  for (int m = 0; m < 2; ++m)
    if (active_[m])
      depth = std::max(depth, model_.layers(static_cast<Modality>(m), decoder).size());
  return depth;
}

template <typename T>
void TrainerT<T>::forward_phase(int r, int R, int b, bool decoder) {
  const Isa isa = model_.isa();
  const T* P = model_.params();
  T* pack = pack_[r].data();
  const std::size_t depth = phase_depth(decoder);
  for (std::size_t l = 0; l < depth; ++l) {
    for (int m = 0; m < 2; ++m) {
      if (!active_[m]) continue;
      const auto& layers = model_.layers(static_cast<Modality>(m), decoder);
      if (l >= layers.size()) continue;
      const Layer& L = layers[l];
      Net& net = decoder ? dec_[m] : enc_[m];
      const T* in = l == 0 ? (decoder ? Z_[m] : X_[m]) : net.act[l - 1];
      T* out = net.act[l];
      int c0, c1;
      split_cols(L.out, r, R, c0, c1);
      if (c1 <= c0) continue;
      gemm<T>(isa, false, false, b, c1 - c0, L.in, in, L.in, P + L.w + c0, L.out, out + c0, L.out,
              false, pack);
      ops::bias_act(out, b, L.out, L.out, c0, c1, P + L.b, L.relu);
      if (!decoder && l + 1 == layers.size()) {  // log-variance columns [d, 2d) of this share
        const int k0 = std::max(c0, d_), k1 = std::min(c1, 2 * d_);
        if (k1 > k0) model_.bound_logvar(out + k0, b, L.out, k1 - k0);
      }
    }
    barrier();
  }
}

template <typename T>
void TrainerT<T>::backward_phase(int r, int R, int b, bool decoder, Mode mode, long t) {
  const Isa isa = model_.isa();
  const T* P = model_.params();
  T* pack = pack_[r].data();
  const std::size_t depth = phase_depth(decoder);
  for (std::size_t q = 0; q < depth; ++q) {
    for (int m = 0; m < 2; ++m) {
      if (!active_[m]) continue;
      const auto& layers = model_.layers(static_cast<Modality>(m), decoder);
      if (q >= layers.size()) continue;
      const std::size_t l = layers.size() - 1 - q;
      const Layer& L = layers[l];
      Net& net = decoder ? dec_[m] : enc_[m];
      const T* dout = net.delta[l];
      const T* in = l == 0 ? (decoder ? Z_[m] : X_[m]) : net.act[l - 1];
      const bool need_din = l > 0 || decoder;
      T* din = l == 0 ? dZ_[m] : net.delta[l - 1];
      int i0, i1;
      split_cols(L.in, r, R, i0, i1);
      if (i1 > i0) {
        if (need_din) {
          // din[:, i0:i1] = dout . W[i0:i1, :]^T, masked by ReLU'(in)
          gemm<T>(isa, false, true, b, i1 - i0, L.out, dout, L.out,
                  P + L.w + static_cast<std::size_t>(i0) * L.out, L.out, din + i0, L.in, false,
                  pack);
          if (l > 0) {
            for (int i = 0; i < b; ++i) {
              T* di = din + static_cast<std::size_t>(i) * L.in;
              const T* hi = in + static_cast<std::size_t>(i) * L.in;
              for (int j = i0; j < i1; ++j) di[j] = hi[j] > T(0) ? di[j] : T(0);
            }
          }
        }
        // dW[i0:i1, :] = in[:, i0:i1]^T . dout; when training, Adam on those
        // rows in the same pass (float: in the GEMM's epilogue).
        const std::size_t w0 = L.w + static_cast<std::size_t>(i0) * L.out;
        T* gw = grad_.data() + w0;
        if (mode == Mode::Train) {
          gemm_adam<T>(isa, true, i1 - i0, L.out, b, in + i0, L.in, dout, L.out, gw,
                       model_.params() + w0, m1_.data() + w0, m2_.data() + w0, L.out, adam_step(t),
                       pack);
        } else {
          gemm<T>(isa, true, false, i1 - i0, L.out, b, in + i0, L.in, dout, L.out, gw, L.out, false,
                  pack);
        }
      }
      int j0, j1;
      split_cols(L.out, r, R, j0, j1);
      if (j1 > j0) {
        T* gb = grad_.data() + L.b;
        for (int j = j0; j < j1; ++j) gb[j] = T(0);
        for (int i = 0; i < b; ++i) {
          const T* di = dout + static_cast<std::size_t>(i) * L.out;
          for (int j = j0; j < j1; ++j) gb[j] += di[j];
        }
        if (mode == Mode::Train) adam(L.b + j0, L.b + j1, t);
      }
    }
    barrier();
  }
}

template <typename T>
AdamStepT<T> TrainerT<T>::adam_step(long t) const {
  const double bc1 = 1.0 - std::pow(opt_.beta1, static_cast<double>(t));
  const double bc2 = 1.0 - std::pow(opt_.beta2, static_cast<double>(t));
  return AdamStepT<T>{static_cast<T>(opt_.lr / bc1), static_cast<T>(opt_.beta1),
                      static_cast<T>(opt_.beta2), static_cast<T>(1.0 / std::sqrt(bc2)),
                      static_cast<T>(opt_.eps)};
}

template <typename T>
void TrainerT<T>::adam(std::size_t begin, std::size_t end, long t) {
  const AdamStepT<T> s = adam_step(t);
  simd::adam_update<T>(model_.isa(), end - begin, model_.params() + begin, grad_.data() + begin,
                       m1_.data() + begin, m2_.data() + begin, s.step, s.b1, s.b2, s.inv_sqrt_bc2,
                       s.eps);
}

template <typename T>
bool TrainerT<T>::step_body(int r, int R, int b, Mode mode, long t, Losses* losses) {
  const int d = d_;
  forward_phase(r, R, b, false);
  // reparameterise: z = mu + exp(lv / 2) * eps
  int i0, i1;
  split_rows(b, r, R, i0, i1);
  for (int m = 0; m < 2; ++m) {
    if (!active_[m]) continue;
    const T* enc = enc_[m].act.back();
    for (int i = i0; i < i1; ++i) {
      const T* mu = enc + static_cast<std::size_t>(i) * 2 * d;
      const T* e = E_[m] + static_cast<std::size_t>(i) * d;
      T* z = Z_[m] + static_cast<std::size_t>(i) * d;
      for (int k = 0; k < d; ++k) z[k] = mu[k] + std::exp(T(0.5) * mu[d + k]) * e[k];
    }
  }
  barrier();
  forward_phase(r, R, b, true);

  // losses and the gradients at the network outputs (batch mean)
  const double wv = opt_.w_v, wm = opt_.w_m, lam = opt_.assoc_weight;
  const T inv_b = T(1) / static_cast<T>(b);
  double s_rv = 0, s_kv = 0, s_rm = 0, s_km = 0, s_as = 0;
  const int Dv = model_.input_dim(Modality::Image), Dm = model_.input_dim(Modality::Motion);
  for (int i = i0; i < i1; ++i) {
    if (active_[0]) {
      const T* lg = dec_[0].act.back() + static_cast<std::size_t>(i) * Dv;
      const T* x = X_[0] + static_cast<std::size_t>(i) * Dv;
      T* g = dec_[0].delta.back() + static_cast<std::size_t>(i) * Dv;
      s_rv += simd::bce_logits_grad<T>(model_.isa(), Dv, lg, x, g, static_cast<T>(wv) * inv_b);
    }
    if (active_[1]) {
      const T* y = dec_[1].act.back() + static_cast<std::size_t>(i) * Dm;
      const T* x = X_[1] + static_cast<std::size_t>(i) * Dm;
      T* g = dec_[1].delta.back() + static_cast<std::size_t>(i) * Dm;
      const T sc = static_cast<T>(wm) * inv_b;
      double s = 0;
      for (int j = 0; j < Dm; ++j) {
        const T diff = y[j] - x[j];
        s += static_cast<double>(diff) * diff;
        g[j] = sc * diff;
      }
      s_rm += 0.5 * s;
    }
    const T* mu[2] = {nullptr, nullptr};
    T* gmu[2] = {nullptr, nullptr};
    for (int m = 0; m < 2; ++m) {
      if (!active_[m]) continue;
      mu[m] = enc_[m].act.back() + static_cast<std::size_t>(i) * 2 * d;
      gmu[m] = enc_[m].delta.back() + static_cast<std::size_t>(i) * 2 * d;
      const T* lv = mu[m] + d;
      const T sc = static_cast<T>(m == 0 ? wv * opt_.kl_weight_v : wm * opt_.kl_weight_m) * inv_b;
      double kl = 0;
      for (int k = 0; k < d; ++k) {
        const T el = std::exp(lv[k]);
        kl += static_cast<double>(el) + static_cast<double>(mu[m][k]) * mu[m][k] - 1.0 - lv[k];
        gmu[m][k] = sc * mu[m][k];
        gmu[m][d + k] = sc * T(0.5) * (el - T(1));
      }
      (m == 0 ? s_kv : s_km) += 0.5 * kl;
    }
    if (active_[0] && active_[1] && lam > 0) {
      const T sc = static_cast<T>(lam) * inv_b;
      const T *mv = mu[0], *lvv = mu[0] + d, *mm = mu[1], *lvm = mu[1] + d;
      double a = 0;
      for (int k = 0; k < d; ++k) {
        const T dm = mv[k] - mm[k];
        const T ev = std::exp(lvv[k]), em = std::exp(lvm[k]);
        const T iv = std::exp(-lvv[k]), im = std::exp(-lvm[k]);
        if (opt_.assoc == Assoc::Symmetric) {
          a += 0.5 * (static_cast<double>((ev + dm * dm) * im) +
                      static_cast<double>((em + dm * dm) * iv) - 2.0);
          const T gm = sc * dm * (im + iv);
          gmu[0][k] += gm;
          gmu[1][k] -= gm;
          gmu[0][d + k] += sc * T(0.5) * (ev * im - (em + dm * dm) * iv);
          gmu[1][d + k] += sc * T(0.5) * (em * iv - (ev + dm * dm) * im);
        } else {
          a += 0.5 * (static_cast<double>(lvm[k]) - lvv[k] +
                      static_cast<double>((ev + dm * dm) * im) - 1.0);
          const T gm = sc * dm * im;
          gmu[0][k] += gm;
          gmu[1][k] -= gm;
          gmu[0][d + k] += sc * T(0.5) * (ev * im - T(1));
          gmu[1][d + k] += sc * T(0.5) * (T(1) - (ev + dm * dm) * im);
        }
      }
      s_as += a;
    }
  }
  double* part = part_.data() + static_cast<std::size_t>(r) * kPad;
  part[0] = s_rv;
  part[1] = s_kv;
  part[2] = s_rm;
  part[3] = s_km;
  part[4] = s_as;
  barrier();
  double sum[5] = {0, 0, 0, 0, 0};
  for (int q = 0; q < R; ++q)
    for (int k = 0; k < 5; ++k) sum[k] += part_[static_cast<std::size_t>(q) * kPad + k];
  if (r == 0) {
    losses->recon_image = sum[0] / b;
    losses->kl_image = sum[1] / b;
    losses->recon_motion = sum[2] / b;
    losses->kl_motion = sum[3] / b;
    losses->assoc = (active_[0] && active_[1]) ? sum[4] / b : 0.0;
    losses->total = wv * (losses->recon_image + opt_.kl_weight_v * losses->kl_image) +
                    wm * (losses->recon_motion + opt_.kl_weight_m * losses->kl_motion) +
                    lam * losses->assoc;
    losses->rows = b;
  }
  bool finite = true;
  for (double v : sum) finite = finite && std::isfinite(v);
  // Every rank reads the partials before any rank can overwrite them in the next step.
  barrier();
  if (!finite || mode == Mode::Eval) return finite;

  backward_phase(r, R, b, true, mode, t);
  const T lim = static_cast<T>(model_.architecture().logvar_limit);
  // gradient through the reparameterisation into the encoder outputs
  for (int m = 0; m < 2; ++m) {
    if (!active_[m]) continue;
    const T* enc = enc_[m].act.back();
    T* genc = enc_[m].delta.back();
    for (int i = i0; i < i1; ++i) {
      const T* lv = enc + static_cast<std::size_t>(i) * 2 * d + d;
      const T* e = E_[m] + static_cast<std::size_t>(i) * d;
      const T* dz = dZ_[m] + static_cast<std::size_t>(i) * d;
      T* g = genc + static_cast<std::size_t>(i) * 2 * d;
      for (int k = 0; k < d; ++k) {
        g[k] += dz[k];
        g[d + k] += dz[k] * T(0.5) * std::exp(T(0.5) * lv[k]) * e[k];
        if (lim > T(0)) {  // through log sigma^2 = L tanh(r / L)
          const T s = lv[k] / lim;
          g[d + k] *= T(1) - s * s;
        }
      }
    }
  }
  barrier();
  backward_phase(r, R, b, false, mode, t);
  return true;
}

namespace {
void accumulate(Losses& acc, const Losses& s) {
  const double w = static_cast<double>(s.rows);
  acc.total += w * s.total;
  acc.recon_image += w * s.recon_image;
  acc.kl_image += w * s.kl_image;
  acc.recon_motion += w * s.recon_motion;
  acc.kl_motion += w * s.kl_motion;
  acc.assoc += w * s.assoc;
  acc.rows += s.rows;
}
void finish(Losses& acc) {
  if (acc.rows == 0) return;
  const double w = 1.0 / static_cast<double>(acc.rows);
  acc.total *= w;
  acc.recon_image *= w;
  acc.kl_image *= w;
  acc.recon_motion *= w;
  acc.kl_motion *= w;
  acc.assoc *= w;
}
const char* first_bad_term(const Losses& l, const bool* active) {
  if (active[0] && !std::isfinite(l.recon_image)) return "recon_image";
  if (active[0] && !std::isfinite(l.kl_image)) return "kl_image";
  if (active[1] && !std::isfinite(l.recon_motion)) return "recon_motion";
  if (active[1] && !std::isfinite(l.kl_motion)) return "kl_motion";
  if (!std::isfinite(l.assoc)) return "assoc";
  return "total";
}
}  // namespace

template <typename T>
EpochResult TrainerT<T>::train_epoch(const T* xv, const T* xm, std::size_t n, std::uint64_t seed) {
  ASSOCVAE_CHECK(xv || xm, "train_epoch needs image or motion data (both are null)");
  ASSOCVAE_CHECK(n >= 1, "train_epoch needs at least one row");
  active_[0] = xv != nullptr;
  active_[1] = xm != nullptr;
  const T* data[2] = {xv, xm};
  if (perm_.size() != n) perm_.resize(n);
  for (std::size_t i = 0; i < n; ++i) perm_[i] = i;
  Rng rng(seed);
  for (std::size_t i = n; i > 1; --i) std::swap(perm_[i - 1], perm_[rng.below(i)]);
  const int steps = static_cast<int>((n + B_ - 1) / B_);
  EpochResult res;
  Losses step_losses;
  long t0 = t_;
  bool stop = false;
  int done = 0;
  region([&](int r, int R) {
    for (int s = 0; s < steps; ++s) {
      const int b =
          static_cast<int>(std::min<std::size_t>(B_, n - static_cast<std::size_t>(s) * B_));
      if (r == 0) {
        for (int m = 0; m < 2; ++m)
          if (active_[m])
            for (int k = 0; k < b * d_; ++k) E_[m][k] = static_cast<T>(rng.normal());
      }
      gather(r, R, data, perm_.data() + static_cast<std::size_t>(s) * B_, b);
      barrier();
      const bool ok = step_body(r, R, b, Mode::Train, t0 + s + 1, &step_losses);
      if (r == 0) {
        if (ok) {
          accumulate(res.losses, step_losses);
          done = s + 1;
        } else {
          res.finite = false;
          res.bad_step = s;
          res.bad_term = first_bad_term(step_losses, active_);
        }
      }
      if (!ok) break;  // every rank sees the same verdict
    }
  });
  (void)stop;
  res.steps = done;
  t_ = t0 + done;
  finish(res.losses);
  return res;
}

template <typename T>
Losses TrainerT<T>::evaluate(const T* xv, const T* xm, std::size_t n, std::uint64_t seed) {
  ASSOCVAE_CHECK(xv || xm, "evaluate needs image or motion data (both are null)");
  ASSOCVAE_CHECK(n >= 1, "evaluate needs at least one row");
  active_[0] = xv != nullptr;
  active_[1] = xm != nullptr;
  const T* data[2] = {xv, xm};
  if (perm_.size() != n) perm_.resize(n);
  for (std::size_t i = 0; i < n; ++i) perm_[i] = i;
  Rng rng(seed);
  const int steps = static_cast<int>((n + B_ - 1) / B_);
  Losses acc, step_losses;
  region([&](int r, int R) {
    for (int s = 0; s < steps; ++s) {
      const int b =
          static_cast<int>(std::min<std::size_t>(B_, n - static_cast<std::size_t>(s) * B_));
      if (r == 0) {
        for (int m = 0; m < 2; ++m)
          if (active_[m])
            for (int k = 0; k < b * d_; ++k) E_[m][k] = static_cast<T>(rng.normal());
      }
      gather(r, R, data, perm_.data() + static_cast<std::size_t>(s) * B_, b);
      barrier();
      step_body(r, R, b, Mode::Eval, 0, &step_losses);
      if (r == 0) accumulate(acc, step_losses);
    }
  });
  finish(acc);
  return acc;
}

template <typename T>
Losses TrainerT<T>::loss_and_grad(const T* xv, const T* xm, int b, const T* eps_v, const T* eps_m) {
  ASSOCVAE_CHECK(xv || xm, "loss_and_grad needs image or motion data");
  ASSOCVAE_CHECK(b >= 1 && b <= B_, "loss_and_grad: rows must be in [1, batch_size], got ", b);
  ASSOCVAE_CHECK((!xv || eps_v) && (!xm || eps_m), "loss_and_grad: noise missing for a modality");
  active_[0] = xv != nullptr;
  active_[1] = xm != nullptr;
  const T* data[2] = {xv, xm};
  const T* eps[2] = {eps_v, eps_m};
  std::fill(grad_.begin(), grad_.end(), T(0));
  if (perm_.size() < static_cast<std::size_t>(b)) perm_.resize(b);
  for (int i = 0; i < b; ++i) perm_[i] = static_cast<std::size_t>(i);
  for (int m = 0; m < 2; ++m)
    if (active_[m]) std::copy(eps[m], eps[m] + static_cast<std::size_t>(b) * d_, E_[m]);
  Losses out;
  region([&](int r, int R) {
    gather(r, R, data, perm_.data(), b);
    barrier();
    step_body(r, R, b, Mode::Grad, 0, &out);
  });
  return out;
}

template class TrainerT<float>;
template class TrainerT<double>;

}  // namespace assocvae::vae
