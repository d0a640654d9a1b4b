#pragma once
/// \file
/// The optimizer's element-wise updates in one pass over flat float32 vectors, torch-free,
/// rounding exactly as the libtorch ops they replace. ar::Adam's step was eight element-wise
/// torch ops over its buffers and a soft target update two per parameter tensor; each op is one
/// pass over memory and a few microseconds of dispatch.
///
/// libtorch's AVX2 and AVX-512 kernels compute `a + s * b` (add with alpha, addcmul) as one
/// multiply-add and its default kernels as a rounded product and a rounded sum, so each function
/// takes `fused`: true to round like the former (needs a CPU with FMA), false like the latter.
/// ar::torch_kernels_fuse_multiply_add() says which one libtorch runs.

#include <cstdint>

namespace ar::kernels {

/// The scalars of one Adam step, rounded to float as libtorch rounds a double scalar for a
/// float tensor.
struct AdamScalars {
  float beta1, one_minus_beta1;  // exp_avg.mul_(beta1).add_(grad, 1 - beta1)
  float beta2, one_minus_beta2;  // exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1 - beta2)
  float bias2_sqrt, eps;         // denom = exp_avg_sq.sqrt() / sqrt(1 - beta2^t) + eps
  float step_size;               // param.addcdiv_(exp_avg, denom, -lr / (1 - beta1^t))
};

/// One Adam step (no weight decay, no AMSGrad) over n elements, in place on param, exp_avg and
/// exp_avg_sq; grad is read only. Equals torch::optim::Adam's sequence of ops bit for bit.
void adam_step(float* param, float* exp_avg, float* exp_avg_sq, const float* grad, int64_t n, const AdamScalars& s,
               bool fused);

/// target = target * keep + source * tau over n elements (keep = float(1 - tau), tau as float),
/// bit for bit target.mul_(1 - tau).add_(source, tau).
void soft_update(float* target, const float* source, int64_t n, float keep, float tau, bool fused);

/// dz = dh * (1 - act * act) over n elements (tanh's derivative from its output), bit for bit
/// torch::tanh_backward(dh, act): its AVX2/AVX-512 kernels fuse 1 - act * act into one
/// multiply-add, its default kernels do not. dz may alias dh.
void tanh_backward(float* dz, const float* dh, const float* act, int64_t n, bool fused);

}  // namespace ar::kernels
