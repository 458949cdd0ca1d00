#include <atomic>
#include <set>
#include <string>
#include <vector>

#include "common/cpu.hpp"
#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"
#include "gmm/kernel.hpp"
#include "harness.hpp"
#include "vae/gemm.hpp"

using namespace assocvae;

ASSOCVAE_TEST(parallel_for_covers_range_once) {
  ThreadPool pool(2);
  std::vector<int> hits(1001, 0);
  pool.parallel_for(1001, [&](std::ptrdiff_t b, std::ptrdiff_t e, int) {
    for (auto i = b; i < e; ++i) hits[i]++;
  });
  for (int h : hits) CHECK(h == 1);
}

ASSOCVAE_TEST(parallel_for_rethrows_worker_exception) {
  ThreadPool pool(2);
  CHECK_THROWS(pool.parallel_for(10,
                                 [&](std::ptrdiff_t b, std::ptrdiff_t, int) {
                                   if (b > 0) ASSOCVAE_CHECK(false, "boom");
                                 }),
               InvalidArgument);
  // The pool is still usable after a failed job.
  std::atomic<int> n{0};
  pool.for_each_dynamic(50, [&](std::ptrdiff_t) { n++; });
  CHECK(n == 50);
}

ASSOCVAE_TEST(rng_is_deterministic_and_normal) {
  Rng a(42), b(42), c(43);
  CHECK(a.next_u64() == b.next_u64());
  CHECK(a.next_u64() != c.next_u64());
  Rng r(7);
  double sum = 0, sq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    double x = r.normal();
    sum += x;
    sq += x * x;
  }
  CHECK_NEAR(sum / n, 0.0, 0.01);
  CHECK_NEAR(sq / n, 1.0, 0.02);
}

ASSOCVAE_TEST(error_carries_location) {
  try {
    ASSOCVAE_CHECK(1 == 2, "value was ", 3);
    CHECK(false);
  } catch (const InvalidArgument& e) {
    CHECK(std::string(e.what()).find("value was 3") != std::string::npos);
    CHECK(std::string(e.what()).find("test_common.cpp") != std::string::npos);
    CHECK(e.message() == "value was 3");
  }
}

ASSOCVAE_TEST(cpu_probe_is_one_answer_for_every_kernel_family) {
  const SimdLevel level = cpu_simd_level();
  CHECK(static_cast<int>(level) <= static_cast<int>(cpu_hardware_level()));
  CHECK(cpu_supports(SimdLevel::Generic));
  CHECK(cpu_supports(level));
  if (level != SimdLevel::Avx512) CHECK(!cpu_supports(SimdLevel::Avx512));
  CHECK(std::string(simd_level_name(SimdLevel::Avx2)) == "avx2");
  // the networks' GEMM and the GMM's A B^T kernels follow the same probe
  CHECK(static_cast<int>(vae::best_isa()) == static_cast<int>(level));
  // (a build with -mavx2 uses Eigen's own product instead of the AVX2 A B^T kernel)
  const gmm::AbtIsa abt = gmm::abt_best_isa();
  CHECK((abt == gmm::AbtIsa::Avx512) == (level == SimdLevel::Avx512));
  if (level == SimdLevel::Generic) CHECK(abt == gmm::AbtIsa::Eigen);
}
