// The BLAS sgemm_ libtorch links, found by symbol in the process (blas.h).
#include "models/kernels/blas.h"

#include <dlfcn.h>

#include <limits>
#include <stdexcept>
#include <string>

namespace ar::kernels {

namespace {
using Sgemm = void (*)(const char*, const char*, const int*, const int*, const int*, const float*, const float*,
                       const int*, const float*, const int*, const float*, float*, const int*);

Sgemm lookup() {
  // RTLD_DEFAULT searches the process's global scope in load order: the definition libtorch's
  // own calls bind to.
  static const Sgemm fn = reinterpret_cast<Sgemm>(dlsym(RTLD_DEFAULT, "sgemm_"));
  return fn;
}

int as_int(int64_t v, const char* name) {
  if (v < 0 || v > std::numeric_limits<int>::max()) {
    throw std::logic_error(std::string("kernels::sgemm: ") + name + " = " + std::to_string(v) +
                           " is invalid; expected 0 .. INT_MAX");
  }
  return static_cast<int>(v);
}
}  // namespace

bool blas_available() { return lookup() != nullptr; }

void sgemm(char trans_a, char trans_b, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda, const float* b,
           int64_t ldb, float beta, float* c, int64_t ldc) {
  const Sgemm fn = lookup();
  if (fn == nullptr) throw std::logic_error("kernels::sgemm: this process has no BLAS sgemm_; expected the one libtorch links (check blas_available() first)");
  const int im = as_int(m, "m"), in = as_int(n, "n"), ik = as_int(k, "k");
  const int ia = as_int(lda, "lda"), ib = as_int(ldb, "ldb"), ic = as_int(ldc, "ldc");
  const float one = 1.0f;
  fn(&trans_a, &trans_b, &im, &in, &ik, &one, a, &ia, b, &ib, &beta, c, &ic);
}

}  // namespace ar::kernels
