// The MC-dropout head kernel, avx512 build (compiled with -mavx512f -mavx512vl -mfma and 512-bit
// vectors; used only when the CPU has AVX-512F and VL).
#include "models/kernels/builds.h"
#include "models/kernels/mc_head_kernel.inc"

namespace ar::kernels {
void mc_head_avx512(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                    const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                    const float* mask_last, const float* b_out, int64_t out_dim, float* out) {
  mc_head_impl(base, a0, b_rows, h, w1t, drop_idx, drop_off, k_samples, w_out, mask_last, b_out, out_dim, out);
}
}  // namespace ar::kernels
