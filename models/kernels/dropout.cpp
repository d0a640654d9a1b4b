// dropout.h: one loop body, built for AVX-512 (64-bit vector multiplies) and for the baseline
// ISA, chosen at run time (cpu_has_avx512, under AR_KERNEL_ISA). The hashes are independent of each other, so the loop
// vectorises; the bits do not depend on the build.
#include "models/kernels/dropout.h"

#include "models/kernels/builds.h"

namespace ar::kernels {

namespace {

#define AR_DROPOUT_BODY                                                                       \
  constexpr uint64_t kGolden = 0x9e3779b97f4a7c15ULL;                                         \
  const int64_t pairs = n / 2;                                                                \
  for (int64_t j = 0; j < pairs; ++j) {                                                       \
    uint64_t z = seed + static_cast<uint64_t>(j + 1) * kGolden;                               \
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;                                              \
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;                                              \
    z ^= z >> 31;                                                                             \
    out[2 * j] = (z & 0xffffffffULL) < threshold ? scale : 0.0f;                              \
    out[2 * j + 1] = (z >> 32) < threshold ? scale : 0.0f;                                    \
  }                                                                                           \
  if (n % 2 != 0) {                                                                           \
    uint64_t z = seed + static_cast<uint64_t>(pairs + 1) * kGolden;                           \
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;                                              \
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;                                              \
    z ^= z >> 31;                                                                             \
    out[n - 1] = (z & 0xffffffffULL) < threshold ? scale : 0.0f;                              \
  }

__attribute__((target("avx512f,avx512dq,avx512vl"))) void fill_avx512(float* out, int64_t n, uint64_t seed,
                                                                       uint64_t threshold, float scale) {
  AR_DROPOUT_BODY
}

void fill_generic(float* out, int64_t n, uint64_t seed, uint64_t threshold, float scale) { AR_DROPOUT_BODY }

#undef AR_DROPOUT_BODY

}  // namespace

void dropout_fill(float* out, int64_t n, uint64_t seed, uint64_t threshold, float scale) {
  // Under the AR_KERNEL_ISA cap like every kernel, so the capped test runs reach the other build.
  static const bool avx512 = cpu_has_avx512() && __builtin_cpu_supports("avx512dq");
  (avx512 ? fill_avx512 : fill_generic)(out, n, seed, threshold, scale);
}

}  // namespace ar::kernels
