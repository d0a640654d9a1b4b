// The AVX-512 dense affine kernel against a double-precision reference (skipped on CPUs
// without AVX-512), and its refusal of widths it does not handle.
#include "models/kernels/builds.h"
#include "models/kernels/dense.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace ar::kernels {
namespace {

TEST(DenseAffine, MatchesAPlainReference) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "no AVX-512 on this CPU";
  // V's shapes (rows 32 and 64, 256 x 256), a row count off the 8-row block, a width of 64 + 16.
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

TEST(DenseAffine, ARowGetsTheSameBitsAloneAsInABatch) {
  // Row blocks of 8 and every smaller tail (batches of 1-17 rows) must each keep a row's order
  // of operations, so that a result does not depend on the batch the row is in.
  if (!cpu_has_avx512()) GTEST_SKIP() << "no AVX-512 on this CPU";
  const int64_t in = 40, out = 80, max_rows = 17;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> x(max_rows * in), wt(in * out), bias(out);
  for (auto* v : {&x, &wt, &bias}) {
    for (float& e : *v) e = u(rng);
  }
  for (int64_t rows = 1; rows <= max_rows; ++rows) {
    std::vector<float> all(rows * out);
    ASSERT_TRUE(dense_affine(x.data(), rows, in, wt.data(), bias.data(), out, all.data()));
    for (int64_t r = 0; r < rows; ++r) {
      std::vector<float> one(out);
      ASSERT_TRUE(dense_affine(x.data() + r * in, 1, in, wt.data(), bias.data(), out, one.data()));
      EXPECT_EQ(std::memcmp(one.data(), all.data() + r * out, out * sizeof(float)), 0)
          << "row " << r << " of a batch of " << rows;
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
