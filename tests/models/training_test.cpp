// ar::Adam against torch::optim::Adam, and the flat-buffer bookkeeping it relies on.
#include "framework/seeding.h"
#include "models/mlp.h"
#include "models/training.h"
#include "tests/support/temp_dir.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>

#include <cmath>
#include <limits>
#include <torch/torch.h>

namespace ar {
namespace {

TEST(Adam, StepsExactlyLikeTorchAdam) {
  at::Generator ga = make_generator(3), gb = make_generator(3), gx = make_generator(4);
  Mlp a(MlpOptions(5, 2).hidden(16), ga), b(MlpOptions(5, 2).hidden(16), gb);
  Adam ours(*a, 1e-2);
  torch::optim::Adam theirs(b->parameters(), torch::optim::AdamOptions(1e-2));
  for (int step = 0; step < 25; ++step) {
    const torch::Tensor x = torch::randn({8, 5}, gx), y = torch::randn({8, 2}, gx);
    ours.zero_grad();
    torch::mse_loss(a->forward(x), y).backward();
    ours.step();
    theirs.zero_grad();
    torch::mse_loss(b->forward(x), y).backward();
    theirs.step();
  }
  const auto pa = a->parameters(), pb = b->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_TRUE(torch::equal(pa[i], pb[i])) << "parameter " << i << ": max |diff| "
                                            << (pa[i] - pb[i]).abs().max().item<double>();
  }
  EXPECT_EQ(ours.steps(), 25);
  EXPECT_NE(torch_cpu_capability(), "unknown") << "the one-pass step is not the one tested here";
}

TEST(SoftUpdate, EqualsTorchsTwoOpsBitForBit) {
  // Its one-pass kernel against target.mul_(1 - tau).add_(source, tau) under libtorch's own
  // kernels (ctest runs this suite again under the generic cap, where they do not fuse).
  at::Generator g = make_generator(8);
  Mlp a(MlpOptions(5, 3).hidden(33).dropout(0.0), g), b(MlpOptions(5, 3).hidden(33).dropout(0.0), g);
  std::vector<torch::Tensor> expected;
  {
    torch::NoGradGuard no_grad;
    const auto ta = a->parameters(), tb = b->parameters();
    for (size_t i = 0; i < ta.size(); ++i) expected.push_back(ta[i].clone().mul_(1.0 - 0.005).add_(tb[i], 0.005));
  }
  const int64_t version = a->weight(0)._version();
  soft_update(*a, *b, 0.005);
  const auto ta = a->parameters();
  for (size_t i = 0; i < ta.size(); ++i) {
    EXPECT_TRUE(torch::equal(ta[i], expected[i])) << "parameter " << i << " (libtorch " << torch_cpu_capability() << ")";
  }
  // Mlp caches a transposed weight by version: an update the cache cannot see is a stale net.
  EXPECT_GT(a->weight(0)._version(), version);
}

TEST(Adam, ParametersBecomeViewsOfOneBufferWithTheirValuesKept) {
  at::Generator g = make_generator(5);
  Mlp net(MlpOptions(3, 1).hidden(4), g);
  std::vector<torch::Tensor> before;
  for (const torch::Tensor& p : net->parameters()) before.push_back(p.detach().clone());
  Adam opt(*net, 1e-3);
  int64_t total = 0;
  const auto params = net->parameters();
  for (size_t i = 0; i < params.size(); ++i) {
    EXPECT_TRUE(torch::equal(params[i], before[i]));
    EXPECT_EQ(params[i].data_ptr<float>(), opt.flat_parameters().data_ptr<float>() + total);
    total += params[i].numel();
  }
  EXPECT_EQ(opt.flat_parameters().numel(), total);
  // zero_grad keeps the gradients defined (and zero), so backward accumulates into the buffer.
  opt.zero_grad();
  for (const torch::Tensor& p : params) {
    ASSERT_TRUE(p.grad().defined());
    EXPECT_EQ(p.grad().abs().sum().item<double>(), 0.0);
  }
  net->forward(torch::ones({2, 3})).sum().backward();
  double norm = 0;
  for (const torch::Tensor& p : params) norm += p.grad().abs().sum().item<double>();
  EXPECT_GT(norm, 0.0);
}

TEST(Adam, AStepIsSeenByTheMcDropoutKernelsWeightCache) {
  // Regression: Adam writes through its flat buffer; the kernel path of forward_weight_samples
  // caches weight(1) transposed, keyed on the weight's version. Without the version bump in
  // Adam::step the kernel kept using the first weight it saw.
  at::Generator g = make_generator(7);
  Mlp net(MlpOptions(4, 1).hidden(64).dropout(0.1), g);
  Adam opt(*net, 0.05);
  const torch::Tensor x = torch::randn({6, 4}, g);
  for (int step = 0; step < 3; ++step) {
    const DropoutMasks masks = net->sample_masks(5, g);
    {
      torch::NoGradGuard no_grad;
      const torch::Tensor fast = net->forward_weight_samples(x, masks);
      const torch::Tensor dense = net->forward_masked(x.unsqueeze(0).expand({5, 6, 4}).contiguous(), masks);
      EXPECT_TRUE(torch::allclose(fast, dense, 1e-5, 1e-5)) << "after " << step << " steps: max |diff| "
                                                            << (fast - dense).abs().max().item<double>();
    }
    opt.zero_grad();
    net->mse_backward(x, torch::ones({6, 1}), g);
    opt.step();
  }
}

TEST(Adam, RejectsABadLearningRate) {
  at::Generator g = make_generator(0);
  Mlp net(MlpOptions(3, 1), g);
  EXPECT_THROW(Adam(*net, 0.0), std::invalid_argument);
  EXPECT_THROW(make_adam(*net, -1.0), std::invalid_argument);
  EXPECT_THROW(make_adam(*net, std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_THROW(make_adam(*net, std::nan("")), std::invalid_argument);
}

TEST(Optimize, ANonFiniteLossIsADivergenceErrorAndNoStepIsTaken) {
  at::Generator g = make_generator(0);
  Mlp net(MlpOptions(3, 1), g);
  auto opt = make_adam(*net, 1e-2, "V");
  const torch::Tensor before = opt->flat_parameters().clone();
  const torch::Tensor x = torch::randn({4, 3}, g);
  for (float bad : {std::numeric_limits<float>::infinity(), std::nanf("")}) {
    const torch::Tensor target = torch::full({4, 1}, bad);
    try {
      optimize(*opt, torch::mse_loss(net->forward(x), target));
      FAIL() << "no DivergenceError for a loss of " << bad;
    } catch (const DivergenceError& e) {
      EXPECT_EQ(e.quantity(), "V loss");
      EXPECT_NE(std::string(e.what()).find("V loss is"), std::string::npos) << e.what();
    }
    EXPECT_THROW(optimize(*opt, [&] { return static_cast<double>(bad); }), DivergenceError);
  }
  EXPECT_TRUE(torch::equal(before, opt->flat_parameters()));
  EXPECT_EQ(opt->steps(), 0);
  // A finite loss still steps.
  optimize(*opt, torch::mse_loss(net->forward(x), torch::zeros({4, 1})));
  EXPECT_EQ(opt->steps(), 1);
}

TEST(Optimize, AWeightedStepEqualsTheStepOnTheScaledLoss) {
  // Odd steps weighted by w, even ones by 1 (Adam is nearly invariant to a constant scale, so a
  // constant weight would not show). Powers of two scale exactly: both paths agree bit for bit;
  // 0.3 agrees to rounding. Unweighted steps end elsewhere. The tensor overload (d) is the
  // scaled loss's step exactly.
  for (double w : {0.5, 0.25, 0.3}) {
    at::Generator ga = make_generator(7), gb = make_generator(7), gc = make_generator(7), gd = make_generator(7),
                  gx = make_generator(8);
    Mlp a(MlpOptions(5, 2).hidden(16), ga), b(MlpOptions(5, 2).hidden(16), gb), c(MlpOptions(5, 2).hidden(16), gc),
        d(MlpOptions(5, 2).hidden(16), gd);
    auto oa = make_adam(*a, 1e-2), ob = make_adam(*b, 1e-2), oc = make_adam(*c, 1e-2), od = make_adam(*d, 1e-2);
    for (int step = 0; step < 10; ++step) {
      const double ws = step % 2 == 1 ? w : 1.0;
      const torch::Tensor x = torch::randn({8, 5}, gx), y = torch::randn({8, 2}, gx);
      const double la = optimize(*oa, [&] {
        const torch::Tensor l = torch::mse_loss(a->forward(x), y);
        l.backward();
        return l.item<double>();
      }, ws);
      const double lb = optimize(*ob, torch::mse_loss(b->forward(x), y) * ws);
      optimize(*oc, torch::mse_loss(c->forward(x), y));
      const double ld = optimize(*od, torch::mse_loss(d->forward(x), y), ws);
      EXPECT_NEAR(la * ws, lb, 1e-6 * lb) << "the weighted optimize reports the unweighted loss";
      EXPECT_NEAR(la, ld, 1e-6 * la) << "both weighted overloads report the unweighted loss";
    }
    EXPECT_TRUE(torch::equal(ob->flat_parameters(), od->flat_parameters())) << w;
    if (w == 0.3) {
      EXPECT_TRUE(torch::allclose(oa->flat_parameters(), ob->flat_parameters(), 1e-5, 1e-6)) << w;
    } else {
      EXPECT_TRUE(torch::equal(oa->flat_parameters(), ob->flat_parameters())) << w;
    }
    EXPECT_GT((oa->flat_parameters() - oc->flat_parameters()).abs().max().item<double>(), 1e-4) << w;
  }
  at::Generator g = make_generator(0);
  Mlp net(MlpOptions(3, 1), g);
  auto opt = make_adam(*net, 1e-2);
  for (double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(optimize(*opt, [] { return 1.0; }, bad), std::invalid_argument) << bad;
    EXPECT_THROW(optimize(*opt, torch::mse_loss(net->forward(torch::ones({2, 3})), torch::zeros({2, 1})), bad),
                 std::invalid_argument)
        << bad;
  }
  EXPECT_EQ(opt->steps(), 0);
}

TEST(Adam, TorchLoadAfterTheOptimizerIsCaughtAndLoadParametersStaysConnected) {
  namespace fs = std::filesystem;
  const test_support::TempDir scratch("ar_training_test");
  const fs::path& dir = scratch.path();
  at::Generator ga = make_generator(1), gb = make_generator(2), gx = make_generator(3);
  Mlp saved(MlpOptions(3, 2).hidden(8), ga);
  const std::string path = (dir / "net.pt").string();
  save_parameters(*saved, path);
  const torch::Tensor x = torch::randn({16, 3}, gx), y = torch::randn({16, 2}, gx);
  {
    // The pitfall: torch::load replaces the parameters' storage, so Adam's flat buffer no longer
    // backs the module and a step would leave it unchanged without a word.
    Mlp net(MlpOptions(3, 2).hidden(8), gb);
    auto opt = make_adam(*net, 1e-2, "V");
    torch::save(saved, (dir / "torch.pt").string());
    torch::load(net, (dir / "torch.pt").string());
    try {
      optimize(*opt, torch::mse_loss(net->forward(x), y));
      FAIL() << "a disconnected optimizer stepped";
    } catch (const std::logic_error& e) {
      EXPECT_NE(std::string(e.what()).find("load_parameters"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("Adam (V)"), std::string::npos) << e.what();
    }
  }
  // load_parameters copies in place: the net equals the saved one, and steps still move it.
  Mlp net(MlpOptions(3, 2).hidden(8), gb);
  auto opt = make_adam(*net, 1e-2);
  load_parameters(*net, path);
  EXPECT_TRUE(torch::equal(net->forward(x), saved->forward(x))) << "the loaded net computes what the saved one does";
  const torch::Tensor before = opt->flat_parameters().clone();
  const torch::Tensor w0 = net->weight(0).clone();
  optimize(*opt, torch::mse_loss(net->forward(x), y));
  EXPECT_FALSE(torch::equal(net->weight(0), w0)) << "the step reached the module";
  EXPECT_FALSE(torch::equal(opt->flat_parameters(), before));
  // A file of another architecture is refused by name, and nothing is copied.
  Mlp wide(MlpOptions(3, 2).hidden(9), ga);
  const torch::Tensor kept = wide->weight(0).clone();
  try {
    load_parameters(*wide, path);
    FAIL() << "loaded a file of another architecture";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("expected"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(torch::equal(wide->weight(0), kept));
  EXPECT_THROW(load_parameters(*net, (dir / "absent.pt").string()), std::runtime_error);
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos);
}

}  // namespace
}  // namespace ar
