// Body of the optimizer kernels (optim.h), included by optim_fma.cpp with AR_OPTIM_FMA 1 and
// optim_plain.cpp with 0. Both are compiled with -ffp-contract=off, so every multiply-add here
// is the one written: __builtin_fmaf where libtorch's vector kernels fuse, none elsewhere.
#include "models/kernels/optim.h"

#include <cstdint>

#if AR_OPTIM_FMA
#define AR_MADD(a, b, c) __builtin_fmaf((a), (b), (c))
#else
#define AR_MADD(a, b, c) ((a) * (b) + (c))
#endif

namespace {

inline void adam_impl(float* __restrict p, float* __restrict m, float* __restrict v, const float* __restrict g,
                      int64_t n, const ar::kernels::AdamScalars& s) {
  const float b1 = s.beta1, c1 = s.one_minus_beta1, b2 = s.beta2, c2 = s.one_minus_beta2;
  const float bs = s.bias2_sqrt, eps = s.eps, step = s.step_size;
  for (int64_t i = 0; i < n; ++i) {
    const float gi = g[i];
    // add_(grad, alpha): self + alpha * other.
    const float mi = AR_MADD(gi, c1, m[i] * b1);
    // addcmul_(t1, t2, value): self + (value * t1) * t2.
    const float vi = AR_MADD(c2 * gi, gi, v[i] * b2);
    // sqrt, the division by a scalar, then + eps (alpha 1: the product is exact, fused or not).
    const float denom = __builtin_sqrtf(vi) / bs + eps;
    // addcdiv_(t1, t2, value): self + (value * t1) / t2, no product to fuse with the sum.
    p[i] = p[i] + (step * mi) / denom;
    m[i] = mi;
    v[i] = vi;
  }
}

inline void tanh_backward_impl(float* dz, const float* dh, const float* __restrict act, int64_t n) {
  for (int64_t i = 0; i < n; ++i) dz[i] = dh[i] * AR_MADD(-act[i], act[i], 1.0f);
}

inline void soft_update_impl(float* __restrict t, const float* __restrict s, int64_t n, float keep, float tau) {
  for (int64_t i = 0; i < n; ++i) t[i] = AR_MADD(s[i], tau, t[i] * keep);
}

}  // namespace
