// The tanh kernel for CPUs with AVX2 and FMA (compiled with -mavx2 -mfma; called only when the
// CPU reports both, see dispatch.cpp).
#include "models/kernels/builds.h"
#include "models/kernels/tanh_kernel.inc"

namespace ar::kernels {
void tanh_avx2(const float* in, float* out, long n) {
  if (in == out) {
    tanh_loop_inplace(out, n);
  } else {
    tanh_loop(in, out, n);
  }
}
}  // namespace ar::kernels
