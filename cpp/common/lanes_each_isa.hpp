// Compiles one kernel body per x86 vector instruction set. Define
//   ASSOCVAE_LANES_BODY  the body's file, in quotes ("vae/simd_lanes.inc"),
//   ASSOCVAE_LANES_512   its AVX-512 lane type (lanes::F32x16 or lanes::F64x8),
//   ASSOCVAE_LANES_256   its AVX2 lane type (lanes::F32x8 or lanes::F64x4),
// then include this file: the body is compiled in namespace avx512 with
// `using L = ASSOCVAE_LANES_512;` under `#pragma GCC target("avx512f")`, and
// in namespace avx2 with L = ASSOCVAE_LANES_256 under target("avx2,fma").
// The three definitions are consumed. Include common/lanes.hpp at file scope
// first (this file is included inside a namespace). Included more than once
// on purpose: no include guard.

#pragma GCC push_options
#pragma GCC target("avx512f")
namespace avx512 {
using L = ASSOCVAE_LANES_512;
#include ASSOCVAE_LANES_BODY
}  // namespace avx512
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
using L = ASSOCVAE_LANES_256;
#include ASSOCVAE_LANES_BODY
}  // namespace avx2
#pragma GCC pop_options

#undef ASSOCVAE_LANES_BODY
#undef ASSOCVAE_LANES_512
#undef ASSOCVAE_LANES_256
