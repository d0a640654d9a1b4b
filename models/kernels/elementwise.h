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

}  // namespace ar::kernels
