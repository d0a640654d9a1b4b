// Both builds of the MC-dropout head kernel against a plain double-precision reference, on any
// CPU (the AVX2 build only where the CPU has it), and both tanh builds against each other.
#include "models/kernels/builds.h"
#include "models/kernels/mc_head.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace ar::kernels {
namespace {

struct Case {
  int64_t b, h, k, out;
};

void check_case(const Case& c, decltype(&mc_head_generic) build, const char* name) {
  std::mt19937 rng(static_cast<unsigned>(c.b * 1000 + c.h + c.k + c.out));
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::bernoulli_distribution drop(0.1);
  std::vector<float> base(c.b * c.h), a0(c.b * c.h), w1t(c.h * c.h), w_out(c.out * c.h), mask(c.k * c.h), b_out(c.out);
  for (auto* v : {&base, &a0, &w1t, &w_out, &b_out}) {
    for (float& x : *v) x = u(rng);
  }
  for (float& m : mask) m = drop(rng) ? 0.0f : 1.25f;
  std::vector<int32_t> idx;
  std::vector<int64_t> off(c.k + 1, 0);
  for (int64_t s = 0; s < c.k; ++s) {
    for (int64_t j = 0; j < c.h; ++j) {
      if (drop(rng)) idx.push_back(static_cast<int32_t>(j));
    }
    off[s + 1] = static_cast<int64_t>(idx.size());
  }
  std::vector<float> out(c.k * c.b * c.out, -7.0f);
  build(base.data(), a0.data(), c.b, c.h, w1t.data(), idx.data(), off.data(), c.k, w_out.data(), mask.data(),
        b_out.data(), c.out, out.data());
  for (int64_t s = 0; s < c.k; ++s) {
    for (int64_t r = 0; r < c.b; ++r) {
      std::vector<double> pre(c.h);
      for (int64_t j = 0; j < c.h; ++j) pre[j] = base[r * c.h + j];
      for (int64_t i = off[s]; i < off[s + 1]; ++i) {
        for (int64_t j = 0; j < c.h; ++j) pre[j] -= static_cast<double>(a0[r * c.h + idx[i]]) * w1t[idx[i] * c.h + j];
      }
      for (int64_t o = 0; o < c.out; ++o) {
        double y = b_out[o];
        for (int64_t j = 0; j < c.h; ++j) y += std::tanh(pre[j]) * mask[s * c.h + j] * w_out[o * c.h + j];
        const float got = out[(s * c.b + r) * c.out + o];
        ASSERT_NEAR(got, y, 1e-4 * (1.0 + std::abs(y)))
            << name << " b " << c.b << " h " << c.h << " k " << c.k << " out " << c.out << " at (" << s << ", " << r
            << ", " << o << ")";
      }
    }
  }
}

TEST(McHead, EveryBuildMatchesAPlainReference) {
  // h = 256 and 64 take the blocked path, 40 the unblocked one; k = 1 and a sample without drops.
  const std::vector<Case> cases = {{7, 256, 10, 1}, {5, 64, 3, 2}, {3, 40, 4, 3}, {1, 128, 1, 1}};
  for (const Case& c : cases) {
    check_case(c, mc_head_generic, "generic");
    if (cpu_has_avx2_fma()) check_case(c, mc_head_avx2, "avx2");
    if (cpu_has_avx512()) check_case(c, mc_head_avx512, "avx512");
  }
}

// Every row must get the same bits as when it is the only row, so that a result does not depend
// on the batch the row is in (a kernel that blocks rows must keep each row's order of operations).
void check_rows_alone(decltype(&mc_head_generic) build, const char* name, int64_t h, int64_t b) {
  const int64_t k = 3, out = 2;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> base(b * h), a0(b * h), w1t(h * h), w_out(out * h), mask(k * h, 1.25f), b_out(out);
  for (auto* v : {&base, &a0, &w1t, &w_out, &b_out}) {
    for (float& x : *v) x = u(rng);
  }
  std::vector<int32_t> idx;
  std::vector<int64_t> off(k + 1, 0);
  for (int64_t s = 0; s < k; ++s) {
    for (int64_t j = s; j < h; j += 9) idx.push_back(static_cast<int32_t>(j));
    off[s + 1] = static_cast<int64_t>(idx.size());
  }
  std::vector<float> all(k * b * out);
  build(base.data(), a0.data(), b, h, w1t.data(), idx.data(), off.data(), k, w_out.data(), mask.data(), b_out.data(),
        out, all.data());
  for (int64_t r = 0; r < b; ++r) {
    std::vector<float> one(k * out);
    build(base.data() + r * h, a0.data() + r * h, 1, h, w1t.data(), idx.data(), off.data(), k, w_out.data(), mask.data(),
          b_out.data(), out, one.data());
    for (int64_t s = 0; s < k; ++s) {
      for (int64_t o = 0; o < out; ++o) {
        EXPECT_EQ(std::memcmp(&one[s * out + o], &all[(s * b + r) * out + o], sizeof(float)), 0)
            << name << " h " << h << " b " << b << " row " << r << " sample " << s << " out " << o << ": " << one[s * out + o] << " alone, "
            << all[(s * b + r) * out + o] << " in the batch";
      }
    }
  }
}

TEST(McHead, ARowGetsTheSameBitsAloneAsInABatch) {
  // 128: the blocked path (a multiple of its 64-unit blocks); 100: the unblocked one.
  // Batches of 1-13 rows: full row blocks (3 in the AVX2 build, 6 in the AVX-512 one) and every
  // tail length of both.
  for (const int64_t h : {128, 100}) {
    for (int64_t b = 1; b <= 13; ++b) {
      check_rows_alone(mc_head_generic, "generic", h, b);
      if (cpu_has_avx2_fma()) check_rows_alone(mc_head_avx2, "avx2", h, b);
      if (cpu_has_avx512()) check_rows_alone(mc_head_avx512, "avx512", h, b);
    }
  }
}

TEST(FastTanhBuilds, EachIsWithinItsUlpBoundOfTanh) {
  // Without FMA the polynomial rounds more: 6 ulp at worst (near |x| = 5.9), 4 with AVX2+FMA.
  std::vector<float> x;
  for (float v = -20.0f; v <= 20.0f; v += 1.0f / 4096) x.push_back(v);
  const auto worst_ulps = [&](decltype(&tanh_generic) build) {
    std::vector<float> y(x.size());
    build(x.data(), y.data(), static_cast<long>(x.size()));
    int64_t worst = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      const float exact = static_cast<float>(std::tanh(static_cast<double>(x[i])));
      int32_t a, b;
      std::memcpy(&a, &y[i], 4);
      std::memcpy(&b, &exact, 4);
      // Same sign everywhere here (tanh keeps the sign of x), so the integer distance is the ulp count.
      worst = std::max<int64_t>(worst, std::llabs(static_cast<int64_t>(a) - static_cast<int64_t>(b)));
    }
    return worst;
  };
  EXPECT_LE(worst_ulps(tanh_generic), 6);
  if (!cpu_has_avx2_fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU";
  EXPECT_LE(worst_ulps(tanh_avx2), 4);
}

}  // namespace
}  // namespace ar::kernels
