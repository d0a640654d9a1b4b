// The normalizers' element-wise loops (elementwise.h). Compiled with -ffp-contract=off: a
// product followed by a sum must round twice, as the two torch ops it replaces do.
#include "models/kernels/elementwise.h"

#include <stdexcept>
#include <string>
#include <vector>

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

void q_assemble(const float* r, const float* v, const bool* terminal, float gamma, int64_t n, float* out) {
  if (terminal == nullptr) {
    for (int64_t i = 0; i < n; ++i) out[i] = r[i] + gamma * v[i];
    return;
  }
  // v * 0 (not 0): a non-finite v stays NaN, as in torch.
  for (int64_t i = 0; i < n; ++i) out[i] = r[i] + gamma * (v[i] * (terminal[i] ? 0.0f : 1.0f));
}

bool column_sum_takes(int64_t rows, int64_t cols) { return cols > 0 && cols % 32 == 0 && rows >= 1 && rows < 4096; }

void column_sum(const float* x, int64_t rows, int64_t cols, float* out) {
  if (!column_sum_takes(rows, cols)) {
    throw std::invalid_argument("kernels::column_sum: [" + std::to_string(rows) + ", " + std::to_string(cols) +
                                "] is invalid; expected 1 <= rows < 4096 and cols a positive multiple of 32");
  }
  // Three levels: rows < 4096 never fill the 16^3 block a fourth level would take.
  std::vector<float> acc(static_cast<size_t>(3 * cols), 0.0f);
  float* a0 = acc.data();
  float* a1 = a0 + cols;
  float* a2 = a1 + cols;
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * cols;
    for (int64_t c = 0; c < cols; ++c) a0[c] = a0[c] + xr[c];
    if ((r + 1) % 16 != 0) continue;
    for (int64_t c = 0; c < cols; ++c) {
      a1[c] = a1[c] + a0[c];
      a0[c] = 0.0f;
    }
    if ((r + 1) % 256 != 0) continue;
    for (int64_t c = 0; c < cols; ++c) {
      a2[c] = a2[c] + a1[c];
      a1[c] = 0.0f;
    }
  }
  for (int64_t c = 0; c < cols; ++c) out[c] = ((0.0f + a0[c]) + a1[c]) + a2[c];
}

}  // namespace ar::kernels
