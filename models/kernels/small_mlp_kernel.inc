// Body of the small-MLP kernel, included by small_mlp_avx2.cpp and small_mlp_generic.cpp (see
// small_mlp.h for the contract). Internal linkage only, so the two builds never merge.
#include "models/kernels/small_mlp.h"
#include "models/kernels/buffer.inc"
#include "models/kernels/tanh_kernel.inc"

#include <cstdint>
#include <cstring>

namespace {

// y[r, :] = W x[r, :] + b over `rows` rows, W given transposed ([in, out]) so that the inner
// loop runs over the outputs: one vector for an 8-wide layer, no horizontal sums.
inline void affine_rows(const float* __restrict x, int64_t rows, int64_t in, const float* __restrict wt,
                        const float* __restrict bias, int64_t out, float* __restrict y) {
  for (int64_t r = 0; r < rows; ++r) {
    float* __restrict yr = y + r * out;
    const float* __restrict xr = x + r * in;
    for (int64_t o = 0; o < out; ++o) yr[o] = bias[o];
    for (int64_t j = 0; j < in; ++j) {
      const float c = xr[j];
      const float* __restrict w = wt + j * out;
      for (int64_t o = 0; o < out; ++o) yr[o] += c * w[o];
    }
  }
}

// GCC vector types: one AVX register in the avx2 build, two SSE registers in the generic one.
// Loads and stores go through memcpy: no alignment is assumed.
typedef float v8f __attribute__((vector_size(32)));
typedef float v4f __attribute__((vector_size(16)));

template <typename V>
inline V load(const float* p) {
  V v;
  std::memcpy(&v, p, sizeof(V));
  return v;
}
template <typename V>
inline void store(float* p, const V& v) {
  std::memcpy(p, &v, sizeof(V));
}

// The same for widths of kVec x kVecs: the outputs stay in registers across the inputs, and
// kRows rows go together. One row alone is a chain of dependent multiply-adds (an 8-wide layer
// is one register); left to itself the vectoriser shuffled across rows and spilled.
template <typename V, int64_t kVec, int64_t kVecs, int64_t kRows>
inline void affine_rows_vec(const float* __restrict x, int64_t rows, int64_t in, const float* __restrict wt,
                            const float* __restrict bias, float* __restrict y) {
  constexpr int64_t kOut = kVec * kVecs;
  V b[kVecs];
  for (int64_t v = 0; v < kVecs; ++v) b[v] = load<V>(bias + v * kVec);
  int64_t r = 0;
  for (; r + kRows <= rows; r += kRows) {
    V acc[kRows][kVecs];
    for (int64_t q = 0; q < kRows; ++q) {
      for (int64_t v = 0; v < kVecs; ++v) acc[q][v] = b[v];
    }
    for (int64_t j = 0; j < in; ++j) {
      V w[kVecs];
      for (int64_t v = 0; v < kVecs; ++v) w[v] = load<V>(wt + j * kOut + v * kVec);
      for (int64_t q = 0; q < kRows; ++q) {
        const float c = x[(r + q) * in + j];
        for (int64_t v = 0; v < kVecs; ++v) acc[q][v] += c * w[v];
      }
    }
    for (int64_t q = 0; q < kRows; ++q) {
      for (int64_t v = 0; v < kVecs; ++v) store(y + (r + q) * kOut + v * kVec, acc[q][v]);
    }
  }
  if (r < rows) affine_rows(x + r * in, rows - r, in, wt, bias, kOut, y + r * kOut);
}

inline void affine(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias, int64_t out, float* y) {
  switch (out) {
    case 4: return affine_rows_vec<v4f, 4, 1, 4>(x, rows, in, wt, bias, y);
    case 8: return affine_rows_vec<v8f, 8, 1, 4>(x, rows, in, wt, bias, y);
    case 16: return affine_rows_vec<v8f, 8, 2, 2>(x, rows, in, wt, bias, y);
    case 32: return affine_rows_vec<v8f, 8, 4, 2>(x, rows, in, wt, bias, y);
    default: return affine_rows(x, rows, in, wt, bias, out, y);
  }
}

// h[k, b, :] *= mask[k, :] for every sample k of `b` rows each.
inline void apply_mask(float* __restrict h, int64_t k, int64_t b, int64_t width, const float* __restrict mask) {
  for (int64_t s = 0; s < k; ++s) {
    const float* __restrict m = mask + s * width;
    for (int64_t r = 0; r < b; ++r) {
      float* __restrict row = h + (s * b + r) * width;
      for (int64_t j = 0; j < width; ++j) row[j] *= m[j];
    }
  }
}

void small_mlp_impl(const float* x, int64_t k, int64_t b, int64_t x_k_stride, const ar::kernels::DenseLayer* layers,
                    int64_t n_layers, const float* const* masks, float* out) {
  // Buffers reused across calls on a thread: the rollout calls this every step.
  thread_local Buffer<float> wt, buf_a, buf_b;
  int64_t wt_size = 0, widest = 1;
  for (int64_t l = 0; l < n_layers; ++l) {
    wt_size += layers[l].in * layers[l].out;
    widest = layers[l].out > widest ? layers[l].out : widest;
  }
  wt.reserve(static_cast<size_t>(wt_size));
  Buffer<const float*> wts_buf(static_cast<size_t>(n_layers));
  const float** wts = wts_buf.data();
  float* dst = wt.data();
  for (int64_t l = 0; l < n_layers; ++l) {
    const ar::kernels::DenseLayer& L = layers[l];
    for (int64_t o = 0; o < L.out; ++o) {
      for (int64_t j = 0; j < L.in; ++j) dst[j * L.out + o] = L.weight[o * L.in + j];
    }
    wts[l] = dst;
    dst += L.in * L.out;
  }
  const int64_t rows = k * b;
  const ar::kernels::DenseLayer& first = layers[0];
  if (n_layers == 1) {
    for (int64_t s = 0; s < k; ++s) {
      affine(x + s * x_k_stride, b, first.in, wts[0], first.bias, first.out, out + s * b * first.out);
    }
    return;
  }
  buf_a.reserve(static_cast<size_t>(rows * widest));
  buf_b.reserve(static_cast<size_t>(rows * widest));
  float* h = buf_a.data();
  float* next = buf_b.data();
  const int64_t w0 = first.out;
  if (x_k_stride == 0) {
    // One input for all samples: the first layer (before its mask) once, then K copies.
    affine(x, b, first.in, wts[0], first.bias, w0, h);
    tanh_loop_inplace(h, static_cast<long>(b * w0));
    for (int64_t s = 1; s < k; ++s) std::memcpy(h + s * b * w0, h, static_cast<size_t>(b * w0) * sizeof(float));
  } else {
    for (int64_t s = 0; s < k; ++s) affine(x + s * x_k_stride, b, first.in, wts[0], first.bias, w0, h + s * b * w0);
    tanh_loop_inplace(h, static_cast<long>(rows * w0));
  }
  if (masks != nullptr) apply_mask(h, k, b, w0, masks[0]);
  for (int64_t l = 1; l < n_layers; ++l) {
    const ar::kernels::DenseLayer& L = layers[l];
    const bool last = l == n_layers - 1;
    float* y = last ? out : next;
    affine(h, rows, L.in, wts[l], L.bias, L.out, y);
    if (last) break;
    tanh_loop_inplace(y, static_cast<long>(rows * L.out));
    if (masks != nullptr) apply_mask(y, k, b, L.out, masks[l]);
    float* const t = h;
    h = next;
    next = t;
  }
}

}  // namespace
