#pragma once
/// \file
/// The whole forward pass of a narrow tanh MLP with per-sample dropout masks, torch-free. For
/// the paper's 8-wide f and r a torch pass is ~10 small ops of a few microseconds of dispatch
/// each around a few thousand multiply-adds; this does the same arithmetic in one call.
/// All arrays are dense row-major float32.

#include <cstdint>

namespace ar::kernels {

/// One linear layer: weight [out, in], bias [out].
struct DenseLayer {
  const float* weight;
  const float* bias;
  int64_t in, out;
};

/// Forward pass of `n_layers` linear layers, every one but the last followed by tanh (the
/// fast_tanh approximation) and, when `masks` is not null, by mask l ([K, out_l], already
/// scaled by 1 / (1 - p)). Input row (k, b) starts at x + k * x_k_stride + b * in: pass
/// x_k_stride = B * in for a [K, B, in] input, 0 for one [B, in] input shared by the K samples
/// (its first layer is then computed once). out: [K, B, out_last]. With masks null, K samples
/// of the input are simply K x B independent rows.
void small_mlp_forward(const float* x, int64_t k, int64_t b, int64_t x_k_stride, const DenseLayer* layers,
                       int64_t n_layers, const float* const* masks, float* out);

/// Calls of small_mlp_forward made on the calling thread (instrumentation for tests).
int64_t& small_mlp_calls();

}  // namespace ar::kernels
