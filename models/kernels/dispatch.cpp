// Run-time choice between the AVX-512, AVX2+FMA and generic builds of every kernel, capped by
// AR_KERNEL_ISA (isa.h).
#include "models/kernels/builds.h"
#include "models/kernels/dense.h"
#include "models/kernels/fast_tanh.h"
#include "models/kernels/mc_head.h"
#include "models/kernels/optim.h"
#include "models/kernels/small_mlp.h"

#include "models/kernels/isa.h"

#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

namespace ar::kernels {

namespace {
constexpr int kGeneric = 0, kAvx2 = 1, kAvx512 = 2, kAuto = 3;

int parse_cap(const char* v) {
  if (v == nullptr || std::strcmp(v, "auto") == 0 || std::strcmp(v, "") == 0) return kAuto;
  if (std::strcmp(v, "avx512") == 0) return kAvx512;
  if (std::strcmp(v, "avx2") == 0) return kAvx2;
  if (std::strcmp(v, "generic") == 0) return kGeneric;
  throw std::invalid_argument(std::string("AR_KERNEL_ISA='") + v +
                              "' is invalid; expected auto, avx512, avx2 or generic");
}

// Read once: a kernel must not change builds in the middle of a run.
int isa_cap() {
  static const int cap = parse_cap(std::getenv("AR_KERNEL_ISA"));
  return cap;
}
}  // namespace

bool cpu_has_avx2_fma() {
  static const bool yes = isa_cap() >= kAvx2 && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
}

bool cpu_has_avx512() {
  static const bool yes =
      isa_cap() >= kAvx512 && cpu_has_avx2_fma() && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl");
  return yes;
}

const char* active_isa() { return cpu_has_avx512() ? "avx512" : cpu_has_avx2_fma() ? "avx2" : "generic"; }

void configure_isa() {
  const int cap = isa_cap();
  // libtorch 1.13 picks AVX2 on an AVX-512 CPU unless told otherwise: only lower it, never raise
  // it (avx512 leaves libtorch's default; avx2 is set only where the CPU can run it).
  if (cap == kAuto || cap == kAvx512 || std::getenv("ATEN_CPU_CAPABILITY") != nullptr) return;
  if (cap == kAvx2 && !cpu_has_avx2_fma()) return;
  setenv("ATEN_CPU_CAPABILITY", cap == kAvx2 ? "avx2" : "default", 0);
}

void fast_tanh(const float* in, float* out, int64_t n) {
  (cpu_has_avx2_fma() ? tanh_avx2 : tanh_generic)(in, out, static_cast<long>(n));
}

void mc_dropout_head(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                     const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                     const float* mask_last, const float* b_out, int64_t out_dim, float* out) {
  (cpu_has_avx512() ? mc_head_avx512 : cpu_has_avx2_fma() ? mc_head_avx2 : mc_head_generic)(base, a0, b_rows, h, w1t, drop_idx, drop_off, k_samples,
                                                        w_out, mask_last, b_out, out_dim, out);
}

void small_mlp_forward(const float* x, int64_t k, int64_t b, int64_t x_k_stride, const DenseLayer* layers,
                       int64_t n_layers, const float* const* masks, float* out) {
  ++small_mlp_calls();
  (cpu_has_avx2_fma() ? small_mlp_avx2 : small_mlp_generic)(x, k, b, x_k_stride, layers, n_layers, masks, out);
}

int64_t& small_mlp_calls() {
  thread_local int64_t calls = 0;
  return calls;
}

bool dense_affine_takes(int64_t out) { return cpu_has_avx512() && out > 0 && out % 16 == 0; }

bool dense_affine(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias, int64_t out, float* y) {
  if (!dense_affine_takes(out)) return false;
  dense_affine_avx512(x, rows, in, wt, bias, out, y);
  return true;
}

namespace {
// The fused builds use FMA instructions whatever AR_KERNEL_ISA says: they follow libtorch's
// kernels, not ours, and libtorch runs its AVX2 ones only on a CPU with FMA.
void require_fma(bool fused, const char* who) {
  if (fused && !(__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))) {
    throw std::logic_error(std::string(who) + ": fused = true needs a CPU with AVX2 and FMA");
  }
}
}  // namespace

void adam_step(float* param, float* exp_avg, float* exp_avg_sq, const float* grad, int64_t n, const AdamScalars& s,
               bool fused) {
  require_fma(fused, "kernels::adam_step");
  (fused ? adam_step_fma : adam_step_plain)(param, exp_avg, exp_avg_sq, grad, n, s);
}

void soft_update(float* target, const float* source, int64_t n, float keep, float tau, bool fused) {
  require_fma(fused, "kernels::soft_update");
  (fused ? soft_update_fma : soft_update_plain)(target, source, n, keep, tau);
}

void tanh_backward(float* dz, const float* dh, const float* act, int64_t n, bool fused) {
  require_fma(fused, "kernels::tanh_backward");
  (fused ? tanh_backward_fma : tanh_backward_plain)(dz, dh, act, n);
}

const char* fast_tanh_isa() { return cpu_has_avx2_fma() ? "avx2" : "generic"; }

}  // namespace ar::kernels
