// ReplayBuffer: ring semantics, uniform sampling, statistics, errors.
#include "framework/replay.h"
#include "framework/seeding.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <utility>
#include <vector>

namespace ar {
namespace {

Eigen::VectorXf vec(float a, float b) { return (Eigen::VectorXf(2) << a, b).finished(); }

TEST(ReplayBuffer, StoresTransitionsInOrderUntilFull) {
  ReplayBuffer r(ReplayOptions(2).capacity(4));
  EXPECT_EQ(r.size(), 0);
  r.add(vec(1, 2), 1, 0.5, vec(3, 4), true, false);
  EXPECT_EQ(r.size(), 1);
  const TransitionBatch b = r.gather(torch::tensor({0}, torch::kLong));
  EXPECT_TRUE(torch::equal(b.states, torch::tensor({{1.f, 2.f}})));
  EXPECT_TRUE(torch::equal(b.next_states, torch::tensor({{3.f, 4.f}})));
  EXPECT_EQ(b.actions.item<int64_t>(), 1);
  EXPECT_FLOAT_EQ(b.rewards.item<float>(), 0.5f);
  EXPECT_TRUE(b.terminated.item<bool>());
  EXPECT_FALSE(b.truncated.item<bool>());
}

TEST(ReplayBuffer, WrapsAroundOverwritingTheOldest) {
  ReplayBuffer r(ReplayOptions(2).capacity(3));
  for (int i = 0; i < 5; ++i) r.add(vec(i, 0), i % 2, i, vec(i + 1, 0), false, i == 4);
  EXPECT_EQ(r.size(), 3);
  EXPECT_EQ(r.next_slot(), 2);
  // Slots hold transitions 3, 4, 2 (0 and 1 were overwritten).
  const TransitionBatch b = r.gather(torch::tensor({0, 1, 2}, torch::kLong));
  EXPECT_TRUE(torch::equal(b.rewards, torch::tensor({3.f, 4.f, 2.f})));
  EXPECT_TRUE(torch::equal(b.truncated, torch::tensor({false, true, false})));
}

TEST(ReplayBuffer, SamplingReachesEverySlotUniformly) {
  const int64_t cap = 10;
  ReplayBuffer r(ReplayOptions(2).capacity(cap));
  for (int i = 0; i < 13; ++i) r.add(vec(i, 0), 0, i, vec(0, 0), false, false);
  at::Generator g = make_generator(3);
  const int64_t n = 20000;
  const TransitionBatch b = r.sample(n, g);
  ASSERT_EQ(b.size(), n);
  // Rewards identify transitions: the 10 stored ones are 3..12.
  const torch::Tensor counts = torch::bincount(b.rewards.to(torch::kLong), {}, 13);
  EXPECT_EQ(counts.narrow(0, 0, 3).sum().item<int64_t>(), 0) << "overwritten transitions sampled";
  for (int64_t i = 3; i < 13; ++i) {
    // Binomial(20000, 0.1): mean 2000, sd 42; 5 sd bound.
    EXPECT_NEAR(counts[i].item<int64_t>(), 2000, 212) << "transition " << i;
  }
}

TEST(ReplayBuffer, SampleRowsStayConsistent) {
  ReplayBuffer r(ReplayOptions(2).capacity(50));
  for (int i = 0; i < 50; ++i) r.add(vec(i, -i), i % 2, i, vec(i + 0.5f, 0), i % 3 == 0, false);
  at::Generator g = make_generator(4);
  const TransitionBatch b = r.sample(200, g);
  EXPECT_TRUE(torch::equal(b.states.select(1, 0), b.rewards));
  EXPECT_TRUE(torch::equal(b.next_states.select(1, 0), b.rewards + 0.5f));
  EXPECT_TRUE(torch::equal(b.actions, b.rewards.to(torch::kLong) % 2));
  EXPECT_TRUE(torch::equal(b.terminated, (b.rewards.to(torch::kLong) % 3) == 0));
}

TEST(ReplayBuffer, SameGeneratorSeedGivesIdenticalBatches) {
  ReplayBuffer r(ReplayOptions(2).capacity(100));
  for (int i = 0; i < 100; ++i) r.add(vec(i, i), 0, i, vec(i, i), false, false);
  at::Generator g1 = make_generator(9), g2 = make_generator(9), g3 = make_generator(10);
  const TransitionBatch a = r.sample(32, g1), b = r.sample(32, g2), c = r.sample(32, g3);
  EXPECT_TRUE(torch::equal(a.states, b.states));
  EXPECT_FALSE(torch::equal(a.states, c.states));
}

TEST(ReplayBuffer, StateVarianceIsThePopulationVarianceOfStoredStates) {
  ReplayBuffer r(ReplayOptions(2).capacity(3));
  EXPECT_THROW(r.state_variance(), std::logic_error);
  r.add(vec(1, 5), 0, 0, vec(0, 0), false, false);
  r.add(vec(2, 5), 0, 0, vec(0, 0), false, false);
  r.add(vec(3, 5), 0, 0, vec(0, 0), false, false);
  EXPECT_TRUE(torch::allclose(r.state_variance(), torch::tensor({2.f / 3.f, 0.f})));
  // After wrap-around only the stored states count: {4, 2, 3}.
  r.add(vec(4, 5), 0, 0, vec(0, 0), false, false);
  EXPECT_TRUE(torch::allclose(r.state_variance(), torch::tensor({2.f / 3.f, 0.f})));
  r.add(vec(10, 5), 0, 0, vec(0, 0), false, false);  // {4, 10, 3}: mean 17/3
  const float m = 17.f / 3.f;
  const float var = ((4 - m) * (4 - m) + (10 - m) * (10 - m) + (3 - m) * (3 - m)) / 3;
  EXPECT_NEAR(r.state_variance()[0].item<float>(), var, 1e-5);
}

TEST(ReplayBuffer, ContinuousActionsAreStoredAsVectors) {
  ReplayBuffer r(ReplayOptions(2).action_dim(1).capacity(5));
  EXPECT_FALSE(r.discrete_actions());
  r.add(vec(0, 0), (Eigen::VectorXf(1) << 1.5f).finished(), -2.0, vec(1, 1), false, false);
  at::Generator g = make_generator(0);
  const TransitionBatch b = r.sample(3, g);
  EXPECT_EQ(b.actions.sizes(), torch::IntArrayRef({3, 1}));
  EXPECT_FLOAT_EQ(b.actions[0][0].item<float>(), 1.5f);
  EXPECT_THROW(r.add(vec(0, 0), 1, 0.0, vec(0, 0), false, false), std::invalid_argument);
  EXPECT_THROW(r.add(vec(0, 0), Eigen::VectorXf::Zero(2), 0.0, vec(0, 0), false, false), std::invalid_argument);
}

TEST(ReplayBuffer, BadInputThrowsNamingTheProblem) {
  ReplayBuffer r(ReplayOptions(2).capacity(5));
  at::Generator g = make_generator(0);
  EXPECT_THROW(r.sample(4, g), std::logic_error);
  try {
    r.add(Eigen::VectorXf::Zero(3), 0, 0.0, vec(0, 0), false, false);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sizes 3 and 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(r.add(vec(0, NAN), 0, 0.0, vec(0, 0), false, false), std::invalid_argument);
  r.add(vec(0, 0), 0, 0.0, vec(0, 0), false, false);
  EXPECT_THROW(r.sample(0, g), std::invalid_argument);
  for (const auto& [o, frag] : {std::pair{ReplayOptions(0), "state_dim = 0"},
                                 std::pair{ReplayOptions(2).capacity(0), "capacity = 0"},
                                 std::pair{ReplayOptions(2).action_dim(-1), "action_dim = -1"}}) {
    try {
      ReplayBuffer bad(o);
      FAIL() << frag;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(frag), std::string::npos) << e.what();
    }
  }
}

TEST(NearestReplayDistance, IsTheNearestStoredStateInReplayStandardDeviations) {
  // States (0,0), (2,0), (0,4), (2,4): population SDs 1 and 2.
  ReplayBuffer r(ReplayOptions(2).capacity(8));
  for (const auto& [x, y] : std::vector<std::pair<float, float>>{{0, 0}, {2, 0}, {0, 4}, {2, 4}}) {
    r.add((Eigen::VectorXf(2) << x, y).finished(), 0, 0.0, Eigen::VectorXf::Zero(2), false, false);
  }
  const torch::Tensor q = torch::tensor({{1.0f, 0.0f}, {0.0f, 1.0f}, {3.0f, 5.0f}, {2.0f, 4.0f}});
  const torch::Tensor d = nearest_replay_distance(r, q, 100);
  ASSERT_EQ(d.scalar_type(), torch::kDouble);
  EXPECT_DOUBLE_EQ(d[0].item<double>(), 1.0);
  EXPECT_DOUBLE_EQ(d[1].item<double>(), 0.5);
  EXPECT_DOUBLE_EQ(d[2].item<double>(), std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(d[3].item<double>(), 0.0);
  // Two references of four: slots 0 and 2, (0,0) and (0,4); the SDs are still all states'.
  const torch::Tensor d2 = nearest_replay_distance(r, torch::tensor({{2.0f, 0.0f}}), 2);
  EXPECT_DOUBLE_EQ(d2[0].item<double>(), 2.0);
  EXPECT_THROW(nearest_replay_distance(r, torch::zeros({1, 3}), 10), std::invalid_argument);
  EXPECT_THROW(nearest_replay_distance(r, q, 0), std::invalid_argument);
  EXPECT_THROW(nearest_replay_distance(ReplayBuffer(ReplayOptions(2).capacity(4)), q, 10), std::logic_error);
}

}  // namespace
}  // namespace ar
