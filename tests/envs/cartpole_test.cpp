// CartPole against a hand derivation and Gymnasium's semantics.
#include "envs/cartpole.h"
#include "envs/registry.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace ar {
namespace {

using C = CartPoleConstants;

// A PD controller on the pole that balances for well over 500 steps from rest.
int64_t balance(const Eigen::VectorXd& s) {
  return (s[2] + 0.5 * s[3] + 0.01 * s[0] + 0.1 * s[1]) > 0 ? 1 : 0;
}

TEST(CartPoleStep, FromRestMatchesTheClosedForm) {
  // At rest with theta = 0: temp = F / M = 100/11, thetaacc = -temp / (l (4/3 - mp/M)) = -600/41,
  // xacc = temp - mp l thetaacc / M = 400/41. Positions do not move (explicit Euler).
  const Eigen::Vector4d right = cartpole_step(Eigen::Vector4d::Zero(), 1);
  EXPECT_EQ(right[0], 0.0);
  EXPECT_NEAR(right[1], 0.02 * 400.0 / 41.0, 1e-16);
  EXPECT_EQ(right[2], 0.0);
  EXPECT_NEAR(right[3], -0.02 * 600.0 / 41.0, 1e-16);
  const Eigen::Vector4d left = cartpole_step(Eigen::Vector4d::Zero(), 0);
  EXPECT_EQ(left, -right);
}

TEST(CartPoleStep, PositionsAdvanceWithTheOldVelocities) {
  const Eigen::Vector4d s(0.1, 0.7, -0.05, 1.3);
  const Eigen::Vector4d n = cartpole_step(s, 1);
  EXPECT_EQ(n[0], 0.1 + 0.02 * 0.7);
  EXPECT_EQ(n[2], -0.05 + 0.02 * 1.3);
}

TEST(CartPoleStep, GravityPullsATiltedPoleFurther) {
  // Hand derivation at theta = 0.1, all velocities 0, action 1 (F = +10):
  const double th = 0.1, c = std::cos(th), s = std::sin(th);
  const double temp = 10.0 / 1.1;
  const double thetaacc = (9.8 * s - c * temp) / (0.5 * (4.0 / 3.0 - 0.1 * c * c / 1.1));
  const double xacc = temp - 0.05 * thetaacc * c / 1.1;
  const Eigen::Vector4d n = cartpole_step(Eigen::Vector4d(0, 0, th, 0), 1);
  EXPECT_NEAR(n[1], 0.02 * xacc, 1e-15);
  EXPECT_NEAR(n[3], 0.02 * thetaacc, 1e-15);
  // With no push the pole accelerates in the direction it leans.
  EXPECT_GT(cartpole_step(Eigen::Vector4d(0, 0, th, 0), 0)[3], 0.0);
}

TEST(CartPole, GoldenTrajectoryFromGymnasiumEquations) {
  // From tests/envs/gym_reference.py (a transcription of Gymnasium's step), 17 digits.
  const double golden[5][4] = {
      {0.0096000000000000009, 0.17467919574755525, 0.030799999999999998, -0.24306871796000809},
      {0.013093583914951107, -0.020868848948191993, 0.025938625640799837, 0.059167999939416599},
      {0.012676206935987267, 0.17387177487348129, 0.027121985639588168, -0.22521957255967326},
      {0.016153642433456895, 0.36859581150093934, 0.022617594188394704, -0.50922531831221896},
      {0.023525558663475683, 0.17316263692575581, 0.012433087822150324, -0.20950152868114708}};
  const int64_t actions[5] = {1, 0, 1, 1, 0};
  CartPole env;
  env.reset_to_state(Eigen::Vector4d(0.01, -0.02, 0.03, 0.04));
  for (int t = 0; t < 5; ++t) {
    const StepResult r = env.step(Action::discrete(actions[t]));
    for (int j = 0; j < 4; ++j) EXPECT_EQ(env.state()[j], golden[t][j]) << "step " << t + 1 << " value " << j;
    EXPECT_EQ(r.observation, env.state().cast<float>());
    EXPECT_EQ(r.reward, 1.0);
    EXPECT_FALSE(r.terminated);
    EXPECT_FALSE(r.truncated);
  }
}

TEST(CartPole, ThresholdsAreStrict) {
  // |x| == 2.4 exactly is not terminal; the next representable double beyond it is.
  EXPECT_FALSE(cartpole_terminated(Eigen::Vector4d(C::kXThreshold, 0, 0, 0)));
  EXPECT_FALSE(cartpole_terminated(Eigen::Vector4d(-C::kXThreshold, 0, 0, 0)));
  EXPECT_TRUE(cartpole_terminated(Eigen::Vector4d(std::nextafter(C::kXThreshold, 3.0), 0, 0, 0)));
  EXPECT_TRUE(cartpole_terminated(Eigen::Vector4d(std::nextafter(-C::kXThreshold, -3.0), 0, 0, 0)));
  EXPECT_FALSE(cartpole_terminated(Eigen::Vector4d(0, 0, C::kThetaThresholdRadians, 0)));
  EXPECT_FALSE(cartpole_terminated(Eigen::Vector4d(0, 0, -C::kThetaThresholdRadians, 0)));
  EXPECT_TRUE(cartpole_terminated(Eigen::Vector4d(0, 0, std::nextafter(C::kThetaThresholdRadians, 1.0), 0)));
  EXPECT_TRUE(cartpole_terminated(Eigen::Vector4d(0, 0, std::nextafter(-C::kThetaThresholdRadians, -1.0), 0)));
  EXPECT_DOUBLE_EQ(C::kThetaThresholdRadians, 12.0 * M_PI / 180.0);
}

TEST(CartPole, TerminatesExactlyWhenTheStepCrossesTheThreshold) {
  // x = 2.4 with zero velocity stays at 2.4 after one step (not terminal); the push right gives
  // x_dot = 8/41 > 0, so the second step crosses the threshold.
  CartPole env;
  env.reset_to_state(Eigen::Vector4d(C::kXThreshold, 0, 0, 0));
  const StepResult first = env.step(Action::discrete(1));
  EXPECT_EQ(env.state()[0], C::kXThreshold);
  EXPECT_FALSE(first.terminated);
  const StepResult second = env.step(Action::discrete(1));
  EXPECT_TRUE(second.terminated);
  EXPECT_FALSE(second.truncated);
  EXPECT_EQ(second.reward, 1.0) << "Gymnasium rewards the terminating step too";
  EXPECT_EQ(env.elapsed_steps(), 2);
}

TEST(CartPole, TruncatesAt500ForV1And200ForV0) {
  for (int64_t limit : {500, 200}) {
    std::unique_ptr<Env> env = make_env(limit == 500 ? "CartPole-v1" : "CartPole-v0");
    EXPECT_EQ(env->max_episode_steps(), limit);
    env->reset(uint64_t{7});
    StepResult r;
    int64_t steps = 0;
    do {
      r = env->step(Action::discrete(balance(env->state())));
      ++steps;
      EXPECT_EQ(r.reward, 1.0);
    } while (!r.done());
    EXPECT_EQ(steps, limit);
    EXPECT_TRUE(r.truncated);
    EXPECT_FALSE(r.terminated);
    EXPECT_THROW(env->step(Action::discrete(0)), std::logic_error);
  }
}

TEST(CartPole, TerminatedAndTruncatedCanBothBeSetOnTheLastStep) {
  CartPole env(CartPoleOptions{}.max_episode_steps(2));
  env.reset_to_state(Eigen::Vector4d(C::kXThreshold, 0, 0, 0));
  EXPECT_FALSE(env.step(Action::discrete(1)).done());
  const StepResult r = env.step(Action::discrete(1));
  EXPECT_TRUE(r.terminated);
  EXPECT_TRUE(r.truncated);
}

TEST(CartPole, StepAfterTheEpisodeEndedThrowsUntilReset) {
  CartPole env;
  env.reset_to_state(Eigen::Vector4d(C::kXThreshold, 1.0, 0, 0));
  ASSERT_TRUE(env.step(Action::discrete(1)).terminated);
  try {
    env.step(Action::discrete(1));
    FAIL() << "expected std::logic_error";
  } catch (const std::logic_error& e) {
    EXPECT_NE(std::string(e.what()).find("after the episode ended (terminated at step 1)"), std::string::npos)
        << e.what();
  }
  env.reset(uint64_t{0});
  EXPECT_NO_THROW(env.step(Action::discrete(1)));
}

TEST(CartPole, StepBeforeResetThrows) {
  CartPole env;
  EXPECT_THROW(env.step(Action::discrete(0)), std::logic_error);
}

TEST(CartPole, InvalidActionsThrowNamingTheAction) {
  CartPole env;
  env.reset(uint64_t{0});
  for (const Action& a : {Action::discrete(2), Action::discrete(-1), Action::continuous(Eigen::VectorXd::Ones(1))}) {
    try {
      env.step(a);
      FAIL() << "expected std::invalid_argument for " << a.to_string();
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("action " + a.to_string()), std::string::npos) << msg;
      EXPECT_NE(msg.find("{0, ..., 1}"), std::string::npos) << msg;
    }
  }
  // A rejected action does not consume a step.
  EXPECT_EQ(env.elapsed_steps(), 0);
}

TEST(CartPole, ResetToStateRejectsWrongSizesAndNonFiniteValues) {
  CartPole env;
  EXPECT_THROW(env.reset_to_state(Eigen::VectorXd::Zero(3)), std::invalid_argument);
  Eigen::VectorXd bad = Eigen::VectorXd::Zero(4);
  bad[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(env.reset_to_state(bad), std::invalid_argument);
}

TEST(CartPole, ResetIsUniformInTheStartBoxAndReproducible) {
  CartPole a, b;
  const Eigen::VectorXf first = a.reset(uint64_t{42});
  EXPECT_EQ(first, b.reset(uint64_t{42}));
  EXPECT_EQ(first, a.state().cast<float>()) << "observation is the float32 state";
  EXPECT_NE(first, a.reset(uint64_t{43}));
  // Without a seed the generator continues: 10000 resets fill the box and stay inside it.
  Eigen::Vector4d lo = Eigen::Vector4d::Constant(1), hi = Eigen::Vector4d::Constant(-1), sum = Eigen::Vector4d::Zero();
  const int n = 10000;
  for (int i = 0; i < n; ++i) {
    a.reset();
    const Eigen::Vector4d s = a.state();
    lo = lo.cwiseMin(s);
    hi = hi.cwiseMax(s);
    sum += s;
  }
  for (int j = 0; j < 4; ++j) {
    EXPECT_GE(lo[j], -0.05);
    EXPECT_LT(hi[j], 0.05);
    EXPECT_LT(lo[j], -0.049);
    EXPECT_GT(hi[j], 0.049);
    // Mean of U(-0.05, 0.05): sd of the mean is 0.1 / sqrt(12 n) ~ 2.9e-4; 5 sd bound.
    EXPECT_NEAR(sum[j] / n, 0.0, 1.5e-3);
  }
}

TEST(CartPole, SpacesDescribeGymnasiumsBoxes) {
  CartPole env;
  EXPECT_EQ(env.observation_space().dim, 4);
  EXPECT_DOUBLE_EQ(env.observation_space().high[0], 4.8);
  EXPECT_DOUBLE_EQ(env.observation_space().high[2], 2 * C::kThetaThresholdRadians);
  EXPECT_DOUBLE_EQ(env.observation_space().low[1], -std::numeric_limits<float>::max());
  EXPECT_TRUE(env.action_space().is_discrete());
  EXPECT_EQ(env.action_space().n, 2);
  EXPECT_EQ(env.id(), "CartPole-v1");
  EXPECT_EQ(CartPole(CartPoleOptions{}.max_episode_steps(200)).id(), "CartPole-v0");
}

TEST(CartPoleOptions, RejectsANonPositiveLimit) {
  try {
    CartPole env(CartPoleOptions{}.max_episode_steps(0));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("max_episode_steps = 0"), std::string::npos) << e.what();
  }
}

TEST(EnvRegistry, UnknownIdsListTheKnownOnes) {
  try {
    make_env("Pong-v5");
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'Pong-v5'"), std::string::npos);
    EXPECT_NE(msg.find("CartPole-v1"), std::string::npos);
  }
  EXPECT_EQ(make_env("cartpole")->id(), "CartPole-v1");
  EXPECT_EQ(make_env("cartpole-v0")->id(), "CartPole-v0");
}

}  // namespace
}  // namespace ar
