#pragma once
/// \file
/// CartPole equal to Gymnasium's CartPole-v1 (and v0) step for step.

#include "envs/env.h"

#include <Eigen/Core>

namespace ar {

/// Physical constants of Gymnasium's `CartPoleEnv` (gymnasium/envs/classic_control/cartpole.py).
struct CartPoleConstants {
  static constexpr double kGravity = 9.8;
  static constexpr double kMassCart = 1.0;
  static constexpr double kMassPole = 0.1;
  static constexpr double kTotalMass = kMassPole + kMassCart;
  /// Half the pole's length (Gymnasium calls it `length`).
  static constexpr double kLength = 0.5;
  static constexpr double kPoleMassLength = kMassPole * kLength;
  static constexpr double kForceMag = 10.0;
  /// Seconds between state updates.
  static constexpr double kTau = 0.02;
  /// 12 degrees, written as Gymnasium writes it: 12 * 2 * pi / 360.
  static constexpr double kThetaThresholdRadians = 12 * 2 * 3.141592653589793 / 360;
  static constexpr double kXThreshold = 2.4;
};

/// Options of CartPole. Example: `CartPole env(CartPoleOptions{}.max_episode_steps(200));`
struct CartPoleOptions {
  /// Truncation limit. Default: 500 (CartPole-v1); CartPole-v0 uses 200.
  int64_t max_episode_steps_ = 500;
  CartPoleOptions& max_episode_steps(int64_t v) {
    max_episode_steps_ = v;
    return *this;
  }
  /// Throws std::invalid_argument naming the field when a value is out of range.
  void validate() const;
};

/// One explicit-Euler step of the CartPole equations on a double state
/// (x, x_dot, theta, theta_dot); `action` 0 pushes left, 1 pushes right. Pure function.
Eigen::Vector4d cartpole_step(const Eigen::Vector4d& state, int64_t action);

/// Gymnasium's termination test: |x| > 2.4 or |theta| > 12 degrees (strict inequalities).
bool cartpole_terminated(const Eigen::Vector4d& state);

/// CartPole-v1 (500 steps) or v0 (200 steps), Gymnasium semantics: reward 1.0 on every step
/// including the terminating one; start state uniform in [-0.05, 0.05)^4 from the env's generator.
class CartPole final : public Env {
 public:
  explicit CartPole(CartPoleOptions options = {});

  std::string id() const override;
  const ObservationSpace& observation_space() const override { return obs_space_; }
  const ActionSpace& action_space() const override { return action_space_; }
  int64_t state_dim() const override { return 4; }
  std::vector<std::string> state_names() const override { return {"x", "x_dot", "theta", "theta_dot"}; }
  int64_t max_episode_steps() const override { return options_.max_episode_steps_; }
  Eigen::VectorXd state() const override { return state_; }

 protected:
  Eigen::VectorXf do_reset() override;
  Eigen::VectorXf do_reset_to_state(const Eigen::VectorXd& state) override;
  StepResult do_step(const Action& action) override;

 private:
  CartPoleOptions options_;
  ObservationSpace obs_space_;
  ActionSpace action_space_;
  Eigen::Vector4d state_ = Eigen::Vector4d::Zero();
};

}  // namespace ar
