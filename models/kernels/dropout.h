#pragma once
/// \file
/// The inverted-dropout masks' draws (ar::dropout_mask), torch-free: a SplitMix64 stream from
/// one seed, two 32-bit draws per hash. Integer arithmetic only, so every build (AVX-512,
/// AVX2, generic) gives the same bits.

#include <cstdint>

namespace ar::kernels {

/// out[i] = scale when draw i < threshold, else 0, for i in [0, n): draws 2j and 2j + 1 are the
/// low and high halves of mix(seed + (j + 1) * 0x9e3779b97f4a7c15), SplitMix64's output
/// function. threshold = round(keep * 2^32) gives Bernoulli(keep) to within 2^-32.
void dropout_fill(float* out, int64_t n, uint64_t seed, uint64_t threshold, float scale);

}  // namespace ar::kernels
