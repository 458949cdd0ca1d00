// Heap-allocation counter for the C++ unit tests. alloc_counter.cpp replaces
// the global operator new/delete of the test binary with counting versions;
// a test reads allocations() before and after the code under test.
#pragma once

#include <atomic>

namespace assocvae::test {
/// Number of operator new / new[] calls in this process so far.
extern std::atomic<long> allocations;
}  // namespace assocvae::test
