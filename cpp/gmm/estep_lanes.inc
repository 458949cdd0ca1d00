// The E-step row epilogue of kernel.cpp, written once against the lane type L
// (common/lanes.hpp) and included there once per instruction set, inside a
// namespace and a `#pragma GCC target` region. Not a header: no include guard.

// e^x for x <= 709 (NaN propagates): x = n ln2 + r, |r| <= ln2/2, e^r by
// its degree-13 Taylor polynomial (truncation below 5e-18), scaled by 2^n.
// Below -708 (where e^x is subnormal) the result is 0: producing subnormals
// costs a micro-code assist per lane, and these terms cannot change a sum
// that holds e^0 = 1.
inline L::V exp(L::V x) {
  const L::C normal = L::not_less(x, L::set1(-708.0));
  x = L::max(L::set1(-708.0), x);  // second operand: NaN passes
  x = L::min(L::set1(709.0), x);
  const L::V n = L::round(L::mul(x, L::set1(1.4426950408889634074)));
  L::V r = L::fnmadd(n, L::set1(6.93147180369123816490e-01), x);
  r = L::fnmadd(n, L::set1(1.90821492927058770002e-10), r);
  L::V p = L::set1(kExpTaylor13[0]);
#pragma GCC unroll 14
  for (int i = 1; i < 14; ++i) p = L::fmadd(p, r, L::set1(kExpTaylor13[i]));
  return L::times_pow2_where(normal, p, n);
}

// One row of the epilogue (see estep_rows); false when the row's maximum is
// not finite, with the row left for the scalar code (the affine step done).
bool estep_row(double* o, std::ptrdiff_t K, const double* c, const double* ld, const double* lw,
               double cst, int mode, double& lse) {
  const L::V half = L::set1(-0.5), vcst = L::set1(cst);
  L::V vmax = L::set1(-std::numeric_limits<double>::infinity());
  for (std::ptrdiff_t k = 0; k < K; k += L::kLanes) {
    const L::M msk = L::first(K - k);
    const bool whole = K - k >= L::kLanes;
    L::V v = L::load_part(o + k, msk, whole);
    if (c) {
      // -0.5 (o + c) - cst - ld + lw, left to right.
      v = L::mul(L::add(v, L::load_part(c + k, msk, whole)), half);
      v = L::sub(v, vcst);
      v = L::sub(v, L::load_part(ld + k, msk, whole));
      v = L::add(v, L::load_part(lw + k, msk, whole));
      L::store_part(o + k, msk, v, whole);
    }
    vmax = L::max_where(vmax, msk, v);
  }
  const double m = L::reduce_max(vmax);
  if (!std::isfinite(m)) return false;
  const L::V vm = L::set1(m);
  L::V acc = L::zero();
  for (std::ptrdiff_t k = 0; k < K; k += L::kLanes) {
    const L::M msk = L::first(K - k);
    const bool whole = K - k >= L::kLanes;
    const L::V e = exp(L::sub(L::load_part(o + k, msk, whole), vm));
    acc = L::add_where(acc, msk, e);
    if (mode == 2) L::store_part(o + k, msk, e, whole);
  }
  const double sum = L::reduce_add(acc);
  const double s = m + std::log(sum);
  lse = s;
  if (mode == 1) {
    const L::V vs = L::set1(s);
    for (std::ptrdiff_t k = 0; k < K; k += L::kLanes) {
      const L::M msk = L::first(K - k);
      const bool whole = K - k >= L::kLanes;
      L::store_part(o + k, msk, L::sub(L::load_part(o + k, msk, whole), vs), whole);
    }
  } else if (mode == 2) {
    // r = e^(o - m) / sum; below e^-690 (about 2.3e-300) set to zero, as
    // the scalar code does with o - lse < -690.
    const L::V inv = L::set1(1.0 / sum), tiny = L::set1(std::exp(-690.0));
    for (std::ptrdiff_t k = 0; k < K; k += L::kLanes) {
      const L::M msk = L::first(K - k);
      const bool whole = K - k >= L::kLanes;
      L::store_part(o + k, msk,
                    L::keep_not_less(L::mul(L::load_part(o + k, msk, whole), inv), tiny, msk),
                    whole);
    }
  }
  return true;
}
