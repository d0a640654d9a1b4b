#pragma once
/// \file
/// The part of a K-sample MC-dropout pass of a two-hidden-layer MLP that follows the shared
/// product (torch-free). Mlp::forward_weight_samples computes, once for all samples,
///   a0   = tanh(W0 x + b0) / (1 - p)           [B, H]
///   base = W1 a0 + b1                           [B, H]
/// and this kernel finishes every sample k and row b without materialising [K, B, H]:
///   pre  = base[b] - sum_{j in D_k} a0[b, j] W1[:, j]     (D_k: units dropped by mask 0 of k)
///   out[k, b, :] = W2 (mask1[k] * tanh(pre)) + b2
/// All arrays are dense row-major float32.

#include <cstdint>

namespace ar::kernels {

/// base, a0: [B, H]; w1t: W1 transposed, [H, H] (row j = column j of W1); drop_idx/drop_off:
/// the dropped units of sample k are drop_idx[drop_off[k] .. drop_off[k + 1]), drop_off has K + 1
/// entries; w_out: [out_dim, H]; mask_last: [K, H] (already scaled by 1 / (1 - p)); b_out:
/// [out_dim]; out: [K, B, out_dim]. Picks the AVX2+FMA build when the CPU has both.
void mc_dropout_head(const float* base, const float* a0, int64_t b_rows, int64_t h, const float* w1t,
                     const int32_t* drop_idx, const int64_t* drop_off, int64_t k_samples, const float* w_out,
                     const float* mask_last, const float* b_out, int64_t out_dim, float* out);

}  // namespace ar::kernels
