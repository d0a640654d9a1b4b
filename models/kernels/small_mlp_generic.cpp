// The small-MLP kernel, generic build.
#include "models/kernels/builds.h"
#include "models/kernels/small_mlp_kernel.inc"

namespace ar::kernels {
void small_mlp_generic(const float* x, int64_t k, int64_t b, int64_t x_k_stride, const DenseLayer* layers,
                       int64_t n_layers, const float* const* masks, float* out) {
  small_mlp_impl(x, k, b, x_k_stride, layers, n_layers, masks, out);
}
}  // namespace ar::kernels
