#pragma once
/// \file
/// A dense affine layer for the K-sample pass's shared product, torch-free. The BLAS here runs
/// its AVX2 kernels (the machine's OPENBLAS_CORETYPE pins them: the AVX-512 kernels of this
/// OpenBLAS are not trusted on this CPU); on a CPU with full-width AVX-512 this one runs ~2x
/// their rate at V's sizes. All arrays are dense row-major float32.

#include <cstdint>

namespace ar::kernels {

/// y [rows, out] = x [rows, in] * wt [in, out] + bias [out] (wt is the weight transposed; a null
/// bias adds nothing). Returns false and writes nothing when dense_affine_takes(out) is false;
/// the caller then uses BLAS.
bool dense_affine(const float* x, int64_t rows, int64_t in, const float* wt, const float* bias, int64_t out, float* y);

/// Whether dense_affine runs for this output width: the CPU has AVX-512F/VL and out is a
/// positive multiple of 16.
bool dense_affine_takes(int64_t out);

}  // namespace ar::kernels
