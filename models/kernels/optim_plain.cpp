// The optimizer kernels rounding like libtorch's default (non-AVX) kernels.
#define AR_OPTIM_FMA 0
#include "models/kernels/optim_kernel.inc"

namespace ar::kernels {
void adam_step_plain(float* param, float* exp_avg, float* exp_avg_sq, const float* grad, int64_t n,
                     const AdamScalars& s) {
  adam_impl(param, exp_avg, exp_avg_sq, grad, n, s);
}
void soft_update_plain(float* target, const float* source, int64_t n, float keep, float tau) {
  soft_update_impl(target, source, n, keep, tau);
}
void tanh_backward_plain(float* dz, const float* dh, const float* act, int64_t n) { tanh_backward_impl(dz, dh, act, n); }
}  // namespace ar::kernels
