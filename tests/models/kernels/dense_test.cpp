// The AVX-512 dense affine kernel against a double-precision reference (skipped on CPUs
// without AVX-512), and its refusal of widths it does not handle.
#include "models/kernels/builds.h"
#include "models/kernels/dense.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace ar::kernels {
namespace {

TEST(DenseAffine, MatchesAPlainReference) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "no AVX-512 on this CPU";
  // V's shapes (rows 32 and 64, 256 x 256), a row count off the 4-row block, a width of 64 + 16.
  struct Case {
    int64_t rows, in, out;
  };
  for (const Case& c : {Case{32, 256, 256}, Case{64, 256, 256}, Case{7, 13, 80}, Case{1, 5, 16}}) {
    std::mt19937 rng(static_cast<unsigned>(c.rows * 7 + c.in + c.out));
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    std::vector<float> x(c.rows * c.in), wt(c.in * c.out), bias(c.out), y(c.rows * c.out, -7.0f);
    for (auto* v : {&x, &wt, &bias}) {
      for (float& e : *v) e = u(rng);
    }
    ASSERT_TRUE(dense_affine(x.data(), c.rows, c.in, wt.data(), bias.data(), c.out, y.data()));
    for (int64_t r = 0; r < c.rows; ++r) {
      for (int64_t o = 0; o < c.out; ++o) {
        double ref = bias[o];
        for (int64_t i = 0; i < c.in; ++i) ref += static_cast<double>(x[r * c.in + i]) * wt[i * c.out + o];
        ASSERT_NEAR(y[r * c.out + o], ref, 1e-5 * (1.0 + std::sqrt(static_cast<double>(c.in))))
            << "rows " << c.rows << " in " << c.in << " out " << c.out << " at (" << r << ", " << o << ")";
      }
    }
  }
}

TEST(DenseAffine, RefusesAWidthThatIsNotAMultipleOf16) {
  std::vector<float> x(3, 1.0f), wt(3 * 8, 1.0f), bias(8, 0.0f), y(8, -7.0f);
  EXPECT_FALSE(dense_affine(x.data(), 1, 3, wt.data(), bias.data(), 8, y.data()));
  EXPECT_EQ(y[0], -7.0f);  // nothing written
}

}  // namespace
}  // namespace ar::kernels
