// Body of the tanh kernel, included by tanh_avx2.cpp and tanh_generic.cpp, which compile it with
// different instruction sets. Everything here has internal linkage so that the two builds never
// merge at link time. The loop has no branches and no libm call, so the compiler vectorises it.
//
// The approximation is Eigen's generic_fast_tanh_float (Eigen 3.4, MathFunctionsImpl.h): a
// 13/6-degree rational function on x clamped to [-7.99881, 7.99881], x itself below |x| 4e-4.
// Measured against double-precision tanh over [-20, 20]: at most 4 ulp with AVX2+FMA, 6 ulp in
// the generic build, whose polynomial rounds without FMA (tests/models/kernels).
namespace {

inline float tanh_one(float a) {
  const float c = 7.99881172180175781f;
  const float x = a > c ? c : (a < -c ? -c : a);
  const float x2 = x * x;
  float p = x2 * -2.76076847742355e-16f + 2.00018790482477e-13f;
  p = x2 * p + -8.60467152213735e-11f;
  p = x2 * p + 5.12229709037114e-08f;
  p = x2 * p + 1.48572235717979e-05f;
  p = x2 * p + 6.37261928875436e-04f;
  p = x2 * p + 4.89352455891786e-03f;
  p = x * p;
  float q = x2 * 1.19825839466702e-06f + 1.18534705686654e-04f;
  q = x2 * q + 2.26843463243900e-03f;
  q = x2 * q + 4.89352518554385e-03f;
  const float r = p / q;
  const float abs_a = a < 0.0f ? -a : a;
  return abs_a < 0.0004f ? a : r;
}

inline void tanh_loop(const float* __restrict in, float* __restrict out, long n) {
  for (long i = 0; i < n; ++i) out[i] = tanh_one(in[i]);
}

inline void tanh_loop_inplace(float* x, long n) {
  for (long i = 0; i < n; ++i) x[i] = tanh_one(x[i]);
}

}  // namespace
