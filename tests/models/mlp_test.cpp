// MC-dropout MLP: exact identities without dropout, statistical bounds with it.
#include "framework/seeding.h"
#include "models/kernels/small_mlp.h"
#include "models/mlp.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace ar {
namespace {

Mlp make_mlp(MlpOptions o, uint64_t seed = 1) {
  at::Generator g = make_generator(seed);
  return Mlp(o, g);
}

TEST(Mlp, DeterministicPassEqualsAHandComputation) {
  // 2 -> 2 -> 1 with one hidden layer and hand-set weights.
  Mlp net = make_mlp(MlpOptions(2, 1).hidden(2).hidden_layers(1).dropout(0.0));
  {
    torch::NoGradGuard g;
    net->weight(0).copy_(torch::tensor({{0.5f, -1.0f}, {2.0f, 0.25f}}));
    net->bias(0).copy_(torch::tensor({0.1f, -0.2f}));
    net->weight(1).copy_(torch::tensor({{1.5f, -0.5f}}));
    net->bias(1).copy_(torch::tensor({0.3f}));
  }
  const double x0 = 0.4, x1 = -0.8;
  const double h0 = std::tanh(0.5 * x0 - 1.0 * x1 + 0.1);
  const double h1 = std::tanh(2.0 * x0 + 0.25 * x1 - 0.2);
  const double expected = 1.5 * h0 - 0.5 * h1 + 0.3;
  const torch::Tensor y = net->forward(torch::tensor({{0.4f, -0.8f}}));
  ASSERT_EQ(y.sizes(), torch::IntArrayRef({1, 1}));
  EXPECT_NEAR(y.item<double>(), expected, 1e-6);
}

TEST(Mlp, ZeroDropoutGivesTheDeterministicNetworkExactly) {
  Mlp net = make_mlp(MlpOptions(6, 4).hidden(8).dropout(0.0));
  at::Generator g = make_generator(5);
  const torch::Tensor x = torch::randn({10, 3, 6}, g);
  const torch::Tensor det = net->forward(x);
  EXPECT_TRUE(torch::equal(net->forward_sampled(x, g), det));
  EXPECT_TRUE(torch::equal(net->forward_masked(x, net->sample_masks(10, g)), det));
  EXPECT_TRUE(torch::equal(net->forward_sampled(x, g), net->forward_sampled(x, g)));
}

TEST(Mlp, McVarianceIsZeroWithoutDropoutAndPositiveWithIt) {
  at::Generator g = make_generator(9);
  const torch::Tensor x = torch::randn({1, 5}, g).expand({200, 5});
  for (double p : {0.0, 0.05, 0.3}) {
    Mlp net = make_mlp(MlpOptions(5, 1).hidden(64).dropout(p));
    const MeanVar mv = mean_var_over_samples(net->forward_sampled(x, g));
    if (p == 0.0) {
      // Identical rows may round differently in different GEMM blocks (1 float ulp), so the
      // sample variance is at most ~1e-16 rather than exactly 0. The models' predict_mc
      // short-circuits p = 0 to an exact zero (tests/models/models_test.cpp).
      EXPECT_LT(mv.var.item<double>(), 1e-12);
    } else {
      EXPECT_GT(mv.var.item<double>(), 1e-6) << "p = " << p;
    }
  }
}

TEST(Mlp, MaskKeepRateMatchesOneMinusP) {
  Mlp net = make_mlp(MlpOptions(3, 1).hidden(100).dropout(0.2));
  at::Generator g = make_generator(2);
  const DropoutMasks m = net->sample_masks(200, g);
  ASSERT_EQ(m.layers.size(), 2u);
  for (const torch::Tensor& layer : m.layers) {
    ASSERT_EQ(layer.sizes(), torch::IntArrayRef({200, 100}));
    // Kept units carry 1 / (1 - p), dropped ones 0.
    const torch::Tensor kept = layer.gt(0);
    EXPECT_TRUE(torch::allclose(layer.masked_select(kept), torch::full({1}, 1.0 / 0.8)));
    // 20000 Bernoulli(0.8) draws: sd of the mean is 0.0028; 5 sd bound.
    EXPECT_NEAR(kept.to(torch::kDouble).mean().item<double>(), 0.8, 0.015);
  }
}

TEST(DropoutMask, DrawsAreBernoulliAndIndependentOfTheirNeighbours) {
  // Two 32-bit draws come from every 64-bit output of the mask's stream: check the rate and the
  // pairs within one output (2i, 2i+1) and across outputs (2i+1, 2i+2) against p^2.
  at::Generator g = make_generator(41);
  const int64_t n = 400000;
  const torch::Tensor dropped = dropout_mask({n}, 0.9, g).eq(0).to(torch::kDouble);
  // Rate: sd sqrt(0.09 / n) = 0.00047; pairs: sd sqrt(0.0099 / (n / 2)) = 0.00022. 5 sd bounds.
  EXPECT_NEAR(dropped.mean().item<double>(), 0.1, 0.0024);
  const torch::Tensor even = dropped.slice(0, 0, n, 2), odd = dropped.slice(0, 1, n, 2);
  EXPECT_NEAR((even * odd).mean().item<double>(), 0.01, 0.0011);
  EXPECT_NEAR((odd.narrow(0, 0, n / 2 - 1) * even.narrow(0, 1, n / 2 - 1)).mean().item<double>(), 0.01, 0.0011);
  // Consecutive masks differ; the same seed repeats them; an odd length is filled to the end.
  at::Generator a = make_generator(43), b = make_generator(43);
  const torch::Tensor m1 = dropout_mask({7, 33}, 0.5, a), m2 = dropout_mask({7, 33}, 0.5, a);
  EXPECT_FALSE(torch::equal(m1, m2));
  EXPECT_TRUE(torch::equal(m1, dropout_mask({7, 33}, 0.5, b)));
  EXPECT_TRUE((m1.eq(0) | m1.eq(2.0f)).all().item<bool>());
  EXPECT_THROW(dropout_mask({3}, 0.0, a), std::invalid_argument);
}

TEST(Mlp, FixedMasksGiveIdenticalOutputsForTheSameParticleAndDifferentOnesAcross) {
  Mlp net = make_mlp(MlpOptions(4, 2).hidden(32).dropout(0.3));
  at::Generator g = make_generator(11);
  const int64_t k = 6, b = 5;
  const torch::Tensor row = torch::randn({4}, g);
  const torch::Tensor x = row.expand({k, b, 4}).contiguous();
  const DropoutMasks masks = net->sample_masks(k, g);
  const torch::Tensor y = net->forward_masked(x, masks);
  ASSERT_EQ(y.sizes(), torch::IntArrayRef({k, b, 2}));
  for (int64_t i = 0; i < k; ++i) {
    // Same input and same particle: every row identical, up to GEMM rounding across blocks.
    for (int64_t j = 1; j < b; ++j) EXPECT_TRUE(torch::allclose(y[i][j], y[i][0], 0, 1e-6));
  }
  // Different particles see different masks; with p = 0.3 over 64 units they differ.
  int64_t distinct = 0;
  for (int64_t i = 1; i < k; ++i) distinct += !torch::allclose(y[i][0], y[0][0], 0, 1e-4);
  EXPECT_EQ(distinct, k - 1);
  // The same masks applied again reproduce the outputs.
  EXPECT_TRUE(torch::equal(net->forward_masked(x, masks), y));
}

TEST(Mlp, BatchedMaskedPassEqualsKSeparatePasses) {
  Mlp net = make_mlp(MlpOptions(6, 4).hidden(16).dropout(0.25));
  at::Generator g = make_generator(13);
  const int64_t k = 7, b = 9;
  const torch::Tensor x = torch::randn({k, b, 6}, g);
  const DropoutMasks masks = net->sample_masks(k, g);
  const torch::Tensor batched = net->forward_masked(x, masks);
  for (int64_t i = 0; i < k; ++i) {
    DropoutMasks one;
    for (const torch::Tensor& m : masks.layers) one.layers.push_back(m.narrow(0, i, 1));
    const torch::Tensor single = net->forward_masked(x.narrow(0, i, 1), one);
    EXPECT_TRUE(torch::allclose(batched.narrow(0, i, 1), single, 0, 1e-6)) << "particle " << i;
  }
}

TEST(Mlp, AnExpandedSharedInputGivesTheSameOutputsAsItsCopy) {
  // forward_masked computes the first layer once when the K particles share an expanded input.
  Mlp net = make_mlp(MlpOptions(4, 3).hidden(32).dropout(0.2));
  at::Generator g = make_generator(19);
  const torch::Tensor x = torch::randn({5, 4}, g);
  const DropoutMasks masks = net->sample_masks(8, g);
  const torch::Tensor shared = net->forward_masked(x.unsqueeze(0).expand({8, 5, 4}), masks);
  const torch::Tensor copied = net->forward_masked(x.unsqueeze(0).expand({8, 5, 4}).contiguous(), masks);
  EXPECT_TRUE(torch::allclose(shared, copied, 0, 1e-6));
}

TEST(Mlp, NarrowNetsGiveTheSameOutputsWithAndWithoutAutograd) {
  // Without autograd a net narrower than kSparseDropoutMinWidth runs kernels::small_mlp_forward;
  // with autograd recording, torch ops. Every pass kind, for f's shape and a deeper one.
  for (const MlpOptions& o : {MlpOptions(6, 4).hidden(8).dropout(0.05), MlpOptions(3, 2).hidden(16).hidden_layers(3).dropout(0.3)}) {
    Mlp net = make_mlp(o, 29);
    at::Generator g = make_generator(31);
    const int64_t k = 10, b = 32;
    const torch::Tensor x2 = torch::randn({b, o.in()}, g);
    const torch::Tensor x3 = torch::randn({k, b, o.in()}, g);
    const DropoutMasks masks = net->sample_masks(k, g);
    const auto both = [&](const std::function<torch::Tensor()>& pass, const char* what) {
      torch::Tensor with_grad, without;
      {
        torch::AutoGradMode on(true);
        const int64_t calls = kernels::small_mlp_calls();
        with_grad = pass().detach();
        EXPECT_EQ(kernels::small_mlp_calls(), calls) << what << ": autograd must take the torch path";
      }
      {
        torch::NoGradGuard off;
        const int64_t calls = kernels::small_mlp_calls();
        without = pass();
        EXPECT_EQ(kernels::small_mlp_calls(), calls + 1) << what << ": the kernel did not run";
      }
      ASSERT_EQ(with_grad.sizes(), without.sizes()) << what;
      EXPECT_TRUE(torch::allclose(with_grad, without, 1e-5, 1e-6))
          << what << " hidden " << o.hidden() << ": max |diff| " << (with_grad - without).abs().max().item<double>();
    };
    both([&] { return net->forward(x2); }, "forward [B, in]");
    both([&] { return net->forward(x3); }, "forward [K, B, in]");
    both([&] { return net->forward_masked(x3, masks); }, "forward_masked");
    both([&] { return net->forward_masked(x2.unsqueeze(0).expand({k, b, o.in()}), masks); }, "forward_masked, shared input");
    both([&] { return net->forward_weight_samples(x2, masks); }, "forward_weight_samples");
    both([&] {
      at::Generator same = make_generator(37);  // the same fresh masks on both sides
      return net->forward_sampled(x3, same);
    }, "forward_sampled");
    torch::NoGradGuard off;
    EXPECT_EQ(net->forward(torch::zeros({0, o.in()})).sizes(), torch::IntArrayRef({0, o.out()}));
  }
}

// forward_weight_samples' dropped-unit correction against the dense per-sample pass it replaces.
void expect_weight_samples_match_dense(MlpOptions o, int64_t k, int64_t b, uint64_t seed) {
  Mlp net = make_mlp(o, seed);
  at::Generator g = make_generator(seed + 100);
  const torch::Tensor x = torch::randn({b, o.in()}, g);
  const DropoutMasks masks = net->sample_masks(k, g);
  const torch::Tensor dense = net->forward_masked(x.unsqueeze(0).expand({k, b, o.in()}).contiguous(), masks);
  // With autograd recording the torch-op path runs; without it the fused kernel (2 layers).
  for (bool grad : {true, false}) {
    torch::AutoGradMode mode(grad);
    const torch::Tensor fast = net->forward_weight_samples(x, masks);
    ASSERT_EQ(fast.sizes(), dense.sizes());
    EXPECT_TRUE(torch::allclose(fast, dense, 1e-5, 1e-5))
        << "hidden " << o.hidden() << " layers " << o.hidden_layers() << " p " << o.dropout() << " grad " << grad
        << ": max |diff| " << (fast - dense).abs().max().item<double>();
  }
}

TEST(Mlp, WeightSamplesEqualTheDensePassForEveryDepthAndRate) {
  for (int64_t layers : {1, 2, 3}) {
    for (double p : {0.0, 0.05, 0.5}) {
      expect_weight_samples_match_dense(MlpOptions(4, 1).hidden(256).hidden_layers(layers).dropout(p), 10, 33, 3);
      expect_weight_samples_match_dense(MlpOptions(6, 3).hidden(64).hidden_layers(layers).dropout(p), 4, 7, 5);
      expect_weight_samples_match_dense(MlpOptions(6, 4).hidden(8).hidden_layers(layers).dropout(p), 10, 5, 7);
    }
  }
}

TEST(Mlp, WeightSamplesHandleMasksThatDropNothingOrDifferentCounts) {
  Mlp net = make_mlp(MlpOptions(4, 2).hidden(64).dropout(0.1));
  at::Generator g = make_generator(23);
  const torch::Tensor x = torch::randn({6, 4}, g);
  DropoutMasks masks = net->sample_masks(3, g);
  const double s = 1.0 / 0.9;
  // Sample 0 drops nothing in layer 0, sample 1 drops 5 units, sample 2 drops exactly one.
  masks.layers[0] = torch::full({3, 64}, s);
  masks.layers[0][1].narrow(0, 10, 5).zero_();
  masks.layers[0][2][63] = 0.0;
  const torch::Tensor dense = net->forward_masked(x.unsqueeze(0).expand({3, 6, 4}).contiguous(), masks);
  for (bool grad : {true, false}) {
    torch::AutoGradMode mode(grad);
    const torch::Tensor fast = net->forward_weight_samples(x, masks);
    EXPECT_TRUE(torch::allclose(fast, dense, 1e-5, 1e-5)) << "grad " << grad << ": " << (fast - dense).abs().max().item<double>();
  }
  {
    // The kernel caches weight(1) transposed: an in-place update of the weight must be seen.
    torch::NoGradGuard no_grad;
    const torch::Tensor before = net->forward_weight_samples(x, masks);
    const_cast<torch::Tensor&>(net->weight(1)).mul_(0.5);
    const torch::Tensor after = net->forward_weight_samples(x, masks);
    const torch::Tensor dense_after = net->forward_masked(x.unsqueeze(0).expand({3, 6, 4}).contiguous(), masks);
    EXPECT_FALSE(torch::allclose(before, after, 1e-5, 1e-5));
    EXPECT_TRUE(torch::allclose(after, dense_after, 1e-5, 1e-5));
  }
  // No unit dropped anywhere: the correction is skipped and the result is still the dense one.
  masks.layers[0] = torch::full({3, 64}, s);
  EXPECT_TRUE(torch::allclose(net->forward_weight_samples(x, masks),
                              net->forward_masked(x.unsqueeze(0).expand({3, 6, 4}).contiguous(), masks), 1e-5, 1e-5));
}

TEST(Mlp, ExecutedFlopsCountTheDroppedUnitPathsWorkAndEqualTheNominalElsewhere) {
  Mlp net = make_mlp(MlpOptions(4, 2).hidden(64).dropout(0.1));
  at::Generator g = make_generator(29);
  const torch::Tensor x = torch::randn({6, 4}, g);
  DropoutMasks masks = net->sample_masks(3, g);
  // Layer 0's masks drop 0, 5 and 1 units.
  masks.layers[0] = torch::full({3, 64}, 1.0 / 0.9);
  masks.layers[0][1].narrow(0, 10, 5).zero_();
  masks.layers[0][2][63] = 0.0;
  const int64_t per_row = 4 * 64 + 64 * 64 + 64 * 2;  // multiply-adds of one dense row
  const auto counts = [&](const std::function<void()>& pass) {
    mlp_flop_counter() = 0;
    mlp_executed_flop_counter() = 0;
    pass();
    return std::make_pair(mlp_flop_counter(), mlp_executed_flop_counter());
  };
  {
    torch::NoGradGuard no_grad;
    // Fused kernel: shared products per row, 0 + 5 + 1 corrected columns, the output per sample.
    const auto [nominal, executed] = counts([&] { net->forward_weight_samples(x, masks); });
    EXPECT_EQ(nominal, 2 * per_row * 3 * 6);
    EXPECT_EQ(executed, 2 * (6 * (4 * 64 + 64 * 64) + 6 * 6 * 64 + 3 * 6 * 64 * 2));
    const auto [dense_nominal, dense_executed] = counts([&] { net->forward(x); });
    EXPECT_EQ(dense_nominal, 2 * per_row * 6);
    EXPECT_EQ(dense_executed, dense_nominal);
  }
  // With autograd the torch-op path pads every sample to the largest count (5), x3 for backward.
  const auto [nominal, executed] = counts([&] { net->forward_weight_samples(x, masks); });
  EXPECT_EQ(nominal, 3 * 2 * per_row * 3 * 6);
  EXPECT_EQ(executed, 3 * 2 * (6 * (4 * 64 + 64 * 64) + 6 * 15 * 64 + 3 * 6 * 64 * 2));

  // Three hidden layers always take the torch-op path: padded corrections, then the later
  // layers (64 x 64 and the output) per sample.
  Mlp deep = make_mlp(MlpOptions(4, 2).hidden(64).hidden_layers(3).dropout(0.1));
  DropoutMasks deep_masks = deep->sample_masks(3, g);
  deep_masks.layers[0] = masks.layers[0];
  const int64_t deep_executed = 2 * (6 * (4 * 64 + 64 * 64) + 6 * 15 * 64 + 3 * 6 * (64 * 64 + 64 * 2));
  {
    torch::NoGradGuard no_grad;
    EXPECT_EQ(counts([&] { deep->forward_weight_samples(x, deep_masks); }).second, deep_executed);
  }
  EXPECT_EQ(counts([&] { deep->forward_weight_samples(x, deep_masks); }).second, 3 * deep_executed);

  // K particles sharing one input (an expanded view) compute the first layer once, on the
  // torch path (64 wide) and on the small kernel's (8 wide).
  torch::NoGradGuard no_grad;
  const torch::Tensor shared = x.unsqueeze(0).expand({3, 6, 4});
  const auto [sn, se] = counts([&] { net->forward_masked(shared, net->sample_masks(3, g)); });
  EXPECT_EQ(sn, 2 * per_row * 3 * 6);
  EXPECT_EQ(se, sn - 2 * 2 * 6 * 4 * 64);
  Mlp narrow = make_mlp(MlpOptions(4, 2).hidden(8).dropout(0.1));
  const int64_t narrow_row = 4 * 8 + 8 * 8 + 8 * 2;
  const auto [nn, ne] = counts([&] { narrow->forward_masked(shared, narrow->sample_masks(3, g)); });
  EXPECT_EQ(nn, 2 * narrow_row * 3 * 6);
  EXPECT_EQ(ne, nn - 2 * 2 * 6 * 4 * 8);
  // A copy instead of a view is K separate inputs: nothing shared.
  const auto [cn, ce] = counts([&] { net->forward_masked(shared.contiguous(), net->sample_masks(3, g)); });
  EXPECT_EQ(ce, cn);
}

TEST(Mlp, WeightSamplesBackpropagateLikeTheDensePass) {
  Mlp a = make_mlp(MlpOptions(4, 1).hidden(128).dropout(0.2), 31), b = make_mlp(MlpOptions(4, 1).hidden(128).dropout(0.2), 31);
  at::Generator g = make_generator(37);
  const torch::Tensor x = torch::randn({9, 4}, g);
  const DropoutMasks masks = a->sample_masks(5, g);
  a->forward_weight_samples(x, masks).square().sum().backward();
  b->forward_masked(x.unsqueeze(0).expand({5, 9, 4}).contiguous(), masks).square().sum().backward();
  for (size_t i = 0; i < a->num_linear_layers(); ++i) {
    EXPECT_TRUE(torch::allclose(a->weight(i).grad(), b->weight(i).grad(), 1e-4, 1e-5)) << "layer " << i;
    EXPECT_TRUE(torch::allclose(a->bias(i).grad(), b->bias(i).grad(), 1e-4, 1e-5)) << "layer " << i;
  }
}

TEST(Mlp, WeightSamplesRejectBadShapes) {
  Mlp net = make_mlp(MlpOptions(4, 1).hidden(64));
  at::Generator g = make_generator(41);
  const DropoutMasks masks = net->sample_masks(3, g);
  EXPECT_THROW(net->forward_weight_samples(torch::zeros({2, 5, 4}), masks), std::invalid_argument);
  EXPECT_THROW(net->forward_weight_samples(torch::zeros({2, 3}), masks), std::invalid_argument);
  DropoutMasks bad = masks;
  bad.layers[1] = torch::ones({2, 64});
  EXPECT_THROW(net->forward_weight_samples(torch::zeros({2, 4}), bad), std::invalid_argument);
}

TEST(Mlp, HandWrittenMseBackwardEqualsAutograd) {
  // Widths 16 and 80 (64 + 16) take both column blocks of the AVX-512 dense kernel where the
  // CPU has it; 12 never does.
  for (int64_t width : {12, 16, 80})
  for (int64_t layers : {1, 2, 3}) {
    for (double p : {0.0, 0.1}) {
      Mlp a = make_mlp(MlpOptions(5, 3).hidden(width).hidden_layers(layers).dropout(p), 9);
      Mlp b = make_mlp(MlpOptions(5, 3).hidden(width).hidden_layers(layers).dropout(p), 9);
      at::Generator gx = make_generator(10), ga = make_generator(11), gb = make_generator(11);
      const torch::Tensor x = torch::randn({12, 5}, gx), y = torch::randn({12, 3}, gx);
      // Twice: the second pass must add to the gradients of the first, as backward() does.
      double ours = 0, theirs = 0;
      for (int rep = 0; rep < 2; ++rep) {
        ours = a->mse_backward(x, y, ga);
        const torch::Tensor loss = torch::mse_loss(b->forward_sampled(x, gb), y);
        loss.backward();
        theirs = loss.item<double>();
      }
      EXPECT_NEAR(ours, theirs, 1e-6 * std::abs(theirs)) << "width " << width << " layers " << layers << " p " << p;
      for (size_t i = 0; i < a->num_linear_layers(); ++i) {
        EXPECT_TRUE(torch::allclose(a->weight(i).grad(), b->weight(i).grad(), 1e-5, 1e-6))
            << "width " << width << " layers " << layers << " p " << p << " weight " << i;
        EXPECT_TRUE(torch::allclose(a->bias(i).grad(), b->bias(i).grad(), 1e-5, 1e-6))
            << "width " << width << " layers " << layers << " p " << p << " bias " << i;
      }
      EXPECT_THROW(a->mse_backward(x, y.narrow(1, 0, 2), ga), std::invalid_argument);
    }
  }
}

TEST(Mlp, SelectedMseBackwardEqualsAutogradOfTheGatheredLoss) {
  for (int64_t layers : {1, 2}) {
    for (double p : {0.0, 0.1}) {
      Mlp a = make_mlp(MlpOptions(5, 3).hidden(64).hidden_layers(layers).dropout(p), 9);
      Mlp b = make_mlp(MlpOptions(5, 3).hidden(64).hidden_layers(layers).dropout(p), 9);
      at::Generator gx = make_generator(10), ga = make_generator(11), gb = make_generator(11);
      const torch::Tensor x = torch::randn({12, 5}, gx), y = torch::randn({12}, gx);
      const torch::Tensor cols = torch::randint(3, {12}, gx, torch::kLong);
      double ours = 0, theirs = 0;
      for (int rep = 0; rep < 2; ++rep) {  // the second pass adds to the first's gradients
        ours = a->selected_mse_backward(x, cols, y, ga);
        const torch::Tensor loss = torch::mse_loss(b->forward_sampled(x, gb).gather(1, cols.unsqueeze(1)).squeeze(1), y);
        loss.backward();
        theirs = loss.item<double>();
      }
      EXPECT_NEAR(ours, theirs, 1e-6 * std::abs(theirs)) << "layers " << layers << " p " << p;
      for (size_t i = 0; i < a->num_linear_layers(); ++i) {
        EXPECT_TRUE(torch::allclose(a->weight(i).grad(), b->weight(i).grad(), 1e-5, 1e-6)) << layers << " " << p << " " << i;
        EXPECT_TRUE(torch::allclose(a->bias(i).grad(), b->bias(i).grad(), 1e-5, 1e-6)) << layers << " " << p << " " << i;
      }
      // Rows never selected give their unselected columns no gradient: the output bias of a
      // column nobody chose stays 0.
      const torch::Tensor only0 = torch::zeros({12}, torch::kLong);
      Mlp c = make_mlp(MlpOptions(5, 3).hidden(64).hidden_layers(layers).dropout(p), 9);
      c->selected_mse_backward(x, only0, y, ga);
      const torch::Tensor gb_out = c->bias(c->num_linear_layers() - 1).grad();
      EXPECT_NE(gb_out[0].item<float>(), 0.0f);
      EXPECT_EQ(gb_out[1].item<float>(), 0.0f);
      EXPECT_EQ(gb_out[2].item<float>(), 0.0f);
      EXPECT_THROW(a->selected_mse_backward(x, cols + 3, y, ga), std::invalid_argument);
      EXPECT_THROW(a->selected_mse_backward(x, cols.to(torch::kInt), y, ga), std::invalid_argument);
      EXPECT_THROW(a->selected_mse_backward(x, cols, y.unsqueeze(1), ga), std::invalid_argument);
    }
  }
}

TEST(Mlp, BackwardFromEqualsAutograd) {
  for (int64_t width : {12, 80}) {
    for (int64_t layers : {1, 2}) {
      Mlp a = make_mlp(MlpOptions(5, 2).hidden(width).hidden_layers(layers).dropout(0.1), 9);
      Mlp b = make_mlp(MlpOptions(5, 2).hidden(width).hidden_layers(layers).dropout(0.1), 9);
      at::Generator gx = make_generator(10);
      const torch::Tensor x = torch::randn({12, 5}, gx), g = torch::randn({12, 2}, gx);
      const torch::Tensor xb = x.clone().requires_grad_(true);
      b->forward(xb).backward(g);
      // Parameters only, then the input only: each part alone equals autograd's.
      EXPECT_FALSE(a->backward_from(x, g, /*params=*/true, /*input_grad=*/false).defined());
      for (size_t i = 0; i < a->num_linear_layers(); ++i) {
        EXPECT_TRUE(torch::allclose(a->weight(i).grad(), b->weight(i).grad(), 1e-5, 1e-6)) << width << " " << layers << " " << i;
        EXPECT_TRUE(torch::allclose(a->bias(i).grad(), b->bias(i).grad(), 1e-5, 1e-6)) << width << " " << layers << " " << i;
      }
      const torch::Tensor before = a->weight(0).grad().clone();
      const torch::Tensor dx = a->backward_from(x, g, /*params=*/false, /*input_grad=*/true);
      EXPECT_TRUE(torch::allclose(dx, xb.grad(), 1e-5, 1e-6)) << width << " " << layers;
      EXPECT_TRUE(torch::equal(a->weight(0).grad(), before)) << "params=false leaves the gradients alone";
      EXPECT_THROW(a->backward_from(x, g.narrow(1, 0, 1), true, false), std::invalid_argument);
    }
  }
}

// The host path of the training passes against their torch ops, bit for bit: every gradient,
// the loss, the input gradient and the generator's state after the draws. The widths are the
// agents' (f 8, Q and critics 64, V 256: the dense kernel where the CPU has AVX-512) and odd
// ones, with row counts that leave BLAS edge blocks and a tail after libtorch's vector loops.
TEST(Mlp, HostTrainingPassEqualsTorchOps) {
  ASSERT_TRUE(MlpImpl::host_training());
  struct Net {
    int64_t in, width, layers, out;
    double p;
  };
  // {16, 64, 2, 32}: an input width the dense kernel takes (layer 0's dW and dx branches on
  // AVX-512) and an output width column_sum takes.
  const std::vector<Net> nets = {{5, 8, 2, 4, 0.05}, {4, 64, 2, 2, 0.05}, {6, 256, 2, 1, 0.05}, {3, 64, 2, 1, 0.0},
                                 {7, 12, 1, 3, 0.1},  {5, 32, 3, 6, 0.1},  {9, 80, 2, 8, 0.0}, {16, 64, 2, 32, 0.05}};
  int compared = 0;
  for (const Net& net : nets) {
    for (int64_t n : {1, 2, 3, 17, 32, 64, 101}) {
      const std::string at = "in " + std::to_string(net.in) + " width " + std::to_string(net.width) + " layers " +
                             std::to_string(net.layers) + " out " + std::to_string(net.out) + " n " + std::to_string(n);
      const MlpOptions o = MlpOptions(net.in, net.out).hidden(net.width).hidden_layers(net.layers).dropout(net.p);
      at::Generator gx = make_generator(20 + n);
      const torch::Tensor x = torch::randn({n, net.in}, gx), y = torch::randn({n, net.out}, gx);
      const torch::Tensor yc = torch::randn({n}, gx), cols = torch::randint(net.out, {n}, gx, torch::kLong);
      const torch::Tensor grad_out = torch::randn({n, net.out}, gx);
      std::vector<double> losses[2];
      std::vector<torch::Tensor> grads[2], dxs[2];
      uint64_t after[2] = {0, 0};
      // A strided copy of x: the host path declines it, and the torch ops must then give the same.
      const torch::Tensor x_strided = torch::cat({x, x}, 1).narrow(1, 0, net.in);
      for (int host = 0; host < 2; ++host) {
        MlpImpl::set_host_training(host == 1);
        Mlp m = make_mlp(o, 9);
        at::Generator g = make_generator(11);
        const int64_t passes_before = mlp_host_pass_counter();
        // Twice each: later passes add to the gradients of the earlier ones.
        for (int rep = 0; rep < 2; ++rep) {
          losses[host].push_back(m->mse_backward(x, y, g));
          losses[host].push_back(m->selected_mse_backward(x, cols, yc, g));
          dxs[host].push_back(m->backward_from(x, grad_out, /*params=*/true, /*input_grad=*/rep == 1));
        }
        // Six training passes on the host path, none on the torch path.
        EXPECT_EQ(mlp_host_pass_counter() - passes_before, host == 1 ? 6 : 0) << at;
        losses[host].push_back(m->mse_backward(x_strided, y, g));
        for (size_t i = 0; i < m->num_linear_layers(); ++i) {
          grads[host].push_back(m->weight(i).grad().clone());
          grads[host].push_back(m->bias(i).grad().clone());
        }
        after[host] = at::check_generator<at::CPUGeneratorImpl>(g)->random64();
      }
      MlpImpl::set_host_training(true);
      ASSERT_EQ(losses[0].size(), losses[1].size());
      for (size_t i = 0; i < losses[0].size(); ++i) EXPECT_EQ(losses[0][i], losses[1][i]) << at << " loss " << i;
      for (size_t i = 0; i < grads[0].size(); ++i) {
        EXPECT_TRUE(torch::equal(grads[0][i], grads[1][i])) << at << " gradient " << i;
        ++compared;
      }
      EXPECT_FALSE(dxs[1][0].defined()) << at;
      ASSERT_TRUE(dxs[1][1].defined()) << at;
      EXPECT_TRUE(torch::equal(dxs[0][1], dxs[1][1])) << at << " input gradient";
      EXPECT_EQ(after[0], after[1]) << at << " generator state";
    }
  }
  EXPECT_GT(compared, 100);
}

// The passes without autograd of nets at least kSparseDropoutMinWidth wide, host path against
// torch ops, bit for bit: the deterministic pass on [N, in] and [K, B, in], per-particle masks
// on an expanded (shared) input and on its copy, fresh per-row masks, and the weight-sampling
// pass (whose first layer takes the host path).
TEST(Mlp, HostForwardPassEqualsTorchOps) {
  ASSERT_TRUE(MlpImpl::host_training());
  torch::NoGradGuard no_grad;
  int compared = 0;
  for (int64_t width : {64, 80, 256}) {
    for (int64_t layers : {1, 2, 3}) {
      const MlpOptions o = MlpOptions(5, 3).hidden(width).hidden_layers(layers).dropout(0.1);
      for (int64_t k : {1, 4}) {
        for (int64_t b : {1, 7, 32}) {
          const std::string at = "width " + std::to_string(width) + " layers " + std::to_string(layers) + " K " +
                                 std::to_string(k) + " B " + std::to_string(b);
          at::Generator gx = make_generator(30 + b);
          const torch::Tensor s = torch::randn({b, 5}, gx), xk = torch::randn({k, b, 5}, gx);
          const torch::Tensor shared = s.unsqueeze(0).expand({k, b, 5});
          std::vector<torch::Tensor> out[2];
          for (int host = 0; host < 2; ++host) {
            MlpImpl::set_host_training(host == 1);
            Mlp m = make_mlp(o, 9);
            at::Generator g = make_generator(12);
            const DropoutMasks masks = m->sample_masks(k, g);
            const int64_t passes_before = mlp_host_pass_counter();
            out[host].push_back(m->forward(s));
            out[host].push_back(m->forward(xk));
            out[host].push_back(m->forward_masked(shared, masks));
            out[host].push_back(m->forward_masked(shared.contiguous(), masks));
            out[host].push_back(m->forward_sampled(xk, g));
            out[host].push_back(m->forward_weight_samples(s, masks));
            out[host].push_back(m->forward_sampled(s, g));
            // Every pass above on the host path (the weight-sampling pass's first layer counts
            // once when it takes the fused kernel), none on the torch path.
            const int64_t passes = mlp_host_pass_counter() - passes_before;
            if (host == 0) {
              EXPECT_EQ(passes, 0) << at;
            } else {
              EXPECT_GE(passes, 6) << at;
            }
          }
          MlpImpl::set_host_training(true);
          for (size_t i = 0; i < out[0].size(); ++i) {
            EXPECT_TRUE(torch::equal(out[0][i], out[1][i])) << at << " pass " << i;
            ++compared;
          }
        }
      }
    }
  }
  EXPECT_EQ(compared, 3 * 3 * 2 * 3 * 7);
}

TEST(Mlp, FreshMasksDifferBetweenRows) {
  Mlp net = make_mlp(MlpOptions(3, 1).hidden(64).dropout(0.2));
  at::Generator g = make_generator(17);
  const torch::Tensor x = torch::ones({50, 3});
  const torch::Tensor y = net->forward_sampled(x, g);
  EXPECT_GT(std::get<0>(torch::unique_dim(y, 0)).size(0), 40);
}

TEST(Mlp, SameSeedGivesIdenticalParametersAndSamples) {
  Mlp a = make_mlp(MlpOptions(4, 2).hidden(8), 21), b = make_mlp(MlpOptions(4, 2).hidden(8), 21);
  for (size_t i = 0; i < a->num_linear_layers(); ++i) {
    EXPECT_TRUE(torch::equal(a->weight(i), b->weight(i)));
    EXPECT_TRUE(torch::equal(a->bias(i), b->bias(i)));
  }
  at::Generator ga = make_generator(3), gb = make_generator(3);
  const torch::Tensor x = torch::ones({20, 4});
  EXPECT_TRUE(torch::equal(a->forward_sampled(x, ga), b->forward_sampled(x, gb)));
  Mlp c = make_mlp(MlpOptions(4, 2).hidden(8), 22);
  EXPECT_FALSE(torch::equal(a->weight(0), c->weight(0)));
}

TEST(Mlp, InitialisationFollowsTorchLinearBounds) {
  Mlp net = make_mlp(MlpOptions(16, 3).hidden(64));
  EXPECT_LE(net->weight(0).abs().max().item<double>(), 1.0 / 4.0);
  EXPECT_LE(net->weight(1).abs().max().item<double>(), 1.0 / 8.0);
  EXPECT_GT(net->weight(1).abs().max().item<double>(), 0.9 / 8.0);
}

struct BadMlpOption {
  MlpOptions options;
  const char* fragment;
};

TEST(MlpOptions, EachBadFieldIsNamedWithItsValue) {
  const BadMlpOption cases[] = {
      {MlpOptions(0, 1), "in = 0"},
      {MlpOptions(3, 0), "out = 0"},
      {MlpOptions(3, 1).hidden(0), "hidden = 0"},
      {MlpOptions(3, 1).hidden_layers(0), "hidden_layers = 0"},
      {MlpOptions(3, 1).dropout(1.0), "dropout = 1"},
      {MlpOptions(3, 1).dropout(-0.1), "dropout = -0.1"},
  };
  for (const BadMlpOption& c : cases) {
    try {
      make_mlp(c.options);
      FAIL() << "expected an error containing " << c.fragment;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(c.fragment), std::string::npos) << e.what();
    }
  }
}

TEST(Mlp, WrongInputShapesThrow) {
  Mlp net = make_mlp(MlpOptions(4, 1).hidden(8).dropout(0.1));
  at::Generator g = make_generator(1);
  EXPECT_THROW(net->forward(torch::zeros({3, 5})), std::invalid_argument);
  EXPECT_THROW(net->forward(torch::zeros({3, 4}, torch::kDouble)), std::invalid_argument);
  // Masked pass: not [K, B, in], or masks for a different K.
  EXPECT_THROW(net->forward_masked(torch::zeros({3, 4}), net->sample_masks(3, g)), std::invalid_argument);
  EXPECT_THROW(net->forward_masked(torch::zeros({3, 2, 4}), net->sample_masks(4, g)), std::invalid_argument);
  EXPECT_THROW(net->sample_masks(0, g), std::invalid_argument);
}

TEST(MeanVarOverSamples, IsTheUnbiasedSampleVariance) {
  const torch::Tensor s = torch::tensor({{1.0f, 2.0f}, {3.0f, 2.0f}, {5.0f, 2.0f}});
  const MeanVar mv = mean_var_over_samples(s);
  EXPECT_TRUE(torch::allclose(mv.mean, torch::tensor({3.0f, 2.0f})));
  EXPECT_TRUE(torch::allclose(mv.var, torch::tensor({4.0f, 0.0f})));
  EXPECT_THROW(mean_var_over_samples(torch::ones({1, 3})), std::invalid_argument);
}

TEST(MeanVarOverSamples, EqualsTorchVarMeanAndStaysDifferentiable) {
  at::Generator g = make_generator(47);
  const torch::Tensor x = torch::randn({10, 32, 4}, g) * 3 + 1;
  const auto [ref_var, ref_mean] = torch::var_mean(x, 0, /*unbiased=*/true, /*keepdim=*/false);
  for (const torch::Tensor& in : {x, x.transpose(1, 2).contiguous().transpose(1, 2)}) {  // contiguous or not
    const MeanVar mv = mean_var_over_samples(in);
    ASSERT_EQ(mv.mean.sizes(), ref_mean.sizes());
    EXPECT_TRUE(torch::allclose(mv.mean, ref_mean, 1e-5, 1e-6));
    EXPECT_TRUE(torch::allclose(mv.var, ref_var, 1e-5, 1e-6));
  }
  // With autograd recording, torch's reduction (so gradients flow).
  const torch::Tensor p = x.clone().requires_grad_(true);
  mean_var_over_samples(p).var.sum().backward();
  EXPECT_TRUE(torch::allclose(p.grad(), 2 * (x - ref_mean) / 9, 1e-4, 1e-5));
}

TEST(OneHotActions, EncodesAndRejectsOutOfRange) {
  const torch::Tensor e = one_hot_actions(torch::tensor({1, 0, 1}, torch::kLong), 2);
  EXPECT_TRUE(torch::equal(e, torch::tensor({{0.f, 1.f}, {1.f, 0.f}, {0.f, 1.f}})));
  EXPECT_THROW(one_hot_actions(torch::tensor({2}, torch::kLong), 2), std::invalid_argument);
  EXPECT_THROW(one_hot_actions(torch::tensor({0.5f}), 2), std::invalid_argument);
  EXPECT_THROW(one_hot_actions(torch::tensor({0, -1}, torch::kLong), 2), std::invalid_argument);
  // Any leading shape, strided input included.
  const torch::Tensor idx = torch::tensor({{0, 2}, {1, 1}}, torch::kLong).t();  // [[0, 1], [2, 1]]
  EXPECT_TRUE(torch::equal(one_hot_actions(idx, 3), torch::one_hot(idx.contiguous(), 3).to(torch::kFloat32)));
  EXPECT_EQ(one_hot_actions(torch::zeros({0}, torch::kLong), 4).sizes(), torch::IntArrayRef({0, 4}));
}

}  // namespace
}  // namespace ar
