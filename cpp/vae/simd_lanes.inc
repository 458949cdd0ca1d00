// The element-wise kernels of simd.cpp, written once against the lane type L
// (common/lanes.hpp) and included there once per instruction set, inside a
// namespace and a `#pragma GCC target` region. Not a header: no include guard.

// p, m, v updated by Adam from g (n values; a partial last vector masked:
// the same arithmetic as full vectors).
void adam(std::size_t n, float* p, const float* g, float* m, float* v, float step, float b1,
          float b2, float isb, float eps) {
  const AdamStep s{step, b1, b2, isb, eps};
  std::size_t i = 0;
  for (; i + L::kLanes <= n; i += L::kLanes) {
    L::V mi, vi;
    const L::V pi =
        simd::adam(s, L::loadu(g + i), L::loadu(m + i), L::loadu(v + i), L::loadu(p + i), mi, vi);
    L::storeu(m + i, mi);
    L::storeu(v + i, vi);
    L::storeu(p + i, pi);
  }
  if (i < n) {
    const L::M mk = L::first(static_cast<std::ptrdiff_t>(n - i));
    L::V mi, vi;
    const L::V pi = simd::adam(s, L::load(g + i, mk), L::load(m + i, mk), L::load(v + i, mk),
                               L::load(p + i, mk), mi, vi);
    L::store(m + i, mk, mi);
    L::store(v + i, mk, vi);
    L::store(p + i, mk, pi);
  }
}

// e^t for t in [-87.3, 0]: t = n ln2 + r, |r| <= ln2/2, e^r by its degree-7
// Taylor polynomial, scaled by 2^n.
inline L::V exp_neg(L::V t) {
  t = L::max(t, L::set1(-87.3f));
  const L::V n = L::round(L::mul(t, L::set1(1.44269504088896341f)));
  L::V r = L::fnmadd(n, L::set1(0.693145751953125f), t);
  r = L::fnmadd(n, L::set1(1.428606765330187045e-06f), r);
  L::V p = L::set1(kExpTaylor[0]);
#pragma GCC unroll 8
  for (int i = 1; i < kTerms; ++i) p = L::fmadd(p, r, L::set1(kExpTaylor[i]));
  return L::times_pow2(p, n);
}

// log(1 + e) for e in [0, 1]: 2 atanh(u), u = e / (2 + e) <= 1/3, odd series to u^15.
inline L::V log1p_unit(L::V e) {
  const L::V u = L::div(e, L::add(L::set1(2.0f), e));
  const L::V u2 = L::mul(u, u);
  L::V p = L::set1(kAtanhSeries[0]);
#pragma GCC unroll 8
  for (int i = 1; i < kTerms; ++i) p = L::fmadd(p, u2, L::set1(kAtanhSeries[i]));
  return L::mul(p, u);
}

// sigmoid(v) from e = e^{-|v|}: 1 / (1 + e) for v >= 0, e / (1 + e) below.
inline L::V sigmoid(L::V v, L::V e) {
  const L::V inv = L::div(L::set1(1.0f), L::add(L::set1(1.0f), e));
  return L::if_nonneg(v, L::mul(e, inv), inv);
}

void bias_sigmoid(int n, const float* y, const float* b, float* out) {
  for (int j = 0; j < n; j += L::kLanes) {
    const L::M mk = L::first(n - j);
    const bool whole = n - j >= L::kLanes;
    const L::V yv = L::load_part(y + j, mk, whole);
    const L::V v = b ? L::add(yv, L::load_part(b + j, mk, whole)) : yv;
    L::store_part(out + j, mk, sigmoid(v, exp_neg(L::neg_abs(v))), whole);
  }
}

double bce(int n, const float* l, const float* x, float* g, float scale) {
  const L::V zero = L::zero(), vs = L::set1(scale);
  L::D acc0 = L::dzero(), acc1 = L::dzero();
  for (int j = 0; j < n; j += L::kLanes) {
    const L::M mk = L::first(n - j);
    const bool whole = n - j >= L::kLanes;
    const L::V lv = L::load_part(l + j, mk, whole);
    const L::V xv = L::load_part(x + j, mk, whole);
    const L::V e = exp_neg(L::neg_abs(lv));  // e^{-|l|}
    // max(0, l) keeps a NaN logit (the second operand is returned on NaN)
    L::V loss = L::add(L::sub(L::max(zero, lv), L::mul(lv, xv)), log1p_unit(e));
    loss = L::zero_outside(mk, loss);
    L::store_part(g + j, mk, L::mul(vs, L::sub(sigmoid(lv, e), xv)), whole);
    acc0 = L::dadd(acc0, L::low_half(loss));
    acc1 = L::dadd(acc1, L::high_half(loss));
  }
  return L::dsum(L::dadd(acc0, acc1));
}
