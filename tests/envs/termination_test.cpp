// Batched termination functions against the scalar tests.
#include "envs/cartpole.h"
#include "envs/registry.h"
#include "envs/termination.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <random>

namespace ar {
namespace {

using C = CartPoleConstants;

// States scattered around both thresholds, including values exactly on them and one float
// ulp either side, so that rounding of the thresholds would show.
std::vector<Eigen::Vector4d> states_near_thresholds() {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector4d> out;
  for (int i = 0; i < 2000; ++i) {
    out.emplace_back(2.4 + 0.01 * u(rng), u(rng), 0.2094 + 0.001 * u(rng), u(rng));
    out.emplace_back(-2.4 + 0.01 * u(rng), u(rng), -0.2094 - 0.001 * u(rng), u(rng));
    out.emplace_back(3 * u(rng), u(rng), 0.3 * u(rng), u(rng));
  }
  for (double x : {C::kXThreshold, -C::kXThreshold}) {
    const float f = static_cast<float>(x);
    for (double v : {x, static_cast<double>(f), static_cast<double>(std::nextafter(f, 10.f)),
                     static_cast<double>(std::nextafter(f, -10.f))}) {
      out.emplace_back(v, 0, 0, 0);
    }
  }
  for (double th : {C::kThetaThresholdRadians, -C::kThetaThresholdRadians}) {
    const float f = static_cast<float>(th);
    for (double v : {th, static_cast<double>(f), static_cast<double>(std::nextafter(f, 10.f)),
                     static_cast<double>(std::nextafter(f, -10.f))}) {
      out.emplace_back(0, 0, v, 0);
    }
  }
  return out;
}

TEST(CartPoleTerminal, BatchedDoubleEqualsScalarOnEveryState) {
  const auto states = states_near_thresholds();
  torch::Tensor t = torch::empty({static_cast<int64_t>(states.size()), 4}, torch::kDouble);
  for (size_t i = 0; i < states.size(); ++i)
    for (int j = 0; j < 4; ++j) t[i][j] = states[i][j];
  const torch::Tensor got = cartpole_terminal(t);
  ASSERT_EQ(got.sizes(), torch::IntArrayRef({static_cast<int64_t>(states.size())}));
  ASSERT_EQ(got.scalar_type(), torch::kBool);
  int64_t terminal = 0;
  for (size_t i = 0; i < states.size(); ++i) {
    EXPECT_EQ(got[i].item<bool>(), cartpole_terminated(states[i])) << states[i].transpose();
    terminal += cartpole_terminated(states[i]);
  }
  // Both outcomes occur, so the comparison above is not vacuous.
  EXPECT_GT(terminal, 1000);
  EXPECT_LT(terminal, static_cast<int64_t>(states.size()) - 1000);
}

TEST(CartPoleTerminal, BatchedFloatEqualsScalarOnTheWidenedFloats) {
  const auto states = states_near_thresholds();
  torch::Tensor t = torch::empty({static_cast<int64_t>(states.size()), 4}, torch::kFloat32);
  for (size_t i = 0; i < states.size(); ++i)
    for (int j = 0; j < 4; ++j) t[i][j] = static_cast<float>(states[i][j]);
  const torch::Tensor got = cartpole_terminal(t);
  for (size_t i = 0; i < states.size(); ++i) {
    const Eigen::Vector4d widened = states[i].cast<float>().cast<double>();
    EXPECT_EQ(got[i].item<bool>(), cartpole_terminated(widened)) << widened.transpose();
  }
}

TEST(CartPoleTerminal, RejectsWrongShapes) {
  EXPECT_THROW(cartpole_terminal(torch::zeros({5, 3})), std::invalid_argument);
  EXPECT_THROW(cartpole_terminal(torch::zeros({4})), std::invalid_argument);
  EXPECT_THROW(cartpole_terminal(torch::zeros({2, 4}, torch::kLong)), std::invalid_argument);
}

TEST(TerminationFn, EveryKnownEnvHasOneAndCartPolesMatchTheEnv) {
  for (const std::string& id : known_env_ids()) {
    const TerminationFn fn = termination_fn(id);
    ASSERT_TRUE(fn) << id;
    if (make_env(id)->id().rfind("CartPole", 0) != 0) continue;
    const torch::Tensor states = torch::tensor({{0.0f, 0.0f, 0.0f, 0.0f}, {3.0f, 0.0f, 0.0f, 0.0f}});
    EXPECT_TRUE(torch::equal(fn(states), torch::tensor({false, true}))) << id;
  }
  EXPECT_THROW(termination_fn("nope"), std::invalid_argument);
}

TEST(NeverTerminal, IsAllFalse) {
  const torch::Tensor got = never_terminal(torch::zeros({7, 3}));
  EXPECT_EQ(got.sizes(), torch::IntArrayRef({7}));
  EXPECT_FALSE(got.any().item<bool>());
}

}  // namespace
}  // namespace ar
