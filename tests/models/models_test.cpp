// DynamicsModel, RewardModel and ValueModel: shapes, normalization, MC statistics, options.
#include "framework/seeding.h"
#include "models/kernels/elementwise.h"
#include "models/models.h"
#include "models/normalizer.h"
#include "models/training.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <limits>

namespace ar {
namespace {

template <typename Options>
void expect_rejected(const Options& o, const std::string& fragment) {
  try {
    o.validate();
    FAIL() << "expected an error containing " << fragment;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(ModelOptions, DefaultsAreThePapers) {
  const DynamicsModelOptions f(4, 2);
  EXPECT_EQ(f.hidden(), 8);
  EXPECT_EQ(f.hidden_layers(), 2);
  EXPECT_DOUBLE_EQ(f.dropout(), 0.05);
  EXPECT_DOUBLE_EQ(f.lr(), 1e-3);
  const RewardModelOptions r(4, 2);
  EXPECT_EQ(r.hidden(), 8);
  EXPECT_DOUBLE_EQ(r.dropout(), 0.0);
  const ValueModelOptions v(4);
  EXPECT_EQ(v.hidden(), 256);
  EXPECT_EQ(v.hidden_layers(), 2);
  EXPECT_DOUBLE_EQ(v.dropout(), 0.05);
}

TEST(ModelOptions, EachBadFieldIsNamedWithItsValue) {
  expect_rejected(DynamicsModelOptions(0, 2), "DynamicsModelOptions: state_dim = 0");
  expect_rejected(DynamicsModelOptions(4, 0), "DynamicsModelOptions: action_dim = 0");
  expect_rejected(DynamicsModelOptions(4, 2).hidden(0), "DynamicsModelOptions: hidden = 0");
  expect_rejected(DynamicsModelOptions(4, 2).hidden_layers(0), "hidden_layers = 0");
  expect_rejected(DynamicsModelOptions(4, 2).dropout(1.0), "DynamicsModelOptions: dropout = 1");
  expect_rejected(DynamicsModelOptions(4, 2).lr(0.0), "DynamicsModelOptions: lr = 0");
  expect_rejected(RewardModelOptions(4, 2).dropout(-0.5), "RewardModelOptions: dropout = -0.5");
  expect_rejected(RewardModelOptions(-1, 2), "RewardModelOptions: state_dim = -1");
  expect_rejected(ValueModelOptions(4).hidden(0), "ValueModelOptions: hidden = 0");
  expect_rejected(ValueModelOptions(4).dropout(2.0), "ValueModelOptions: dropout = 2");
  // Constructors validate too.
  at::Generator g = make_generator(0);
  EXPECT_THROW(DynamicsModel(DynamicsModelOptions(4, 2).dropout(1.5), g), std::invalid_argument);
  EXPECT_THROW(ValueModel(ValueModelOptions(0), g), std::invalid_argument);
}

TEST(DynamicsModel, PredictsTheStatePlusTheDenormalizedDifference) {
  at::Generator g = make_generator(1);
  DynamicsModel f(DynamicsModelOptions(3, 2).dropout(0.0), g);
  {
    // A zero output layer predicts a zero normalized difference: s' = s + target mean.
    torch::NoGradGuard no_grad;
    const Mlp& net = f->net();
    net->weight(2).zero_();
    net->bias(2).zero_();
  }
  const torch::Tensor s = torch::randn({5, 3}, g);
  const torch::Tensor a = one_hot_actions(torch::tensor({0, 1, 1, 0, 1}, torch::kLong), 2);
  EXPECT_TRUE(torch::equal(f->predict(s, a), s));
  // Fit normalization on data whose difference has mean (1, 2, 3): the prediction shifts by it.
  const torch::Tensor s2 = s + torch::tensor({1.0f, 2.0f, 3.0f});
  f->fit_normalization(s, a, s2);
  EXPECT_TRUE(torch::allclose(f->target_normalizer()->mean(), torch::tensor({1.0f, 2.0f, 3.0f})));
  EXPECT_TRUE(torch::allclose(f->predict(s, a), s2, 1e-6, 1e-6));
}

TEST(DynamicsModel, NormalizationUsesPopulationStatisticsAndGuardsConstantColumns) {
  at::Generator g = make_generator(2);
  DynamicsModel f(DynamicsModelOptions(2, 2), g);
  const torch::Tensor s = torch::tensor({{0.0f, 1.0f}, {2.0f, 1.0f}});
  const torch::Tensor a = torch::tensor({{1.0f, 0.0f}, {1.0f, 0.0f}});  // one action only
  const torch::Tensor s2 = s + torch::tensor({{1.0f, 0.0f}, {3.0f, 0.0f}});
  f->fit_normalization(s, a, s2);
  EXPECT_TRUE(torch::allclose(f->input_normalizer()->mean(), torch::tensor({1.0f, 1.0f, 1.0f, 0.0f})));
  // Column 0 has population std 1; the constant columns fall back to 1.
  EXPECT_TRUE(torch::allclose(f->input_normalizer()->std(), torch::ones({4})));
  EXPECT_TRUE(torch::allclose(f->target_normalizer()->mean(), torch::tensor({2.0f, 0.0f})));
  EXPECT_TRUE(torch::allclose(f->target_normalizer()->std(), torch::tensor({1.0f, 1.0f})));
}

TEST(Normalizer, HostLoopsEqualTorchsOpsBitForBitAndAutogradStillFollows) {
  at::Generator g = make_generator(12);
  Normalizer n(7);
  n->fit(torch::randn({50, 7}, g) * 3 + 1);
  const torch::Tensor a = torch::randn({4, 5, 3}, g), b = torch::randn({4, 5, 4}, g), x = torch::cat({a, b}, -1);
  const torch::Tensor base = torch::randn({4, 5, 7}, g);
  torch::Tensor want_norm, want_denorm, want_add;
  {
    // The torch ops the host loops replace (their results through libtorch's kernels).
    torch::NoGradGuard no_grad;
    const torch::Tensor diff = x - n->mean();
    want_norm = diff / n->std();
    const torch::Tensor scaled = x * n->std();
    want_denorm = scaled + n->mean();
    want_add = base + want_denorm;
  }
  EXPECT_TRUE(torch::equal(n->normalize(x), want_norm));
  EXPECT_TRUE(torch::equal(n->normalize_concat(a, b), want_norm));
  // A strided view (an expanded action) is read as its values.
  EXPECT_TRUE(torch::equal(n->normalize_concat(a, b[0].unsqueeze(0).expand({4, 5, 4})),
                           n->normalize(torch::cat({a, b[0].unsqueeze(0).expand({4, 5, 4})}, -1))));
  EXPECT_TRUE(torch::equal(n->denormalize(x), want_denorm));
  EXPECT_TRUE(torch::equal(n->add_denormalized(base, x), want_add));
  // An input that autograd follows takes the torch ops: its gradient arrives.
  const torch::Tensor xg = x.clone().requires_grad_(true);
  n->add_denormalized(base, n->normalize(xg)).sum().backward();
  ASSERT_TRUE(xg.grad().defined());
  EXPECT_TRUE(torch::allclose(xg.grad(), torch::ones_like(x)));
}

TEST(Kernels, QAssembleEqualsTorchsOpsBitForBit) {
  // Q = r + gamma * (v * alive) as VLearningAgent::q_values computed it with torch ops, on values
  // whose roundings differ between one rounding and two (and a NaN, an inf and a -0 in v).
  at::Generator g = make_generator(9);
  const int64_t n = 4096;
  torch::Tensor r = torch::randn({n}, g) * 50, v = torch::randn({n}, g) * 300;
  v[0] = std::numeric_limits<float>::quiet_NaN();
  v[1] = std::numeric_limits<float>::infinity();
  v[2] = -0.0f;
  const torch::Tensor term = torch::rand({n}, g) < 0.3;
  term[1] = true;
  term[2] = true;
  for (const double gamma : {0.99, 0.9, 1.0 / 3.0}) {
    for (const bool with_term : {true, false}) {
      const torch::Tensor vv = with_term ? v * term.logical_not().to(torch::kFloat32) : v;
      const torch::Tensor want = r + gamma * vv;
      torch::Tensor got = torch::empty({n});
      kernels::q_assemble(r.data_ptr<float>(), v.data_ptr<float>(), with_term ? term.data_ptr<bool>() : nullptr,
                          static_cast<float>(gamma), n, got.data_ptr<float>());
      // Bitwise, so that NaN equals NaN and -0 is not 0.
      EXPECT_TRUE(torch::equal(got.view(torch::kInt32), want.view(torch::kInt32)))
          << "gamma " << gamma << (with_term ? " with" : " without") << " the terminal term";
    }
  }
}

TEST(DynamicsModel, MaskedParticlesShareTheirMaskAndBroadcastActions) {
  at::Generator g = make_generator(3);
  DynamicsModel f(DynamicsModelOptions(4, 2).dropout(0.3).hidden(16), g);
  const int64_t k = 5, b = 3;
  const torch::Tensor s = torch::randn({b, 4}, g);
  const torch::Tensor a = one_hot_actions(torch::tensor({0, 1, 0}, torch::kLong), 2);
  const DropoutMasks masks = f->sample_masks(k, g);
  const torch::Tensor particles = s.unsqueeze(0).expand({k, b, 4});
  const torch::Tensor out = f->predict_masked(particles, a, masks);
  ASSERT_EQ(out.sizes(), torch::IntArrayRef({k, b, 4}));
  EXPECT_TRUE(torch::equal(out, f->predict_masked(particles, a.unsqueeze(0).expand({k, b, 2}), masks)));
  EXPECT_FALSE(torch::equal(out[0], out[1]));
}

TEST(DynamicsModel, McVarianceIsZeroWithoutDropoutAndPositiveWithIt) {
  at::Generator g = make_generator(4);
  const torch::Tensor s = torch::randn({6, 4}, g);
  const torch::Tensor a = one_hot_actions(torch::zeros({6}, torch::kLong), 2);
  DynamicsModel det(DynamicsModelOptions(4, 2).dropout(0.0), g);
  const MeanVar d = det->predict_mc(s, a, 10, g);
  EXPECT_EQ(d.var.abs().max().item<double>(), 0.0);
  EXPECT_TRUE(torch::allclose(d.mean, det->predict(s, a), 1e-6, 1e-6));
  DynamicsModel mc(DynamicsModelOptions(4, 2).dropout(0.05), g);
  const MeanVar m = mc->predict_mc(s, a, 10, g);
  ASSERT_EQ(m.var.sizes(), torch::IntArrayRef({6, 4}));
  EXPECT_GT(m.var.min().item<double>(), 0.0);
  EXPECT_THROW(mc->predict_mc(s, a, 1, g), std::invalid_argument);
}

TEST(DynamicsModel, WrongShapesThrowNamingThem) {
  at::Generator g = make_generator(5);
  DynamicsModel f(DynamicsModelOptions(4, 2), g);
  try {
    f->predict(torch::zeros({3, 4}), torch::zeros({3, 3}));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[3, 3]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("actions [..., 2]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(f->predict(torch::zeros({3, 4}), torch::zeros({2, 2})), std::invalid_argument);
  EXPECT_THROW(f->predict_masked(torch::zeros({3, 4}), torch::zeros({3, 2}), f->sample_masks(3, g)),
               std::invalid_argument);
}

TEST(DynamicsModel, LearnsALinearSystem) {
  // s' = s + 0.1 * (2a - 1) on every coordinate: a clean signal the 8-unit net fits quickly.
  at::Generator g = make_generator(6);
  DynamicsModel f(DynamicsModelOptions(2, 2).dropout(0.05), g);
  auto opt = make_adam(*f, 1e-2);
  const torch::Tensor s = torch::rand({512, 2}, g) * 2 - 1;
  const torch::Tensor idx = torch::randint(0, 2, {512}, g, torch::kLong);
  const torch::Tensor a = one_hot_actions(idx, 2);
  const torch::Tensor s2 = s + 0.1 * (2 * idx.to(torch::kFloat32) - 1).unsqueeze(1);
  f->fit_normalization(s, a, s2);
  const double before = torch::mse_loss(f->predict(s, a), s2).item<double>();
  for (int i = 0; i < 300; ++i) optimize(*opt, f->loss(s, a, s2, g));
  const double after = torch::mse_loss(f->predict(s, a), s2).item<double>();
  EXPECT_LT(after, 0.05 * before) << "before " << before << " after " << after;
}

TEST(RewardModel, PredictsOneValuePerTransitionAndLearnsAConstant) {
  at::Generator g = make_generator(7);
  RewardModel r(RewardModelOptions(4, 2), g);
  const torch::Tensor s = torch::randn({64, 4}, g), s2 = torch::randn({64, 4}, g);
  const torch::Tensor a = one_hot_actions(torch::randint(0, 2, {64}, g, torch::kLong), 2);
  ASSERT_EQ(r->predict(s, a, s2).sizes(), torch::IntArrayRef({64}));
  // No dropout by default: a sample is the deterministic prediction.
  EXPECT_TRUE(torch::equal(r->predict_sampled(s, a, s2, g), r->predict(s, a, s2)));
  auto opt = make_adam(*r, 1e-2);
  const torch::Tensor ones = torch::ones({64});
  for (int i = 0; i < 300; ++i) optimize(*opt, r->loss(s, a, s2, ones, g));
  EXPECT_LT((r->predict(s, a, s2) - 1).abs().max().item<double>(), 0.05);
  EXPECT_THROW(r->loss(s, a, s2, torch::ones({3}), g), std::invalid_argument);
}

TEST(ValueModel, SamplesHaveShapeKByBAndMcVarianceFollowsDropout) {
  at::Generator g = make_generator(8);
  const torch::Tensor s = torch::randn({5, 4}, g);
  ValueModel v(ValueModelOptions(4), g);
  const torch::Tensor samples = v->samples(s, 10, g);
  ASSERT_EQ(samples.sizes(), torch::IntArrayRef({10, 5}));
  const MeanVar mv = v->predict_mc(s, 10, g);
  EXPECT_GT(mv.var.min().item<double>(), 0.0);
  ValueModel det(ValueModelOptions(4).dropout(0.0), g);
  EXPECT_EQ(det->predict_mc(s, 10, g).var.abs().max().item<double>(), 0.0);
  EXPECT_THROW(v->predict(torch::zeros({5, 3})), std::invalid_argument);
  EXPECT_THROW(v->loss(s, torch::zeros({4}), g), std::invalid_argument);
}

TEST(ValueModel, McMeanConvergesToTheAverageOfManySamples) {
  // Statistical bound: the K = 2000 MC mean is within a few standard errors of the K = 20000 one.
  at::Generator g = make_generator(9);
  ValueModel v(ValueModelOptions(4).dropout(0.2).hidden(64), g);
  const torch::Tensor s = torch::randn({3, 4}, g);
  const MeanVar big = v->predict_mc(s, 20000, g);
  const MeanVar small = v->predict_mc(s, 2000, g);
  const torch::Tensor se = (big.var / 2000).sqrt();
  EXPECT_TRUE(((small.mean - big.mean).abs() < 5 * se + 1e-6).all().item<bool>());
}

TEST(Models, SameSeedGivesIdenticalModelsAndSamples) {
  auto build = [](uint64_t seed) {
    at::Generator g = make_generator(seed);
    DynamicsModel f(DynamicsModelOptions(4, 2), g);
    ValueModel v(ValueModelOptions(4), g);
    const torch::Tensor s = torch::ones({3, 4});
    const torch::Tensor a = one_hot_actions(torch::tensor({0, 1, 0}, torch::kLong), 2);
    return std::make_pair(f->predict_mc(s, a, 10, g).mean, v->samples(s, 10, g));
  };
  const auto a = build(42), b = build(42), c = build(43);
  EXPECT_TRUE(torch::equal(a.first, b.first));
  EXPECT_TRUE(torch::equal(a.second, b.second));
  EXPECT_FALSE(torch::equal(a.second, c.second));
}

TEST(Models, LossBackwardEqualsAutogradOnTheLoss) {
  at::Generator g = make_generator(50);
  const torch::Tensor s = torch::randn({16, 4}, g), s2 = s + 0.1 * torch::randn({16, 4}, g);
  const torch::Tensor a = one_hot_actions(torch::randint(0, 2, {16}, g), 2), rew = torch::randn({16}, g);
  const auto grads = [](const torch::nn::Module& m) {
    std::vector<torch::Tensor> out;
    for (const torch::Tensor& p : m.parameters()) out.push_back(p.grad().clone());
    return out;
  };
  const auto expect_same = [](const std::vector<torch::Tensor>& x, const std::vector<torch::Tensor>& y, const char* what) {
    ASSERT_EQ(x.size(), y.size());
    for (size_t i = 0; i < x.size(); ++i) EXPECT_TRUE(torch::allclose(x[i], y[i], 1e-5, 1e-6)) << what << " " << i;
  };
  {
    at::Generator i1 = make_generator(1), i2 = make_generator(1), d1 = make_generator(2), d2 = make_generator(2);
    DynamicsModel f1(DynamicsModelOptions(4, 2), i1), f2(DynamicsModelOptions(4, 2), i2);
    f1->fit_normalization(s, a, s2);
    f2->fit_normalization(s, a, s2);
    const double l1 = f1->loss_backward(s, a, s2, d1);
    const torch::Tensor l2 = f2->loss(s, a, s2, d2);
    l2.backward();
    EXPECT_NEAR(l1, l2.item<double>(), 1e-6);
    expect_same(grads(*f1), grads(*f2), "f");
  }
  {
    at::Generator i1 = make_generator(3), i2 = make_generator(3), d1 = make_generator(4), d2 = make_generator(4);
    RewardModel r1(RewardModelOptions(4, 2), i1), r2(RewardModelOptions(4, 2), i2);
    const double l1 = r1->loss_backward(s, a, s2, rew, d1);
    const torch::Tensor l2 = r2->loss(s, a, s2, rew, d2);
    l2.backward();
    EXPECT_NEAR(l1, l2.item<double>(), 1e-6);
    expect_same(grads(*r1), grads(*r2), "r");
  }
  {
    at::Generator i1 = make_generator(5), i2 = make_generator(5), d1 = make_generator(6), d2 = make_generator(6);
    ValueModel v1(ValueModelOptions(4), i1), v2(ValueModelOptions(4), i2);
    const double l1 = v1->loss_backward(s, rew, d1);
    const torch::Tensor l2 = v2->loss(s, rew, d2);
    l2.backward();
    EXPECT_NEAR(l1, l2.item<double>(), 1e-6);
    expect_same(grads(*v1), grads(*v2), "V");
    EXPECT_THROW(v1->loss_backward(s, rew.narrow(0, 0, 3), d1), std::invalid_argument);
  }
}

TEST(Training, MakeAdamRejectsABadLearningRate) {
  at::Generator g = make_generator(0);
  ValueModel v(ValueModelOptions(4), g);
  EXPECT_THROW(make_adam(*v, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace ar
