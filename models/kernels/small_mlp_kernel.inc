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

// The width a layer `out` wide is computed at: up to 4 as it is, above that the next multiple
// of 8, so that every width from 4 to 64 takes a vector path (Acrobot's 6-wide f output ran the
// scalar loop: 14% of a Dyna-Q Acrobot step). The padding columns have zero weights and bias
// and their results are dropped. The vector paths sum each output's products in input order,
// one multiply-add per product in the avx2 build (test SmallMlp.VectorPathsSumInOrder); the
// scalar loop, which rows beyond the last full group of kRows and widths 1-3 still take, rounds
// as the compiler's vectorisation of it does. Widths 1-4, 8, 16 and 32 run exactly as before the
// padding existed, so the runs of those nets (CartPole's f and r) are the same bits.
inline int64_t padded_width(int64_t out) { return out <= 4 ? out : (out + 7) / 8 * 8; }

// y = x W^T + b over `rows` rows with W given transposed and padded, wt [in, out_p] and bias
// [out_p] (out_p = padded_width(out)), y [rows, out]. `scratch` holds rows x out_p floats when
// out_p != out.
inline void affine(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias, int64_t out,
                   float* y, float* scratch) {
  const int64_t out_p = padded_width(out);
  float* dst = out_p == out ? y : scratch;
  switch (out_p) {
    case 4: affine_rows_vec<v4f, 4, 1, 4>(x, rows, in, wt, bias, dst); break;
    case 8: affine_rows_vec<v8f, 8, 1, 4>(x, rows, in, wt, bias, dst); break;
    case 16: affine_rows_vec<v8f, 8, 2, 2>(x, rows, in, wt, bias, dst); break;
    case 24: affine_rows_vec<v8f, 8, 3, 2>(x, rows, in, wt, bias, dst); break;
    case 32: affine_rows_vec<v8f, 8, 4, 2>(x, rows, in, wt, bias, dst); break;
    case 40: affine_rows_vec<v8f, 8, 5, 1>(x, rows, in, wt, bias, dst); break;
    case 48: affine_rows_vec<v8f, 8, 6, 1>(x, rows, in, wt, bias, dst); break;
    case 56: affine_rows_vec<v8f, 8, 7, 1>(x, rows, in, wt, bias, dst); break;
    case 64: affine_rows_vec<v8f, 8, 8, 1>(x, rows, in, wt, bias, dst); break;
    default: affine_rows(x, rows, in, wt, bias, out_p, dst); break;
  }
  if (dst == y) return;
  for (int64_t r = 0; r < rows; ++r) std::memcpy(y + r * out, dst + r * out_p, static_cast<size_t>(out) * sizeof(float));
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
  thread_local Buffer<float> wt, buf_a, buf_b, scratch;
  int64_t wt_size = 0, widest = 1;
  for (int64_t l = 0; l < n_layers; ++l) {
    const int64_t out_p = padded_width(layers[l].out);
    wt_size += (layers[l].in + 1) * out_p;
    widest = out_p > widest ? out_p : widest;
  }
  wt.reserve(static_cast<size_t>(wt_size));
  Buffer<const float*> wts_buf(static_cast<size_t>(n_layers)), biases_buf(static_cast<size_t>(n_layers));
  const float** wts = wts_buf.data();
  const float** biases = biases_buf.data();
  float* dst = wt.data();
  for (int64_t l = 0; l < n_layers; ++l) {
    // Transposed to [in, out_p], then the bias [out_p]; padding columns zero.
    const ar::kernels::DenseLayer& L = layers[l];
    const int64_t out_p = padded_width(L.out);
    std::memset(dst, 0, static_cast<size_t>((L.in + 1) * out_p) * sizeof(float));
    for (int64_t o = 0; o < L.out; ++o) {
      for (int64_t j = 0; j < L.in; ++j) dst[j * out_p + o] = L.weight[o * L.in + j];
    }
    std::memcpy(dst + L.in * out_p, L.bias, static_cast<size_t>(L.out) * sizeof(float));
    wts[l] = dst;
    biases[l] = dst + L.in * out_p;
    dst += (L.in + 1) * out_p;
  }
  const int64_t rows = k * b;
  const ar::kernels::DenseLayer& first = layers[0];
  scratch.reserve(static_cast<size_t>(rows * widest));
  if (n_layers == 1) {
    for (int64_t s = 0; s < k; ++s) {
      affine(x + s * x_k_stride, b, first.in, wts[0], biases[0], first.out, out + s * b * first.out, scratch.data());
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
    affine(x, b, first.in, wts[0], biases[0], w0, h, scratch.data());
    tanh_loop_inplace(h, static_cast<long>(b * w0));
    for (int64_t s = 1; s < k; ++s) std::memcpy(h + s * b * w0, h, static_cast<size_t>(b * w0) * sizeof(float));
  } else {
    for (int64_t s = 0; s < k; ++s) affine(x + s * x_k_stride, b, first.in, wts[0], biases[0], w0, h + s * b * w0, scratch.data());
    tanh_loop_inplace(h, static_cast<long>(rows * w0));
  }
  if (masks != nullptr) apply_mask(h, k, b, w0, masks[0]);
  for (int64_t l = 1; l < n_layers; ++l) {
    const ar::kernels::DenseLayer& L = layers[l];
    const bool last = l == n_layers - 1;
    float* y = last ? out : next;
    affine(h, rows, L.in, wts[l], biases[l], L.out, y, scratch.data());
    if (last) break;
    tanh_loop_inplace(y, static_cast<long>(rows * L.out));
    if (masks != nullptr) apply_mask(y, k, b, L.out, masks[l]);
    float* const t = h;
    h = next;
    next = t;
  }
}

}  // namespace
