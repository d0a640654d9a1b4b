// The host kernels of the hand-written training passes against the torch ops they replace, bit
// for bit: sgemm (kernels/blas.h) with addmm's and mm's arguments, column_sum (elementwise.h)
// against sum(0), tanh_backward (optim.h) against torch::tanh_backward; and the dropout
// draws (dropout.h) against the sequential SplitMix64 stream they vectorise.
#include "framework/seeding.h"
#include "models/kernels/blas.h"
#include "models/kernels/dropout.h"
#include "models/kernels/elementwise.h"
#include "models/kernels/optim.h"
#include "models/training.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <stdexcept>
#include <vector>

namespace ar {
namespace {

TEST(Sgemm, WithAddmmsAndMmsArgumentsEqualsThemBitForBit) {
  ASSERT_TRUE(kernels::blas_available());
  at::Generator g = make_generator(3);
  // Rows 1-3 and odd counts (BLAS edge kernels), inner widths from 1 to past 64.
  for (int64_t n : {1, 2, 3, 17, 32, 64, 101}) {
    for (int64_t in : {1, 4, 8, 64, 67}) {
      for (int64_t out : {1, 2, 6, 8, 64, 256}) {
        const torch::Tensor x = torch::randn({n, in}, g), w = torch::randn({out, in}, g), b = torch::randn({out}, g);
        const torch::Tensor dz = torch::randn({n, out}, g);
        const std::string at = std::to_string(n) + "x" + std::to_string(in) + "->" + std::to_string(out);
        // addmm(b, x, w.t()): b in every row, then beta 1.
        torch::Tensor y = b.unsqueeze(0).expand({n, out}).clone();  // a copy even when n = 1
        kernels::sgemm('t', 'n', out, n, in, w.data_ptr<float>(), in, x.data_ptr<float>(), in, 1.0f, y.data_ptr<float>(), out);
        EXPECT_TRUE(torch::equal(y, torch::addmm(b, x, w.t()))) << "addmm " << at;
        // dz.t().mm(x) and dz.mm(w).
        torch::Tensor dw = torch::empty({out, in}), dx = torch::empty({n, in});
        kernels::sgemm('n', 't', in, out, n, x.data_ptr<float>(), in, dz.data_ptr<float>(), out, 0.0f, dw.data_ptr<float>(), in);
        kernels::sgemm('n', 'n', in, n, out, w.data_ptr<float>(), in, dz.data_ptr<float>(), out, 0.0f, dx.data_ptr<float>(), in);
        EXPECT_TRUE(torch::equal(dw, dz.t().mm(x))) << "dW " << at;
        EXPECT_TRUE(torch::equal(dx, dz.mm(w))) << "dx " << at;
      }
    }
  }
  EXPECT_THROW(kernels::sgemm('n', 'n', -1, 1, 1, nullptr, 1, nullptr, 1, 0.0f, nullptr, 1), std::logic_error);
}

TEST(ColumnSum, EqualsTorchsSumOverRowsBitForBitWhereItTakesTheShape) {
  at::Generator g = make_generator(4);
  int checked = 0;
  for (int64_t cols : {32, 64, 96, 256}) {
    // Across the 16- and 256-row block boundaries of the cascade.
    for (int64_t rows : {1, 2, 15, 16, 17, 31, 32, 33, 64, 255, 256, 257, 300, 513, 4095}) {
      const torch::Tensor x = torch::randn({rows, cols}, g) * 100;
      ASSERT_TRUE(kernels::column_sum_takes(rows, cols));
      torch::Tensor s = torch::empty({cols});
      kernels::column_sum(x.data_ptr<float>(), rows, cols, s.data_ptr<float>());
      EXPECT_TRUE(torch::equal(s, x.sum(0))) << rows << " x " << cols;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 60);
  // Widths whose sums libtorch orders otherwise are refused, not approximated.
  for (int64_t cols : {1, 2, 8, 16, 40}) EXPECT_FALSE(kernels::column_sum_takes(32, cols)) << cols;
  EXPECT_FALSE(kernels::column_sum_takes(4096, 64));
  EXPECT_FALSE(kernels::column_sum_takes(0, 64));
  float out[8];
  EXPECT_THROW(kernels::column_sum(out, 1, 8, out), std::invalid_argument);
}

TEST(TanhBackward, EqualsTorchsKernelBitForBitWithTheRoundingLibtorchUses) {
  at::Generator g = make_generator(5);
  const bool fused = torch_kernels_fuse_multiply_add();
  // Sizes with and without a tail after libtorch's vector loop.
  for (int64_t n : {1, 7, 16, 24, 100, 4099}) {
    const torch::Tensor dh = torch::randn({n}, g), act = torch::tanh(torch::randn({n}, g) * 2);
    const torch::Tensor expected = torch::tanh_backward(dh, act);
    torch::Tensor dz = torch::empty({n});
    kernels::tanh_backward(dz.data_ptr<float>(), dh.data_ptr<float>(), act.data_ptr<float>(), n, fused);
    EXPECT_TRUE(torch::equal(dz, expected)) << n << (fused ? " fused" : " plain");
    // In place, as the training pass calls it.
    torch::Tensor inplace = dh.clone();
    kernels::tanh_backward(inplace.data_ptr<float>(), inplace.data_ptr<float>(), act.data_ptr<float>(), n, fused);
    EXPECT_TRUE(torch::equal(inplace, expected)) << n;
    // The other rounding differs somewhere on a large input: the test could catch a wrong build.
    if (n == 4099 && (!fused || __builtin_cpu_supports("fma"))) {
      torch::Tensor other = torch::empty({n});
      kernels::tanh_backward(other.data_ptr<float>(), dh.data_ptr<float>(), act.data_ptr<float>(), n, !fused);
      EXPECT_FALSE(torch::equal(other, expected));
    }
  }
}

TEST(DropoutFill, EqualsTheSequentialSplitMixStreamForEveryLength) {
  // The stream as it was written before it vectorised: one state, advanced per hash.
  const auto reference = [](float* out, int64_t n, uint64_t state, uint64_t threshold, float scale) {
    const auto next = [&state] {
      uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      return z ^ (z >> 31);
    };
    int64_t i = 0;
    for (; i + 2 <= n; i += 2) {
      const uint64_t r = next();
      out[i] = (r & 0xffffffffULL) < threshold ? scale : 0.0f;
      out[i + 1] = (r >> 32) < threshold ? scale : 0.0f;
    }
    if (i < n) out[i] = (next() & 0xffffffffULL) < threshold ? scale : 0.0f;
  };
  for (int64_t n : {0, 1, 2, 3, 15, 16, 17, 255, 4097}) {
    for (uint64_t seed : {uint64_t{0}, uint64_t{12345}, ~uint64_t{0}}) {
      for (double keep : {0.05, 0.95, 1.0}) {
        const auto threshold = static_cast<uint64_t>(std::llround(keep * 4294967296.0));
        const auto scale = static_cast<float>(1.0 / keep);
        std::vector<float> ours(static_cast<size_t>(n) + 1, -1.0f), theirs(static_cast<size_t>(n) + 1, -1.0f);
        kernels::dropout_fill(ours.data(), n, seed, threshold, scale);
        reference(theirs.data(), n, seed, threshold, scale);
        EXPECT_EQ(ours, theirs) << "n " << n << " seed " << seed << " keep " << keep;
        EXPECT_EQ(ours.back(), -1.0f) << "wrote past n = " << n;
      }
    }
  }
}

}  // namespace
}  // namespace ar
