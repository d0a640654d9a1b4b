#pragma once
/// \file
/// The normalizers' element-wise arithmetic in host loops, rounding exactly as the libtorch ops
/// they replace (each product and sum rounded on its own: this file is compiled with
/// -ffp-contract=off). For the 8-wide f a normalization was a concatenation and two broadcast
/// ops of a few microseconds of dispatch each around a few hundred flops.

#include <cstdint>

namespace ar::kernels {

/// One input block of normalize_concat: `width` columns of a dense row-major [rows, width] array.
struct Columns {
  const float* data;
  int64_t width;
};

/// out[r, :] = (concat(parts[0][r], parts[1][r], ...) - mean) / sd over `rows` rows; mean and sd
/// have the total width. Bit for bit (torch::cat(parts, -1) - mean) / sd.
void normalize_concat(const Columns* parts, int64_t n_parts, int64_t rows, const float* mean, const float* sd,
                      float* out);

/// out[r, :] = base[r, :] + (x[r, :] * sd + mean) over `rows` rows of width d (base null: no
/// base term). Bit for bit base + (x * sd + mean) in torch. out may alias x or base.
void denormalize_add(const float* x, int64_t rows, int64_t d, const float* sd, const float* mean, const float* base,
                     float* out);

/// Q(s, a) from its parts: out[i] = r[i] + gamma * (v[i] * alive[i]), where alive[i] is 0 for a
/// terminal row and 1 otherwise (terminal null: every row alive), each product and sum rounded
/// on its own. Bit for bit r + gamma * (v * terminal.logical_not().to(kFloat32)) in torch, gamma
/// rounded to float as torch rounds a double scalar for a float tensor (and r + gamma * v
/// without the terminal term: multiplying by 1 is exact). r, v, out: [n]; terminal: [n] or null.
void q_assemble(const float* r, const float* v, const bool* terminal, float gamma, int64_t n, float* out);

/// Whether column_sum reproduces torch's x.sum(0) for a dense [rows, cols] float32 array:
/// cols a positive multiple of 32 (libtorch sums those 32 columns at a time, each column in the
/// order below) and 1 <= rows < 4096. Other shapes: use torch.
bool column_sum_takes(int64_t rows, int64_t cols);

/// out[c] = sum over r of x[r, c], in libtorch's cascade order (a running sum of blocks of 16
/// rows, carried into a sum of blocks of 256, and so on), bit for bit x.sum(0) where
/// column_sum_takes(rows, cols). Throws std::invalid_argument elsewhere.
void column_sum(const float* x, int64_t rows, int64_t cols, float* out);

}  // namespace ar::kernels
