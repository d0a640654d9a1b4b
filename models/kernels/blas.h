#pragma once
/// \file
/// The BLAS single-precision matrix product that libtorch itself calls, reached without
/// libtorch's dispatch. The hand-written training passes of ar::Mlp call it with the arguments
/// libtorch's addmm and mm pass for the same products, so their results are bit for bit
/// libtorch's (one implementation, one set of arguments, one thread).

#include <cstdint>

namespace ar::kernels {

/// Whether the process has a BLAS sgemm_ (the one libtorch links): looked up once.
bool blas_available();

/// Column-major C [m, n] = op(A) op(B) + beta C, op = transpose for 't', identity for 'n' (the
/// Fortran sgemm_ convention, alpha 1). Throws std::logic_error when !blas_available() or a
/// dimension does not fit the BLAS's int.
void sgemm(char trans_a, char trans_b, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda, const float* b,
           int64_t ldb, float beta, float* c, int64_t ldc);

}  // namespace ar::kernels
