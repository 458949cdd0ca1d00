// The engine's one CPU-feature probe. Every run-time kernel choice (the
// networks' GEMM and element-wise kernels in vae/, the GMM's A B^T kernels in
// gmm/) asks here which vector instruction sets it may use.
//
// The probe runs once (cpuid through the compiler's __builtin_cpu_supports).
// The environment variable ASSOCVAE_ISA ("avx512", "avx2" or "generic", read
// at that first call) caps the level, so that the AVX2 and portable paths can
// be run and measured on a CPU that has AVX-512 (benchmarks, tests); an
// unknown value is ignored with the real level kept.
#pragma once

namespace assocvae {

/// Vector instruction-set levels, ordered: a CPU at a level has the ones below.
enum class SimdLevel { Generic = 0, Avx2 = 1, Avx512 = 2 };

/// The best level this CPU supports (AVX2 counts only with FMA), capped by
/// ASSOCVAE_ISA.
SimdLevel cpu_simd_level();
/// The level the CPU itself supports, ignoring ASSOCVAE_ISA.
SimdLevel cpu_hardware_level();
/// Whether kernels of `level` may run here (level <= cpu_simd_level()).
bool cpu_supports(SimdLevel level);
/// "generic", "avx2" or "avx512".
const char* simd_level_name(SimdLevel level);

}  // namespace assocvae
