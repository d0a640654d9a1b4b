// The dense affine kernel, avx512 build only (compiled with -mavx512f -mavx512vl -mfma; called
// only when the CPU has AVX-512F and VL, see dispatch.cpp). Register blocks of 8 rows x 32
// columns (16 zmm accumulators): per input unit 2 weight loads and 8 broadcasts feed 16 FMAs.
#include <cstring>

#include "models/kernels/builds.h"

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

// The rows of one column panel in blocks of kRows, the last 1..kRows-1 rows as one smaller block
// (one row alone would load each weight vector for a single FMA). Every row's sum runs over the
// inputs in the same order in any block.
template <int64_t kRows, int64_t kVecs>
inline void tail_block(const float* x, int64_t left, int64_t in, const float* wt, int64_t out,
                       const float* bias, float* y, int64_t r0, int64_t c0) {
  if constexpr (kRows > 1) {
    if (left == kRows - 1) {
      block<kRows - 1, kVecs>(x, in, wt, out, bias, y, r0, c0);
    } else {
      tail_block<kRows - 1, kVecs>(x, left, in, wt, out, bias, y, r0, c0);
    }
  }
}

// Panels of 32 output columns: the panel's weights (in x 32 floats, 32 KB at in = 256) stay in
// the 48 KB L1 while every row block passes over them; 8 rows x 2 vectors are 16 accumulators.
// At V's shared product ([64, 256] x [256, 256]) this ran 223 GFLOP/s against 172 for the 64-column
// panels of 4 rows before (BM_KernelDenseAffine; the core's FMA rate, BM_CoreFmaPeak, 233).
constexpr int64_t kPanelRows = 8, kPanelVecs = 2;

template <int64_t kRows, int64_t kVecs>
inline void column_block(const float* x, int64_t rows, int64_t in, const float* wt, int64_t out,
                         const float* bias, float* y, int64_t c0) {
  int64_t r0 = 0;
  for (; r0 + kRows <= rows; r0 += kRows) block<kRows, kVecs>(x, in, wt, out, bias, y, r0, c0);
  if (r0 < rows) tail_block<kRows, kVecs>(x, rows - r0, in, wt, out, bias, y, r0, c0);
}

}  // namespace

namespace ar::kernels {
void dense_affine_avx512(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias,
                         int64_t out, float* y) {
  int64_t c0 = 0;
  for (; c0 + 16 * kPanelVecs <= out; c0 += 16 * kPanelVecs)
    column_block<kPanelRows, kPanelVecs>(x, rows, in, wt, out, bias, y, c0);
  for (; c0 + 16 <= out; c0 += 16) column_block<4, 1>(x, rows, in, wt, out, bias, y, c0);
}
}  // namespace ar::kernels
