// The normalizers' element-wise loops (elementwise.h). Compiled with -ffp-contract=off: a
// product followed by a sum must round twice, as the two torch ops it replaces do.
#include "models/kernels/elementwise.h"

namespace ar::kernels {

void normalize_concat(const Columns* parts, int64_t n_parts, int64_t rows, const float* mean, const float* sd,
                      float* out) {
  int64_t total = 0;
  for (int64_t p = 0; p < n_parts; ++p) total += parts[p].width;
  for (int64_t r = 0; r < rows; ++r) {
    float* o = out + r * total;
    int64_t c = 0;
    for (int64_t p = 0; p < n_parts; ++p) {
      const int64_t w = parts[p].width;
      const float* x = parts[p].data + r * w;
      for (int64_t j = 0; j < w; ++j, ++c) o[c] = (x[j] - mean[c]) / sd[c];
    }
  }
}

void denormalize_add(const float* x, int64_t rows, int64_t d, const float* sd, const float* mean, const float* base,
                     float* out) {
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * d;
    float* o = out + r * d;
    if (base == nullptr) {
      for (int64_t j = 0; j < d; ++j) o[j] = xr[j] * sd[j] + mean[j];
    } else {
      const float* br = base + r * d;
      for (int64_t j = 0; j < d; ++j) o[j] = br[j] + (xr[j] * sd[j] + mean[j]);
    }
  }
}

}  // namespace ar::kernels
