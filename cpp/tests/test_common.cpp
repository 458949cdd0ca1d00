#include <atomic>
#include <set>
#include <vector>

#include "common/error.hpp"
#include "common/parallel.hpp"
#include "common/random.hpp"
#include "harness.hpp"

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
