// Associative VAE engine: GEMM kernels against a naive product, every
// gradient against central finite differences (double precision), float vs
// double, determinism over thread counts, training progress, NaN handling.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "common/error.hpp"
#include "common/random.hpp"
#include "harness.hpp"
#include "vae/gemm.hpp"
#include "vae/model.hpp"
#include "vae/simd.hpp"
#include "vae/trainer.hpp"

using namespace assocvae;
using namespace assocvae::vae;

namespace {

template <typename T>
std::vector<T> randv(std::size_t n, std::uint64_t seed, double lo = -1, double hi = 1) {
  Rng r(seed);
  std::vector<T> v(n);
  for (auto& x : v) x = static_cast<T>(r.uniform(lo, hi));
  return v;
}

Architecture small_arch() {
  Architecture a;
  a.image_dim = 9;
  a.motion_dim = 5;
  a.latent_dim = 3;
  a.image_hidden = {7, 6};
  a.motion_hidden = {4};
  return a;
}

}  // namespace

ASSOCVAE_TEST(vae_gemm_matches_naive_all_kernels) {
  // Row counts with 14-row remainders (20, 29, 113 > one A block), one row
  // (the AVX2 GEMV tiles; 97: a last A block of one row), column
  // counts below one vector (<= 16) and with partial panels, depths below
  // and above the A B^T switch (32) and over several depth blocks.
  const int shapes[][3] = {
      {1, 1, 1},    {5, 7, 3},    {64, 500, 300}, {37, 33, 70},   {8, 32, 257}, {100, 4, 9},
      {20, 17, 40}, {29, 16, 33}, {113, 45, 200}, {3, 70, 64},    {64, 8, 500}, {130, 50, 31},
      {1, 70, 300}, {1, 64, 5},   {97, 20, 10},   {1, 1100, 301}, {1, 515, 7}};
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    for (auto& s : shapes) {
      const int M = s[0], N = s[1], K = s[2];
      for (int ta = 0; ta < 2; ++ta)
        for (int tb = 0; tb < 2; ++tb)
          for (int acc = 0; acc < 2; ++acc) {
            auto A = randv<float>(static_cast<std::size_t>(M) * K, 1);
            auto B = randv<float>(static_cast<std::size_t>(K) * N, 2);
            auto C = randv<float>(static_cast<std::size_t>(M) * N, 3);
            std::vector<double> ref(C.begin(), C.end());
            const int lda = ta ? M : K, ldb = tb ? K : N;
            for (int i = 0; i < M; ++i)
              for (int j = 0; j < N; ++j) {
                double sum = 0;
                for (int k = 0; k < K; ++k)
                  sum += static_cast<double>(ta ? A[k * lda + i] : A[i * lda + k]) *
                         (tb ? B[j * ldb + k] : B[k * ldb + j]);
                ref[i * N + j] = (acc ? ref[i * N + j] : 0.0) + sum;
              }
            std::vector<float> pack(gemm_pack_size(M, N, K));
            gemm<float>(isa, ta, tb, M, N, K, A.data(), lda, B.data(), ldb, C.data(), N, acc,
                        pack.data());
            double err = 0;
            for (std::size_t i = 0; i < C.size(); ++i) err = std::max(err, std::abs(C[i] - ref[i]));
            CHECK(err < 1e-4 * std::sqrt(static_cast<double>(K)) + 1e-5);
          }
    }
  }
}

ASSOCVAE_TEST(vae_gemm_row_alone_is_bit_identical) {
  // A row computed alone (one-row tiles) gives the bits it gets inside a
  // 20- or 64-row product (tiles of other heights).
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    for (int M : {20, 64, 21}) {
      // 21 rows: 600 columns (the GEMV's column chunks) and a depth of 301
      const int N = M == 21 ? 600 : 83, K = M == 21 ? 301 : 300;
      auto A = randv<float>(static_cast<std::size_t>(M) * K, 7);
      auto B = randv<float>(static_cast<std::size_t>(K) * N, 8);
      std::vector<float> C(M * N), row(N), pack(gemm_pack_size(M, N, K));
      gemm<float>(isa, false, false, M, N, K, A.data(), K, B.data(), N, C.data(), N, false,
                  pack.data());
      bool same = true;
      for (int i = 0; i < M; ++i) {
        gemm<float>(isa, false, false, 1, N, K, A.data() + i * K, K, B.data(), N, row.data(), N,
                    false, pack.data());
        for (int j = 0; j < N; ++j) same = same && row[j] == C[i * N + j];
      }
      CHECK(same);
    }
  }
}

ASSOCVAE_TEST(vae_gemm_column_split_is_bit_identical) {
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    const int M = 45, N = 300, K = 600;
    auto A = randv<float>(M * K, 4), B = randv<float>(K * N, 5);
    std::vector<float> C1(M * N), C2(M * N), pack(gemm_pack_size(M, N, K));
    gemm<float>(isa, false, false, M, N, K, A.data(), K, B.data(), N, C1.data(), N, false,
                pack.data());
    for (int c0 = 0; c0 < N; c0 += 96) {
      const int c1 = std::min(N, c0 + 96);
      gemm<float>(isa, false, false, M, c1 - c0, K, A.data(), K, B.data() + c0, N, C2.data() + c0,
                  N, false, pack.data());
    }
    CHECK(std::memcmp(C1.data(), C2.data(), sizeof(float) * C1.size()) == 0);
    // A B^T (the input gradients) split by columns, and A^T B (the weight
    // gradients) split by rows, as the trainer does over threads: blocks of
    // 32 and a ragged last one.
    auto W = randv<float>(N * K, 6);
    std::vector<float> D1(M * N), D2(M * N);
    gemm<float>(isa, false, true, M, N, K, A.data(), K, W.data(), K, D1.data(), N, false,
                pack.data());
    for (int c0 = 0; c0 < N; c0 += 32) {
      const int c1 = std::min(N, c0 + 32);
      gemm<float>(isa, false, true, M, c1 - c0, K, A.data(), K, W.data() + c0 * K, K,
                  D2.data() + c0, N, false, pack.data());
    }
    CHECK(std::memcmp(D1.data(), D2.data(), sizeof(float) * D1.size()) == 0);
    std::vector<float> G1(K * N), G2(K * N);
    auto Bm = randv<float>(M * N, 7);
    gemm<float>(isa, true, false, K, N, M, A.data(), K, Bm.data(), N, G1.data(), N, false,
                pack.data());
    for (int r0 = 0; r0 < K; r0 += 224) {
      const int r1 = std::min(K, r0 + 224);
      gemm<float>(isa, true, false, r1 - r0, N, M, A.data() + r0, K, Bm.data(), N,
                  G2.data() + r0 * N, N, false, pack.data());
    }
    CHECK(std::memcmp(G1.data(), G2.data(), sizeof(float) * G1.size()) == 0);
  }
}

// gemm_adam (Adam in the weight-gradient GEMM's epilogue where the kernels
// allow it) leaves the same parameters and moments, bit for bit, as the GEMM
// followed by adam_update, for either layout of A and at depths on both
// sides of the fused limit.
ASSOCVAE_TEST(vae_gemm_adam_matches_gemm_then_adam) {
  const int shapes[][3] = {
      {784, 500, 64}, {29, 17, 16}, {50, 8, 20}, {15, 40, 3}, {33, 70, gemm_adam_max_depth() + 5}};
  const AdamStep st{3e-3f, 0.9f, 0.999f, 1.3f, 1e-8f};
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    for (auto& s : shapes)
      for (int ta = 0; ta < 2; ++ta) {
        const int M = s[0], N = s[1], K = s[2];
        auto A = randv<float>(static_cast<std::size_t>(M) * K, 11),
             B = randv<float>(static_cast<std::size_t>(K) * N, 12);
        auto p1 = randv<float>(static_cast<std::size_t>(M) * N, 13),
             m1 = randv<float>(p1.size(), 14);
        auto v1 = randv<float>(p1.size(), 15, 0, 1);
        v1[0] = 0.0f;  // a zero second moment
        auto p2 = p1, m2 = m1, v2 = v1;
        std::vector<float> g1(p1.size()), g2(p1.size()), pack(gemm_pack_size(M, N, K));
        const int lda = ta ? M : K;
        gemm_adam(isa, ta, M, N, K, A.data(), lda, B.data(), N, g1.data(), p1.data(), m1.data(),
                  v1.data(), N, st, pack.data());
        gemm<float>(isa, ta, false, M, N, K, A.data(), lda, B.data(), N, g2.data(), N, false,
                    pack.data());
        simd::adam_update<float>(isa, p2.size(), p2.data(), g2.data(), m2.data(), v2.data(),
                                 st.step, st.b1, st.b2, st.inv_sqrt_bc2, st.eps);
        CHECK(p1 == p2);
        CHECK(m1 == m2);
        CHECK(v1 == v2);
        CHECK(p1 != randv<float>(p1.size(), 13));  // something was updated
      }
  }
}

namespace {
// Central-difference check of the full gradient of the batch loss.
void gradient_check(Assoc assoc, bool use_v, bool use_m, int threads, double logvar_limit = 10.0,
                    double kl_v = 1.0, double kl_m = 1.0) {
  Architecture arch = small_arch();
  arch.logvar_limit = logvar_limit;
  ModelT<double> model(arch, 11);
  // non-zero biases so that their gradients are exercised off the initial point
  {
    Rng r(3);
    for (const auto& pi : model.param_info())
      if (pi.cols == 0)
        for (int i = 0; i < pi.rows; ++i) model.params()[pi.offset + i] = r.uniform(-0.3, 0.3);
  }
  TrainOptions o;
  o.batch_size = 6;
  o.assoc = assoc;
  o.threads = threads;
  o.w_v = 2.0;
  o.w_m = 0.7;
  o.assoc_weight = 1.5;
  o.kl_weight_v = kl_v;
  o.kl_weight_m = kl_m;
  TrainerT<double> tr(model, o);
  const int b = 5, d = 3;
  auto xv = randv<double>(b * 9, 21, 0.0, 1.0);
  auto xm = randv<double>(b * 5, 22, -2.0, 2.0);
  auto ev = randv<double>(b * d, 23, -1.5, 1.5), em = randv<double>(b * d, 24, -1.5, 1.5);
  const double* pv = use_v ? xv.data() : nullptr;
  const double* pm = use_m ? xm.data() : nullptr;
  Losses l0 = tr.loss_and_grad(pv, pm, b, ev.data(), em.data());
  CHECK(std::isfinite(l0.total));
  // the total is the weighted sum of the (unweighted) terms
  const double want = o.w_v * (l0.recon_image + kl_v * l0.kl_image) +
                      o.w_m * (l0.recon_motion + kl_m * l0.kl_motion) + o.assoc_weight * l0.assoc;
  CHECK(std::abs(l0.total - want) <= 1e-12 * (1 + std::abs(want)));
  std::vector<double> g = tr.grad();
  const double h = 1e-6;
  double worst = 0;
  for (std::size_t i = 0; i < model.num_params(); ++i) {
    const double keep = model.params()[i];
    model.params()[i] = keep + h;
    const double lp = tr.loss_and_grad(pv, pm, b, ev.data(), em.data()).total;
    model.params()[i] = keep - h;
    const double lm = tr.loss_and_grad(pv, pm, b, ev.data(), em.data()).total;
    model.params()[i] = keep;
    const double fd = (lp - lm) / (2 * h);
    worst = std::max(worst, std::abs(fd - g[i]) / (1e-3 + std::abs(fd)));
  }
  CHECK(worst < 1e-5);
  // parameters of an absent modality get no gradient
  for (int m = 0; m < 2; ++m) {
    if ((m == 0 && use_v) || (m == 1 && use_m)) continue;
    const Modality mod = static_cast<Modality>(m);
    for (std::size_t i = model.modality_begin(mod); i < model.modality_end(mod); ++i)
      CHECK(g[i] == 0.0);
  }
}
}  // namespace

ASSOCVAE_TEST(vae_gradient_joint_symmetric) { gradient_check(Assoc::Symmetric, true, true, 1); }
ASSOCVAE_TEST(vae_gradient_joint_forward) { gradient_check(Assoc::Forward, true, true, 1); }
ASSOCVAE_TEST(vae_gradient_joint_two_threads) { gradient_check(Assoc::Symmetric, true, true, 2); }
ASSOCVAE_TEST(vae_gradient_image_only) { gradient_check(Assoc::Symmetric, true, false, 1); }
ASSOCVAE_TEST(vae_gradient_motion_only) { gradient_check(Assoc::Symmetric, false, true, 2); }
// a tight log-variance bound (tanh far from linear) and none at all
ASSOCVAE_TEST(vae_gradient_tight_logvar_bound) {
  gradient_check(Assoc::Symmetric, true, true, 1, 0.3);
}
ASSOCVAE_TEST(vae_gradient_unbounded_logvar) { gradient_check(Assoc::Forward, true, true, 2, 0.0); }
// prior-KL weights inside each modality's loss (beta-VAE style; the authors' batch-sum scaling)
ASSOCVAE_TEST(vae_gradient_kl_weights) {
  gradient_check(Assoc::Symmetric, true, true, 2, 10.0, 0.25, 1.0 / 64);
}

ASSOCVAE_TEST(vae_float_gradient_matches_double) {
  Architecture a = small_arch();
  a.image_dim = 40;
  a.image_hidden = {33, 20};
  ModelT<double> md(a, 5);
  ModelT<float> mf(a, 5);
  for (std::size_t i = 0; i < md.num_params(); ++i)
    mf.params()[i] = static_cast<float>(md.params()[i]);
  TrainOptions o;
  o.batch_size = 16;
  TrainerT<double> td(md, o);
  TrainerT<float> tf(mf, o);
  const int b = 16, d = 3;
  auto xv = randv<double>(b * 40, 1, 0, 1), xm = randv<double>(b * 5, 2);
  auto ev = randv<double>(b * d, 3), em = randv<double>(b * d, 4);
  std::vector<float> xvf(xv.begin(), xv.end()), xmf(xm.begin(), xm.end()),
      evf(ev.begin(), ev.end()), emf(em.begin(), em.end());
  Losses ld = td.loss_and_grad(xv.data(), xm.data(), b, ev.data(), em.data());
  Losses lf = tf.loss_and_grad(xvf.data(), xmf.data(), b, evf.data(), emf.data());
  CHECK_NEAR(lf.total, ld.total, 1e-4 * std::abs(ld.total));
  double gmax = 0, err = 0;
  for (std::size_t i = 0; i < md.num_params(); ++i) {
    gmax = std::max(gmax, std::abs(td.grad()[i]));
    err = std::max(err, std::abs(td.grad()[i] - tf.grad()[i]));
  }
  CHECK(err < 1e-4 * gmax);
}

namespace {
std::vector<float> train_params(int threads, Isa isa, std::uint64_t seed, int epochs) {
  Architecture a;
  a.image_dim = 60;
  a.image_hidden = {50, 40};
  a.motion_dim = 21;
  a.motion_hidden = {30};
  a.latent_dim = 2;
  ModelT<float> model(a, seed);
  model.set_isa(isa);
  TrainOptions o;
  o.batch_size = 16;
  o.threads = threads;
  TrainerT<float> tr(model, o);
  const int n = 150;
  auto xv = randv<float>(n * 60, 7, 0, 1), xm = randv<float>(n * 21, 8);
  for (int e = 0; e < epochs; ++e) tr.train_epoch(xv.data(), xm.data(), n, seed + e);
  return std::vector<float>(model.params(), model.params() + model.num_params());
}
}  // namespace

ASSOCVAE_TEST(vae_training_is_deterministic_over_threads) {
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    auto p1 = train_params(1, isa, 3, 2);
    auto p1b = train_params(1, isa, 3, 2);
    auto p2 = train_params(2, isa, 3, 2);
    auto p3 = train_params(3, isa, 3, 2);
    CHECK(p1 == p1b);
    CHECK(p1 == p2);
    CHECK(p1 == p3);
    auto other = train_params(1, isa, 4, 2);
    CHECK(p1 != other);
  }
}

ASSOCVAE_TEST(vae_training_reduces_loss_and_associates) {
  // Two views of the same 2-D factor: images = smooth bumps placed by the
  // factor, motions = a fixed linear map of it.
  Architecture a;
  a.image_dim = 64;
  a.image_hidden = {64, 64};
  a.motion_dim = 6;
  a.motion_hidden = {32, 32};
  a.latent_dim = 2;
  ModelT<float> model(a, 1);
  TrainOptions o;
  o.batch_size = 32;
  o.threads = 2;
  o.w_v = 1;
  o.w_m = 1;
  o.assoc_weight = 2;
  TrainerT<float> tr(model, o);
  const int n = 512;
  Rng r(9);
  std::vector<float> xv(n * 64), xm(n * 6);
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform(-1, 1), v = r.uniform(-1, 1);
    for (int j = 0; j < 64; ++j) {
      const double px = (j % 8) / 3.5 - 1, py = (j / 8) / 3.5 - 1;
      xv[i * 64 + j] =
          static_cast<float>(std::exp(-((px - u) * (px - u) + (py - v) * (py - v)) / 0.2));
    }
    const double f[6] = {u, v, u + v, u - v, 0.5 * u, -v};
    for (int j = 0; j < 6; ++j) xm[i * 6 + j] = static_cast<float>(f[j]);
  }
  Losses before = tr.evaluate(xv.data(), xm.data(), n, 1);
  for (int e = 0; e < 40; ++e) {
    EpochResult res = tr.train_epoch(xv.data(), xm.data(), n, 100 + e);
    CHECK(res.finite);
  }
  Losses after = tr.evaluate(xv.data(), xm.data(), n, 1);
  CHECK(after.total < 0.6 * before.total);
  CHECK(after.recon_motion < 0.5 * before.recon_motion);
  CHECK(after.assoc < before.assoc);
  CHECK(tr.step_count() == 40 * (n / 32));
  // cross-modal: decode the image latent mean with the motion decoder
  auto ws = model.make_workspace(64);
  std::vector<float> mu(n * 2), lv(n * 2), pred(n * 6);
  model.encode(Modality::Image, xv.data(), n, mu.data(), lv.data(), ws);
  model.decode(Modality::Motion, mu.data(), n, pred.data(), ws);
  double err = 0, base = 0;
  for (int i = 0; i < n * 6; ++i) {
    err += (pred[i] - xm[i]) * (pred[i] - xm[i]);
    base += xm[i] * xm[i];
  }
  CHECK(err < 0.3 * base);
}

ASSOCVAE_TEST(vae_nan_loss_stops_and_keeps_last_weights) {
  ModelT<float> model(small_arch(), 2);
  TrainOptions o;
  o.batch_size = 4;
  o.threads = 2;
  TrainerT<float> tr(model, o);
  auto xv = randv<float>(12 * 9, 1, 0, 1), xm = randv<float>(12 * 5, 2);
  xm[7 * 5 + 1] = std::numeric_limits<float>::infinity();  // row 7: motion loss becomes Inf
  std::vector<float> before(model.params(), model.params() + model.num_params());
  EpochResult res = tr.train_epoch(xv.data(), xm.data(), 12, 5);
  CHECK(!res.finite);
  CHECK(res.bad_term == "recon_motion");
  CHECK(res.steps == res.bad_step);
  for (std::size_t i = 0; i < model.num_params(); ++i) CHECK(std::isfinite(model.params()[i]));
  CHECK(tr.step_count() == res.steps);
}

ASSOCVAE_TEST(vae_elbo_and_inference_chunking) {
  ModelT<float> model(small_arch(), 4);
  const int n = 23;
  auto x = randv<float>(n * 9, 3, 0, 1);
  auto ws_small = model.make_workspace(5), ws_big = model.make_workspace(64);
  std::vector<float> e1(n), e2(n), m1(n * 3), m2(n * 3), l1(n * 3), l2(n * 3);
  model.elbo(Modality::Image, x.data(), n, 3, 9, e1.data(), ws_small);
  model.elbo(Modality::Image, x.data(), n, 3, 9, e2.data(), ws_big);
  for (int i = 0; i < n; ++i) CHECK_NEAR(e1[i], e2[i], 1e-5 * std::abs(e2[i]));
  for (int i = 0; i < n; ++i) CHECK(e1[i] < 0);
  model.encode(Modality::Image, x.data(), n, m1.data(), l1.data(), ws_small);
  model.encode(Modality::Image, x.data(), n, m2.data(), l2.data(), ws_big);
  CHECK(m1 == m2 && l1 == l2);
  std::vector<float> p(n * 9);
  model.decode(Modality::Image, m1.data(), n, p.data(), ws_small);
  for (float v : p) CHECK(v > 0 && v < 1);
  ModelT<float> other(Architecture(), 0);
  CHECK_THROWS(other.encode(Modality::Image, x.data(), 1, m1.data(), l1.data(), ws_small),
               InvalidArgument);
}

ASSOCVAE_TEST(vae_bce_kernels_agree) {
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    for (int n : {1, 15, 16, 17, 784}) {
      auto l = randv<float>(n, 40 + n, -30, 30);
      auto x = randv<float>(n, 50 + n, 0, 1);
      if (n > 3) l[2] = 0.0f, l[3] = -1e-3f;
      std::vector<float> g(n), gref(n);
      const double s = simd::bce_logits_grad<float>(isa, n, l.data(), x.data(), g.data(), 0.5f);
      double ref = 0;
      for (int j = 0; j < n; ++j) {
        const double v = l[j];
        ref += std::max(v, 0.0) - v * x[j] + std::log1p(std::exp(-std::abs(v)));
        CHECK_NEAR(g[j], 0.5 * (1.0 / (1.0 + std::exp(-v)) - x[j]), 1e-6);
      }
      CHECK_NEAR(s, ref, 1e-6 * (1 + std::abs(ref)));
    }
    float nan_l = std::numeric_limits<float>::quiet_NaN(), x0 = 0.5f, g0;
    CHECK(std::isnan(simd::bce_logits_grad<float>(isa, 1, &nan_l, &x0, &g0, 1.0f)));
  }
}

ASSOCVAE_TEST(vae_bias_sigmoid_kernels_agree) {
  for (int isa_i = 0; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    for (int n : {1, 15, 16, 17, 588}) {
      auto y = randv<float>(n, 60 + n, -40, 40), b = randv<float>(n, 70 + n, -2, 2);
      if (n > 3) y[2] = -b[2];  // sigmoid(0)
      std::vector<float> out(n), out0(n);
      simd::bias_sigmoid(isa, n, y.data(), b.data(), out.data());
      simd::bias_sigmoid(isa, n, y.data(), nullptr, out0.data());
      for (int j = 0; j < n; ++j) {
        const double v = static_cast<double>(y[j]) + b[j];
        CHECK_NEAR(out[j], 1.0 / (1.0 + std::exp(-v)), 2e-7);
        CHECK_NEAR(out0[j], 1.0 / (1.0 + std::exp(-static_cast<double>(y[j]))), 2e-7);
      }
      simd::bias_sigmoid(isa, n, y.data(), b.data(), y.data());  // in place
      CHECK(y == out);
    }
  }
}

ASSOCVAE_TEST(vae_adam_kernels_agree) {
  const std::size_t n = 1000;
  auto g = randv<float>(n, 61, -2, 2);
  g[0] = 0.0f;
  for (int isa_i = 1; isa_i < 3; ++isa_i) {
    const Isa isa = static_cast<Isa>(isa_i);
    if (!isa_supported(isa)) continue;
    std::vector<float> p1 = randv<float>(n, 62), m1(n, 0.0f), v1(n, 0.0f);
    std::vector<float> p2 = p1, m2 = m1, v2 = v1;
    for (int t = 1; t <= 3; ++t) {
      const float step = static_cast<float>(1e-3 / (1 - std::pow(0.9, t)));
      const float isb = static_cast<float>(1 / std::sqrt(1 - std::pow(0.999, t)));
      simd::adam_update<float>(isa, n, p1.data(), g.data(), m1.data(), v1.data(), step, 0.9f,
                               0.999f, isb, 1e-8f);
      simd::adam_update<float>(Isa::Generic, n, p2.data(), g.data(), m2.data(), v2.data(), step,
                               0.9f, 0.999f, isb, 1e-8f);
    }
    for (std::size_t i = 0; i < n; ++i) CHECK_NEAR(p1[i], p2[i], 1e-8 + 1e-6 * std::abs(p2[i]));
    CHECK(std::isfinite(p1[0]));
  }
}

ASSOCVAE_TEST(vae_row_drivers_do_not_depend_on_threads) {
  // Wider layers than small_arch so the GEMM kernels run on full panels, and
  // enough rows (300) for several blocks of the row drivers.
  Architecture a;
  a.image_dim = 40;
  a.motion_dim = 12;
  a.latent_dim = 5;
  a.image_hidden = {33, 17};
  a.motion_hidden = {21};
  const Model m(a, 3);
  const std::ptrdiff_t n = 300;
  const auto x = randv<float>(n * a.image_dim, 11, 0.0, 1.0);
  const auto z = randv<float>(n * a.latent_dim, 12, -2.0, 2.0);
  std::vector<float> mu1(n * a.latent_dim), lv1(mu1.size()), dec1(n * a.motion_dim), el1(n);
  m.encode_rows(Modality::Image, x.data(), n, mu1.data(), lv1.data(), 1);
  m.decode_rows(Modality::Motion, z.data(), n, dec1.data(), false, 1);
  m.elbo_rows(Modality::Image, x.data(), n, 2, 7, el1.data(), 1);
  // one block on the calling thread gives the same numbers as the direct calls
  auto ws = m.make_workspace(256);
  std::vector<float> mu0(mu1.size()), lv0(mu1.size());
  m.encode(Modality::Image, x.data(), 256, mu0.data(), lv0.data(), ws);
  m.encode(Modality::Image, x.data() + 256 * a.image_dim, 44, mu0.data() + 256 * a.latent_dim,
           lv0.data() + 256 * a.latent_dim, ws);
  CHECK(mu0 == mu1 && lv0 == lv1);
  for (int threads : {2, 3, 7}) {
    std::vector<float> mu(mu1.size()), lv(mu1.size()), dec(dec1.size()), el(n);
    m.encode_rows(Modality::Image, x.data(), n, mu.data(), lv.data(), threads);
    m.decode_rows(Modality::Motion, z.data(), n, dec.data(), false, threads);
    m.elbo_rows(Modality::Image, x.data(), n, 2, 7, el.data(), threads);
    CHECK(mu == mu1 && lv == lv1);
    CHECK(dec == dec1);
    CHECK(el == el1);
  }
  std::vector<float> el(n);
  CHECK_THROWS(m.elbo_rows(Modality::Image, x.data(), n, 0, 7, el.data(), 2), InvalidArgument);
  // cross_rows: the bits of encode_rows then decode_rows of the mean, for
  // any thread count and for one row alone
  std::vector<float> via(n * a.motion_dim);
  m.decode_rows(Modality::Motion, mu1.data(), n, via.data(), false, 1);
  for (int threads : {1, 2, 3}) {
    std::vector<float> cr(via.size());
    m.cross_rows(Modality::Image, Modality::Motion, x.data(), n, cr.data(), false, threads);
    CHECK(cr == via);
  }
  std::vector<float> one(a.motion_dim);
  m.cross_rows(Modality::Image, Modality::Motion, x.data() + 299 * a.image_dim, 1, one.data(),
               false, 1);
  CHECK(std::equal(one.begin(), one.end(), via.begin() + 299 * a.motion_dim));
}

ASSOCVAE_TEST(vae_row_drivers_keep_a_workspace_per_architecture) {
  // The *_rows calls keep the calling thread's workspaces between calls;
  // models of other architectures alternating on one thread (more of them
  // than are kept), with row counts that grow and shrink, still give the
  // numbers of a fresh workspace.
  std::vector<Model> models;
  for (int w = 0; w < 6; ++w) {
    Architecture a;
    a.image_dim = 30 + w;
    a.motion_dim = 9;
    a.latent_dim = 2 + w % 3;
    a.image_hidden = {20 + 3 * w};
    a.motion_hidden = {11};
    models.emplace_back(a, 5 + w);
  }
  for (int round = 0; round < 3; ++round)
    for (std::size_t i = 0; i < models.size(); ++i) {
      const Model& m = models[(i * 5 + round) % models.size()];
      const Architecture& a = m.architecture();
      const int n = round == 1 ? 300 : 1 + static_cast<int>(i) * 7;
      const auto x = randv<float>(static_cast<std::size_t>(n) * a.image_dim, 20 + i, 0.0, 1.0);
      std::vector<float> mu(static_cast<std::size_t>(n) * a.latent_dim), lv(mu.size());
      std::vector<float> mu0(mu.size()), lv0(mu.size());
      m.encode_rows(Modality::Image, x.data(), n, mu.data(), lv.data(), 1);
      auto ws = m.make_workspace(256);
      for (int r = 0; r < n; r += 256) {
        const int k = std::min(256, n - r);
        m.encode(Modality::Image, x.data() + static_cast<std::ptrdiff_t>(r) * a.image_dim, k,
                 mu0.data() + static_cast<std::ptrdiff_t>(r) * a.latent_dim,
                 lv0.data() + static_cast<std::ptrdiff_t>(r) * a.latent_dim, ws);
      }
      CHECK(mu == mu0 && lv == lv0);
    }
}
