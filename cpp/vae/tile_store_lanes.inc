// Where a finished GEMM tile goes (gemm.cpp's kernel256 / kernel512 call
// out.store(row, vector, value, mask, full)), written once against the lane
// type L (common/lanes.hpp) and included in gemm.cpp once per instruction
// set, inside a namespace and a `#pragma GCC target` region. Not a header.

// Into C (row stride ldc), added to what is there when acc.
struct StoreC {
  float* c;
  int ldc;
  bool acc;
  void store(int i, int v, L::V x, L::M mk, bool full) const {
    float* ci = c + static_cast<std::ptrdiff_t>(i) * ldc + L::kLanes * v;
    if (full) {
      if (acc) x = L::add(L::loadu(ci), x);
      L::storeu(ci, x);
    } else {
      if (acc) x = L::add(L::load(ci, mk), x);
      L::store(ci, mk, x);
    }
  }
};

// The tile is a gradient: Adam (simd::adam, as the element-wise update)
// updates p, m, v (laid out like the tile, row stride ld) with it; nothing
// else is written. Where masked loads and stores cost what plain ones do
// (AVX-512), they are used throughout, so each row vector compiles to one
// short branch-free sequence. (Software prefetching of the next tile's
// parameters was tried and measured slower.)
struct AdamTile {
  float* p;
  float* m;
  float* v;
  int ld;
  const AdamStep* s;
  void store(int i, int vec, L::V g, L::M mk, bool full) const {
    const std::ptrdiff_t o = static_cast<std::ptrdiff_t>(i) * ld + L::kLanes * vec;
    L::V m1, v1;
    if (full && !L::kMaskedIsCheap) {
      const L::V p1 = simd::adam(*s, g, L::loadu(m + o), L::loadu(v + o), L::loadu(p + o), m1, v1);
      L::storeu(m + o, m1);
      L::storeu(v + o, v1);
      L::storeu(p + o, p1);
    } else {
      const L::V p1 =
          simd::adam(*s, g, L::load(m + o, mk), L::load(v + o, mk), L::load(p + o, mk), m1, v1);
      L::store(m + o, mk, m1);
      L::store(v + o, mk, v1);
      L::store(p + o, mk, p1);
    }
  }
};
