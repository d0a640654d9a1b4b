// Body of the MC-dropout head kernel, included by mc_head_avx512.cpp, mc_head_avx2.cpp and
// mc_head_generic.cpp (see mc_head.h for the contract). Internal linkage only, so the two builds never merge at link time.
// The inner loops run over one contiguous hidden row and have no branches: the compiler
// vectorises them.
#include "models/kernels/buffer.inc"
#include "models/kernels/tanh_kernel.inc"

#include <cstddef>
#include <cstring>
#include <cstdint>

namespace {

// Eight partial sums so that the vectoriser may keep them in one register (a plain running sum
// would need -ffast-math to be reordered).
inline float dot(const float* __restrict x, const float* __restrict y, int64_t n) {
  float part[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int64_t j = 0;
  for (; j + 8 <= n; j += 8) {
    for (int l = 0; l < 8; ++l) part[l] += x[j + l] * y[j + l];
  }
  float s = ((part[0] + part[4]) + (part[1] + part[5])) + ((part[2] + part[6]) + (part[3] + part[7]));
  for (; j < n; ++j) s += x[j] * y[j];
  return s;
}

// y -= c * x over n floats. Restrict parameters (not locals) are what GCC trusts when it decides
// that y and x do not overlap; without them it ran the scalar fallback of the loop.
inline void sub_scaled(float* __restrict y, const float* __restrict x, float c, int64_t n) {
  for (int64_t j = 0; j < n; ++j) y[j] -= c * x[j];
}

inline void mul_into(float* __restrict d, const float* __restrict x, const float* __restrict y, int64_t n) {
  for (int64_t j = 0; j < n; ++j) d[j] = x[j] * y[j];
}

// Hidden units per register block: 8 AVX2 registers (of 16), 4 AVX-512 ones (128 ran slower).
constexpr int64_t kChunk = 64;

inline float dot_chunk(const float* __restrict x, const float* __restrict y) {
  float part[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  for (int64_t j = 0; j < kChunk; j += 8) {
    for (int l = 0; l < 8; ++l) part[l] += x[j + l] * y[j + l];
  }
  return ((part[0] + part[4]) + (part[1] + part[5])) + ((part[2] + part[6]) + (part[3] + part[7]));
}

// kRows rows of one sample: hidden units in blocks of kChunk, carried from the base value through
// the dropped-unit corrections and the tanh to the output dot products (in registers where they
// fit: one AVX2 row, four AVX-512 rows; the rest spill to the stack, which stays in L1). Each row
// gets exactly the operations, in the same order, that it gets alone (kRows = 1); several rows
// give the core independent chains to overlap (the corrections are one dependent chain of nd
// multiply-adds per block, the tanh a chain ending in a division) and share each loaded row of
// W1 between them.
template <int64_t kRows>
inline void head_rows_blocked(const float* __restrict base_b, const float* __restrict a0_b, int64_t h,
                              const float* __restrict w1t, const int32_t* __restrict dk, int64_t nd,
                              const float* __restrict wm, int64_t out_dim, float* __restrict sums) {
  for (int64_t o = 0; o < kRows * out_dim; ++o) sums[o] = 0.0f;
  for (int64_t j0 = 0; j0 < h; j0 += kChunk) {
    float t[kRows][kChunk];
    for (int64_t r = 0; r < kRows; ++r) {
      for (int64_t l = 0; l < kChunk; ++l) t[r][l] = base_b[r * h + j0 + l];
    }
    for (int64_t i = 0; i < nd; ++i) {
      const float* __restrict w = w1t + static_cast<int64_t>(dk[i]) * h + j0;
      for (int64_t r = 0; r < kRows; ++r) {
        const float c = a0_b[r * h + dk[i]];
        for (int64_t l = 0; l < kChunk; ++l) t[r][l] -= c * w[l];
      }
    }
    for (int64_t r = 0; r < kRows; ++r) {
      for (int64_t l = 0; l < kChunk; ++l) t[r][l] = tanh_one(t[r][l]);
    }
    for (int64_t o = 0; o < out_dim; ++o) {
      for (int64_t r = 0; r < kRows; ++r) sums[r * out_dim + o] += dot_chunk(t[r], wm + o * h + j0);
    }
  }
}

// The last 1..kRows-1 rows of a sample as one block.
template <int64_t kRows>
inline void head_tail_blocked(int64_t left, const float* __restrict base_b, const float* __restrict a0_b, int64_t h,
                              const float* __restrict w1t, const int32_t* __restrict dk, int64_t nd,
                              const float* __restrict wm, int64_t out_dim, float* __restrict sums) {
  if constexpr (kRows > 1) {
    if (left == kRows - 1) {
      head_rows_blocked<kRows - 1>(base_b, a0_b, h, w1t, dk, nd, wm, out_dim, sums);
    } else {
      head_tail_blocked<kRows - 1>(left, base_b, a0_b, h, w1t, dk, nd, wm, out_dim, sums);
    }
  }
}

// Rows per block of the blocked path, the fastest of 1-8 at V's shapes (BM_KernelMcHead: 64 rows,
// H = 256, K = 10). AVX-512: 6 (61.6 us against 74.9 one row at a time and 68.8 for 4; 7 and 8
// spill too much); AVX2: 3 (144 us against 162 one at a time). The generic build keeps one.
#if defined(__AVX512F__)
constexpr int64_t kRowBlock = 6;
#elif defined(__AVX2__)
constexpr int64_t kRowBlock = 3;
#else
constexpr int64_t kRowBlock = 1;
#endif

void mc_head_impl(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                  const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                  const float* mask_last, const float* b_out, int64_t out_dim, float* out) {
  Buffer<float> acc(static_cast<size_t>(h));
  Buffer<float> wm(static_cast<size_t>(out_dim * h));
  Buffer<float> sums(static_cast<size_t>(kRowBlock * out_dim));
  float* a = acc.data();
  const bool blocked = h % kChunk == 0;
  for (int64_t k = 0; k < k_samples; ++k) {
    // Output weights with sample k's last mask folded in: wm[o, j] = w_out[o, j] * mask[k, j].
    const float* m = mask_last + k * h;
    for (int64_t o = 0; o < out_dim; ++o) mul_into(wm.data() + o * h, w_out + o * h, m, h);
    const int32_t* dk = drop_idx + drop_off[k];
    const int64_t nd = drop_off[k + 1] - drop_off[k];
    int64_t b = 0;
    if (blocked) {
      // Rows b..b+n-1 are adjacent in base, a0 and out.
      const auto finish = [&](int64_t n) {
        float* o_kb = out + (k * b_rows + b) * out_dim;
        for (int64_t o = 0; o < n * out_dim; ++o) o_kb[o] = sums[o] + b_out[o % out_dim];
      };
      for (; b + kRowBlock <= b_rows; b += kRowBlock) {
        head_rows_blocked<kRowBlock>(base + b * h, a0 + b * h, h, w1t, dk, nd, wm.data(), out_dim, sums.data());
        finish(kRowBlock);
      }
      if (b < b_rows) {
        const int64_t left = b_rows - b;
        head_tail_blocked<kRowBlock>(left, base + b * h, a0 + b * h, h, w1t, dk, nd, wm.data(), out_dim, sums.data());
        finish(left);
      }
      continue;
    }
    for (; b < b_rows; ++b) {
      const float* a0_b = a0 + b * h;
      float* o_kb = out + (k * b_rows + b) * out_dim;
      std::memcpy(a, base + b * h, static_cast<size_t>(h) * sizeof(float));
      // Remove the dropped units' contributions: W (m * x) = W x - W[:, D] x[D] (scale folded in a0).
      for (int64_t i = 0; i < nd; ++i) sub_scaled(a, w1t + static_cast<int64_t>(dk[i]) * h, a0_b[dk[i]], h);
      tanh_loop_inplace(a, static_cast<long>(h));
      for (int64_t o = 0; o < out_dim; ++o) o_kb[o] = dot(a, wm.data() + o * h, h) + b_out[o];
    }
  }
}

}  // namespace
