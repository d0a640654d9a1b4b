// Acrobot, MountainCar and Pendulum against hand derivations and Gymnasium's semantics.
// tests/envs/gym_reference.py checks many more states through env_replay.
#include "envs/classic.h"
#include "envs/registry.h"
#include "envs/termination.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>

namespace ar {
namespace {

constexpr double kPi = 3.141592653589793;

// --- MountainCar -------------------------------------------------------------------------------

TEST(MountainCarStep, FirstStepByHand) {
  // v = 0 + (2 - 1) * 0.001 + cos(3 * -0.5) * (-0.0025); p = -0.5 + v.
  const Eigen::Vector2d n = mountaincar_step(Eigen::Vector2d(-0.5, 0.0), 2);
  const double v = 0.001 + std::cos(-1.5) * (-0.0025);
  EXPECT_EQ(n[1], v);
  EXPECT_EQ(n[0], -0.5 + v);
  // No push: gravity alone.
  EXPECT_EQ(mountaincar_step(Eigen::Vector2d(-0.5, 0.0), 1)[1], std::cos(-1.5) * (-0.0025));
}

TEST(MountainCarStep, ClipsSpeedAndStopsAtTheLeftWall) {
  // At p = -1 the slope helps to the right (cos(-3) < 0), at p = 0 it pulls left (cos(0) = 1).
  EXPECT_EQ(mountaincar_step(Eigen::Vector2d(-1.0, 0.0699), 2)[1], 0.07);
  EXPECT_EQ(mountaincar_step(Eigen::Vector2d(0.0, -0.0699), 0)[1], -0.07);
  EXPECT_LT(mountaincar_step(Eigen::Vector2d(0.0, 0.0699), 2)[1], 0.07) << "no clip when gravity slows it";
  const Eigen::Vector2d wall = mountaincar_step(Eigen::Vector2d(-1.19, -0.05), 0);
  EXPECT_EQ(wall[0], -1.2);
  EXPECT_EQ(wall[1], 0.0);
  // At the right edge the position is clipped but the speed is kept.
  const Eigen::Vector2d right = mountaincar_step(Eigen::Vector2d(0.59, 0.05), 2);
  EXPECT_EQ(right[0], 0.6);
  EXPECT_GT(right[1], 0.0);
}

TEST(MountainCar, TerminatesAtTheGoalAndTruncatesAt200) {
  EXPECT_TRUE(mountaincar_terminated(Eigen::Vector2d(0.5, 0.0)));
  EXPECT_FALSE(mountaincar_terminated(Eigen::Vector2d(0.5, -1e-12)));
  EXPECT_FALSE(mountaincar_terminated(Eigen::Vector2d(std::nextafter(0.5, 0.0), 0.01)));
  MountainCar env;
  env.reset_to_state(Eigen::Vector2d(0.49, 0.02));
  const StepResult r = env.step(Action::discrete(2));
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.reward, -1.0);
  // Doing nothing from the valley bottom never reaches the goal: truncated at 200.
  env.reset(uint64_t{3});
  int64_t steps = 0;
  StepResult s;
  do {
    s = env.step(Action::discrete(1));
    ++steps;
  } while (!s.done());
  EXPECT_EQ(steps, 200);
  EXPECT_TRUE(s.truncated);
  EXPECT_FALSE(s.terminated);
}

TEST(MountainCar, ResetDrawsThePositionFromTheValleyWithZeroSpeed) {
  MountainCar env;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    const Eigen::VectorXf o = env.reset(seed);
    EXPECT_GE(o[0], -0.6f);
    EXPECT_LT(o[0], -0.4f);
    EXPECT_EQ(o[1], 0.0f);
  }
  EXPECT_THROW(env.step(Action::discrete(3)), std::invalid_argument);
}

// --- Pendulum ----------------------------------------------------------------------------------

TEST(PendulumStep, FirstStepsByHand) {
  // Hanging still at theta = 0 (upright is 0 in Gymnasium's convention) with no torque: nothing
  // moves and the cost is zero.
  const PendulumStep rest = pendulum_step(Eigen::Vector2d(0.0, 0.0), 0.0);
  EXPECT_EQ(rest.state, Eigen::Vector2d(0.0, 0.0));
  EXPECT_EQ(rest.reward, -0.0);
  // theta = pi/2, no torque: thdot' = 0 + (3 g / (2 l) sin(pi/2)) dt = 15 * 0.05 = 0.75.
  const PendulumStep side = pendulum_step(Eigen::Vector2d(kPi / 2, 0.0), 0.0);
  EXPECT_NEAR(side.state[1], 0.75, 1e-15);
  EXPECT_NEAR(side.state[0], kPi / 2 + 0.75 * 0.05, 1e-15);
  EXPECT_NEAR(side.reward, -(kPi / 2) * (kPi / 2), 1e-15);
  // Torque enters as 3 / (m l^2) u dt = 0.15 u.
  EXPECT_NEAR(pendulum_step(Eigen::Vector2d(0.0, 0.0), 1.0).state[1], 0.15, 1e-15);
}

TEST(PendulumStep, ClipsTorqueAndSpeedAndNormalizesTheAngleInTheCost) {
  const PendulumStep big = pendulum_step(Eigen::Vector2d(0.3, 0.1), 5.0);
  const PendulumStep two = pendulum_step(Eigen::Vector2d(0.3, 0.1), 2.0);
  EXPECT_EQ(big.state, two.state);
  EXPECT_EQ(big.reward, two.reward);
  EXPECT_EQ(pendulum_step(Eigen::Vector2d(kPi / 2, 7.9), 2.0).state[1], 8.0);
  EXPECT_EQ(pendulum_step(Eigen::Vector2d(-kPi / 2, -7.9), -2.0).state[1], -8.0);
  // theta = 3 pi / 2 costs like -pi / 2; theta = 2 pi like 0.
  EXPECT_NEAR(pendulum_step(Eigen::Vector2d(3 * kPi / 2, 0.0), 0.0).reward, -(kPi / 2) * (kPi / 2), 1e-12);
  EXPECT_NEAR(pendulum_step(Eigen::Vector2d(2 * kPi, 0.0), 0.0).reward, 0.0, 1e-12);
  EXPECT_EQ(python_mod(-1.0, 3.0), 2.0);
  EXPECT_EQ(python_mod(7.0, 3.0), 1.0);
}

TEST(Pendulum, NeverTerminatesAndTruncatesAt200) {
  Pendulum env;
  env.reset(uint64_t{1});
  int64_t steps = 0;
  StepResult r;
  do {
    r = env.step(Action::continuous(Eigen::VectorXd::Constant(1, 2.0)));
    ++steps;
    EXPECT_FALSE(r.terminated);
    EXPECT_LE(r.reward, 0.0);
  } while (!r.done());
  EXPECT_EQ(steps, 200);
  EXPECT_TRUE(r.truncated);
  EXPECT_EQ(r.observation.size(), 3);
  EXPECT_THROW(Pendulum().step(Action::discrete(0)), std::logic_error);
  env.reset(uint64_t{1});
  EXPECT_THROW(env.step(Action::discrete(0)), std::invalid_argument);
  EXPECT_THROW(env.step(Action::continuous(Eigen::VectorXd::Constant(1, NAN))), std::invalid_argument);
}

TEST(Pendulum, ObservationIsCosSinAndSpeedOfTheState) {
  Pendulum env;
  const Eigen::VectorXf o = env.reset(uint64_t{5});
  const Eigen::VectorXd s = env.state();
  EXPECT_GE(s[0], -kPi);
  EXPECT_LT(s[0], kPi);
  EXPECT_GE(s[1], -1.0);
  EXPECT_LT(s[1], 1.0);
  EXPECT_EQ(o[0], static_cast<float>(std::cos(s[0])));
  EXPECT_EQ(o[1], static_cast<float>(std::sin(s[0])));
  EXPECT_EQ(o[2], static_cast<float>(s[1]));
}

// --- Acrobot -----------------------------------------------------------------------------------

TEST(AcrobotStep, FromRestATorqueAcceleratesLikeTheLinearizedDynamics) {
  // At rest: d1 = 0.25 + (1 + 0.25 + 1) + 1 + 1 = 4.5, d2 = 0.75 + 1 = 1.75, phi ~ 0, so
  // ddtheta2 = 1 / (1.25 - 1.75^2 / 4.5) and ddtheta1 = -1.75 ddtheta2 / 4.5. Over dt = 0.2 the
  // angles barely move, so the velocities are ~ acc * 0.2.
  const double dd2 = 1.0 / (1.25 - 1.75 * 1.75 / 4.5), dd1 = -1.75 * dd2 / 4.5;
  const Eigen::Vector4d n = acrobot_step(Eigen::Vector4d::Zero(), 2);
  EXPECT_NEAR(n[3], 0.2 * dd2, 2e-2);
  EXPECT_NEAR(n[2], 0.2 * dd1, 2e-2);
  EXPECT_NEAR(n[1], 0.5 * dd2 * 0.04, 2e-3);
  // No torque at rest: it stays at rest (up to cos(-pi/2) = 6e-17 in phi).
  EXPECT_LT(acrobot_step(Eigen::Vector4d::Zero(), 1).cwiseAbs().maxCoeff(), 1e-12);
  // Torques are antisymmetric at rest.
  EXPECT_NEAR((acrobot_step(Eigen::Vector4d::Zero(), 0) + n).cwiseAbs().maxCoeff(), 0.0, 1e-12);
}

TEST(AcrobotStep, WrapsAnglesAndClipsVelocities) {
  const Eigen::Vector4d wrapped = acrobot_step(Eigen::Vector4d(kPi - 1e-3, 0.0, 2.0, 0.0), 1);
  EXPECT_LT(wrapped[0], 0.0) << "passed +pi and wrapped to near -pi";
  EXPECT_GE(wrapped[0], -kPi);
  const Eigen::Vector4d fast = acrobot_step(Eigen::Vector4d(0.0, 0.0, 20.0, -40.0), 1);
  EXPECT_EQ(fast[2], 4 * kPi);
  EXPECT_EQ(fast[3], -9 * kPi);
}

TEST(Acrobot, TerminatesWhenTheTipIsAboveTheLineWithRewardZero) {
  EXPECT_TRUE(acrobot_terminated(Eigen::Vector4d(kPi, 0.0, 0.0, 0.0)));
  EXPECT_FALSE(acrobot_terminated(Eigen::Vector4d(0.0, 0.0, 0.0, 0.0)));
  // Pointing up with velocity: the first step ends the episode with reward 0.
  Acrobot env;
  env.reset_to_state(Eigen::Vector4d(kPi, 0.0, 0.0, 0.0));
  const StepResult r = env.step(Action::discrete(1));
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(r.reward, 0.0);
  env.reset(uint64_t{0});
  const StepResult s = env.step(Action::discrete(1));
  EXPECT_FALSE(s.terminated);
  EXPECT_EQ(s.reward, -1.0);
}

TEST(Acrobot, ResetIsFloat32RoundedAndObservationsAreCosSin) {
  Acrobot env;
  const Eigen::VectorXf o = env.reset(uint64_t{11});
  const Eigen::VectorXd s = env.state();
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(s[i], static_cast<double>(static_cast<float>(s[i])));
    EXPECT_LT(std::abs(s[i]), 0.1);
  }
  EXPECT_EQ(o.size(), 6);
  EXPECT_EQ(o[0], static_cast<float>(std::cos(s[0])));
  EXPECT_EQ(o[3], static_cast<float>(std::sin(s[1])));
  EXPECT_EQ(o[5], static_cast<float>(s[3]));
  EXPECT_EQ(env.max_episode_steps(), 500);
}

TEST(Acrobot, TruncatesAt500WithoutTorque) {
  // From rest with no torque it never swings up.
  Acrobot env;
  env.reset_to_state(Eigen::Vector4d::Zero());
  int64_t steps = 0;
  StepResult r;
  do {
    r = env.step(Action::discrete(1));
    ++steps;
  } while (!r.done());
  EXPECT_EQ(steps, 500);
  EXPECT_TRUE(r.truncated);
}

// --- Batched termination -----------------------------------------------------------------------

// --- Observations back to states (ground-truth replays from replay data) ------------------------

TEST(StateFromObservation, RecoversEveryEnvsStateSoAResetThereContinuesTheSameTrajectory) {
  for (const std::string id : {"CartPole-v1", "Acrobot-v1", "Pendulum-v1", "MountainCar-v0"}) {
    std::unique_ptr<Env> env = make_env(id), twin = make_env(id);
    Eigen::VectorXf obs = env->reset(7);
    // Alternating pushes keep CartPole's pole up for the 8 steps.
    const auto a = [&](int i) {
      return env->action_space().is_discrete() ? Action::discrete(i % 2 == 0 ? env->action_space().n - 1 : 0)
                                               : Action::continuous(Eigen::VectorXd::Constant(1, i % 2 == 0 ? 1.5 : -1.5));
    };
    for (int i = 0; i < 5; ++i) obs = env->step(a(i)).observation;
    const Eigen::VectorXd s = env->state_from_observation(obs);
    // Float32 observations carry the state to about 1e-7 relative; the angles come back through atan2.
    EXPECT_LT((s - env->state()).cwiseAbs().maxCoeff(), 1e-5) << id;
    EXPECT_LT((twin->reset_to_state(s) - obs).cwiseAbs().maxCoeff(), 1e-6) << id;
    for (int i = 0; i < 3; ++i) {
      const StepResult x = env->step(a(i)), y = twin->step(a(i));
      EXPECT_LT((x.observation - y.observation).cwiseAbs().maxCoeff(), 1e-4) << id << " step " << i;
    }
    EXPECT_THROW(env->state_from_observation(Eigen::VectorXf::Zero(obs.size() + 1)), std::invalid_argument) << id;
    Eigen::VectorXf bad = obs;
    bad[0] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(env->state_from_observation(bad), std::invalid_argument) << id;
  }
  // A (cos, sin) pair off the unit circle is no observation.
  EXPECT_THROW(make_env("Pendulum-v1")->state_from_observation(Eigen::Vector3f(0.5f, 0.5f, 0.f)), std::invalid_argument);
  EXPECT_THROW(make_env("Acrobot-v1")->state_from_observation((Eigen::VectorXf(6) << 1, 0, 2, 0, 0, 0).finished()),
               std::invalid_argument);
  EXPECT_NEAR(make_env("Pendulum-v1")->state_from_observation(Eigen::Vector3f(-1.f, 0.f, 0.25f))[0], kPi, 1e-6);
}

TEST(ClassicTerminal, AcrobotBatchedAgreesWithTheScalarTestAwayFromTheBoundary) {
  // Observations from random angles; the batched test works on float32 cos/sin, the scalar one
  // on the angles, so they may differ only right at the boundary.
  at::Generator g = at::detail::createCPUGenerator(4);
  const int64_t n = 3000;
  const torch::Tensor angles = torch::rand({n, 2}, g, torch::kDouble) * 2 * kPi - kPi;
  const torch::Tensor t1 = angles.select(1, 0), t2 = angles.select(1, 1);
  const torch::Tensor obs =
      torch::stack({t1.cos(), t1.sin(), t2.cos(), t2.sin(), torch::zeros({n}, torch::kDouble), torch::zeros({n}, torch::kDouble)}, 1)
          .to(torch::kFloat32);
  const torch::Tensor got = acrobot_terminal(obs);
  int64_t checked = 0, terminal = 0;
  for (int64_t i = 0; i < n; ++i) {
    const Eigen::Vector4d s(t1[i].item<double>(), t2[i].item<double>(), 0.0, 0.0);
    const double height = -std::cos(s[0]) - std::cos(s[1] + s[0]);
    if (std::abs(height - 1.0) < 1e-5) continue;
    EXPECT_EQ(got[i].item<bool>(), acrobot_terminated(s)) << s.transpose();
    ++checked;
    terminal += got[i].item<bool>();
  }
  EXPECT_GT(checked, n - 50);
  EXPECT_GT(terminal, 100);
}

TEST(ClassicTerminal, MountainCarBatchedEqualsScalarOnWidenedFloats) {
  const torch::Tensor obs = torch::tensor({{0.5f, 0.0f}, {0.5f, -1e-7f}, {0.49999997f, 0.01f}, {0.55f, 0.02f}, {-0.5f, 0.0f}});
  const torch::Tensor got = mountaincar_terminal(obs);
  for (int64_t i = 0; i < obs.size(0); ++i) {
    const Eigen::Vector2d s(obs[i][0].item<double>(), obs[i][1].item<double>());
    EXPECT_EQ(got[i].item<bool>(), mountaincar_terminated(s)) << i;
  }
  EXPECT_EQ(got.sum().item<int64_t>(), 2);
  EXPECT_THROW(mountaincar_terminal(torch::zeros({2, 3})), std::invalid_argument);
  EXPECT_THROW(acrobot_terminal(torch::zeros({2, 4})), std::invalid_argument);
}

TEST(ClassicTerminal, RegistryGivesEveryEnvItsTest) {
  for (const std::string id : {"Acrobot-v1", "MountainCar-v0", "Pendulum-v1"}) {
    std::unique_ptr<Env> env = make_env(id);
    const Eigen::VectorXf o = env->reset(uint64_t{0});
    torch::Tensor t = torch::empty({1, o.size()});
    for (int64_t j = 0; j < o.size(); ++j) t[0][j] = o[j];
    EXPECT_FALSE(termination_fn(id)(t).item<bool>()) << id << ": a start state is not terminal";
  }
  EXPECT_EQ(make_env("acrobot")->id(), "Acrobot-v1");
  EXPECT_EQ(make_env("mountaincar")->id(), "MountainCar-v0");
  EXPECT_EQ(make_env("pendulum")->id(), "Pendulum-v1");
  EXPECT_FALSE(make_env("pendulum")->action_space().is_discrete());
}

}  // namespace
}  // namespace ar
