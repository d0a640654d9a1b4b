// The tanh kernel for any x86-64 CPU (the compiler's default instruction set, SSE2).
#include "models/kernels/builds.h"
#include "models/kernels/tanh_kernel.inc"

namespace ar::kernels {
void tanh_generic(const float* in, float* out, long n) {
  if (in == out) {
    tanh_loop_inplace(out, n);
  } else {
    tanh_loop(in, out, n);
  }
}
}  // namespace ar::kernels
