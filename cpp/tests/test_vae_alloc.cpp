// Counts heap allocations made while training (the test binary counts every
// operator new, see alloc_counter.cpp), and the check is that a training
// epoch allocates the same small constant whatever its number of steps (the
// parallel region is set up once per epoch), i.e. nothing per step.
#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "alloc_counter.hpp"
#include "common/random.hpp"
#include "harness.hpp"
#include "vae/model.hpp"
#include "vae/trainer.hpp"

namespace {
std::atomic<long>& g_allocs = assocvae::test::allocations;  // see alloc_counter.cpp
}

using namespace assocvae;
using namespace assocvae::vae;

ASSOCVAE_TEST(vae_training_step_allocates_nothing) {
  Architecture a;
  a.image_dim = 50;
  a.image_hidden = {40, 30};
  a.motion_dim = 12;
  a.motion_hidden = {20, 20};
  ModelT<float> model(a, 1);
  for (int threads : {1, 2}) {
    TrainOptions o;
    o.batch_size = 8;
    o.threads = threads;
    TrainerT<float> tr(model, o);
    const int n = 8 * 40;
    Rng r(1);
    std::vector<float> xv(n * 50), xm(n * 12);
    for (auto& v : xv) v = static_cast<float>(r.uniform());
    for (auto& v : xm) v = static_cast<float>(r.normal());
    tr.train_epoch(xv.data(), xm.data(), n, 0);  // warm-up (pool threads, buffers)
    long c0 = g_allocs.load();
    tr.train_epoch(xv.data(), xm.data(), 16, 1);  // 2 steps
    long few = g_allocs.load() - c0;
    c0 = g_allocs.load();
    tr.train_epoch(xv.data(), xm.data(), 16, 2);  // 2 steps again
    long few2 = g_allocs.load() - c0;
    c0 = g_allocs.load();
    tr.train_epoch(xv.data(), xm.data(), n, 3);  // 40 steps
    long many = g_allocs.load() - c0;
    // perm_ is resized when n changes (once per epoch), nothing else
    CHECK(many <= few + 1);
    CHECK(few2 <= few);
    CHECK(many <= 8);
    // inference with a workspace allocates nothing
    auto ws = model.make_workspace(16);
    std::vector<float> mu(n * 4), lv(n * 4), out(n * 50);
    c0 = g_allocs.load();
    model.encode(Modality::Image, xv.data(), n, mu.data(), lv.data(), ws);
    model.decode(Modality::Image, mu.data(), n, out.data(), ws);
    CHECK(g_allocs.load() - c0 == 0);
  }
}
