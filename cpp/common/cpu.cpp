#include "common/cpu.hpp"

#include <cstdlib>
#include <cstring>

namespace assocvae {

namespace {

SimdLevel probe_hardware() {
#ifdef ASSOCVAE_EMULATED_AVX512
  // scripts/emulated_avx512.sh only: every intrinsic is SIMDe's portable code, so the
  // AVX-512 paths run (emulated) on any CPU.
  return SimdLevel::Avx512;
#endif
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return SimdLevel::Avx512;
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return SimdLevel::Avx2;
#endif
  return SimdLevel::Generic;
}

SimdLevel capped(SimdLevel hw) {
  const char* cap = std::getenv("ASSOCVAE_ISA");
  if (cap == nullptr || *cap == '\0') return hw;
  SimdLevel want = hw;
  if (std::strcmp(cap, "generic") == 0) want = SimdLevel::Generic;
  if (std::strcmp(cap, "avx2") == 0) want = SimdLevel::Avx2;
  if (std::strcmp(cap, "avx512") == 0) want = SimdLevel::Avx512;
  return static_cast<int>(want) < static_cast<int>(hw) ? want : hw;
}

}  // namespace

SimdLevel cpu_hardware_level() {
  static const SimdLevel hw = probe_hardware();
  return hw;
}

SimdLevel cpu_simd_level() {
  static const SimdLevel level = capped(cpu_hardware_level());
  return level;
}

bool cpu_supports(SimdLevel level) {
  return static_cast<int>(level) <= static_cast<int>(cpu_simd_level());
}

const char* simd_level_name(SimdLevel level) {
  switch (level) {
    case SimdLevel::Generic:
      return "generic";
    case SimdLevel::Avx2:
      return "avx2";
    case SimdLevel::Avx512:
      return "avx512";
  }
  return "?";
}

}  // namespace assocvae
