#pragma once
/// \file
/// A vectorised float tanh for the MLPs' activations (torch-free). Debian's libtorch computes
/// tanh through Sleef's 1-ulp kernel at about 2.2 ns per element on this machine, which was the
/// largest single cost of an MC-dropout V forward; this one is a rational approximation (Eigen's)
/// within 4 ulp of tanh with AVX2+FMA (6 ulp in the generic build), ~6x faster than Sleef here.

#include <cstdint>

namespace ar::kernels {

/// out[i] = tanh(in[i]) for i < n; `in` may equal `out` (in place), otherwise they must not
/// overlap. Picks the AVX2+FMA build when the CPU has both, the SSE2 build otherwise.
void fast_tanh(const float* in, float* out, int64_t n);

/// Which build fast_tanh uses on this CPU: "avx2" or "generic".
const char* fast_tanh_isa();

}  // namespace ar::kernels
