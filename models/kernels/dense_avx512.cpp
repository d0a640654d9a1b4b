// The dense affine kernel, avx512 build only (compiled with -mavx512f -mavx512vl -mfma; called
// only when the CPU has AVX-512F and VL, see dispatch.cpp). Register blocks of 4 rows x 64
// columns (16 zmm accumulators): per input unit 4 weight loads and 4 broadcasts feed 16 FMAs.
#include "models/kernels/builds.h"

#include <cstring>

namespace {

typedef float v16f __attribute__((vector_size(64)));

inline v16f load16(const float* p) {
  v16f v;
  std::memcpy(&v, p, sizeof(v));
  return v;
}
inline void store16(float* p, const v16f& v) { std::memcpy(p, &v, sizeof(v)); }

template <int64_t kRows, int64_t kVecs>
inline void block(const float* __restrict x, int64_t in, const float* __restrict wt, int64_t out,
                  const float* __restrict bias, float* __restrict y, int64_t r0, int64_t c0) {
  v16f acc[kRows][kVecs];
  for (int64_t c = 0; c < kVecs; ++c) {
    const v16f b = bias != nullptr ? load16(bias + c0 + 16 * c) : v16f{};
    for (int64_t r = 0; r < kRows; ++r) acc[r][c] = b;
  }
  for (int64_t i = 0; i < in; ++i) {
    v16f w[kVecs];
    for (int64_t c = 0; c < kVecs; ++c) w[c] = load16(wt + i * out + c0 + 16 * c);
    for (int64_t r = 0; r < kRows; ++r) {
      const float a = x[(r0 + r) * in + i];
      for (int64_t c = 0; c < kVecs; ++c) acc[r][c] += a * w[c];
    }
  }
  for (int64_t r = 0; r < kRows; ++r) {
    for (int64_t c = 0; c < kVecs; ++c) store16(y + (r0 + r) * out + c0 + 16 * c, acc[r][c]);
  }
}

template <int64_t kVecs>
inline void column_block(const float* x, int64_t rows, int64_t in, const float* wt, int64_t out, const float* bias,
                         float* y, int64_t c0) {
  int64_t r0 = 0;
  for (; r0 + 4 <= rows; r0 += 4) block<4, kVecs>(x, in, wt, out, bias, y, r0, c0);
  for (; r0 < rows; ++r0) block<1, kVecs>(x, in, wt, out, bias, y, r0, c0);
}

}  // namespace

namespace ar::kernels {
void dense_affine_avx512(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias, int64_t out,
                         float* y) {
  int64_t c0 = 0;
  for (; c0 + 64 <= out; c0 += 64) column_block<4>(x, rows, in, wt, out, bias, y, c0);
  for (; c0 + 16 <= out; c0 += 16) column_block<1>(x, rows, in, wt, out, bias, y, c0);
}
}  // namespace ar::kernels
