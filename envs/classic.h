#pragma once
/// \file
/// Acrobot-v1, MountainCar-v0 and Pendulum-v1, each equal to Gymnasium's step for step
/// (gymnasium/envs/classic_control/{acrobot,mountain_car,pendulum}.py), with the same
/// terminated/truncated semantics. Plain C++ on double states.

#include "envs/env.h"

#include <Eigen/Core>

namespace ar {

/// Python's float modulo: the result has the sign of `m` (Gymnasium's angle_normalize uses it).
double python_mod(double x, double m);

// ---------------------------------------------------------------------------------------------

/// One Acrobot step ("book" dynamics, one RK4 step of dt = 0.2, angles wrapped to [-pi, pi],
/// velocities clipped to +-4 pi and +-9 pi) on the internal state (theta1, theta2, dtheta1,
/// dtheta2); action 0/1/2 applies torque -1/0/+1. Pure function.
Eigen::Vector4d acrobot_step(const Eigen::Vector4d& state, int64_t action);
/// -cos(theta1) - cos(theta1 + theta2) > 1.
bool acrobot_terminated(const Eigen::Vector4d& state);

/// Acrobot-v1: reward -1 per step, 0 on the terminating one; limit 500; observation
/// (cos t1, sin t1, cos t2, sin t2, dt1, dt2); reset uniform in [-0.1, 0.1)^4, rounded to float32
/// as Gymnasium stores it.
class Acrobot final : public Env {
 public:
  Acrobot();
  std::string id() const override { return "Acrobot-v1"; }
  const ObservationSpace& observation_space() const override { return obs_space_; }
  const ActionSpace& action_space() const override { return action_space_; }
  int64_t state_dim() const override { return 4; }
  int64_t max_episode_steps() const override { return 500; }
  std::vector<std::string> state_names() const override { return {"theta1", "theta2", "dtheta1", "dtheta2"}; }
  Eigen::VectorXd state() const override { return state_; }
  /// Angles by atan2(sin, cos).
  Eigen::VectorXd state_from_observation(const Eigen::VectorXf& observation) const override;

 protected:
  Eigen::VectorXf do_reset() override;
  Eigen::VectorXf do_reset_to_state(const Eigen::VectorXd& state) override;
  StepResult do_step(const Action& action) override;

 private:
  Eigen::VectorXf observe() const;
  ObservationSpace obs_space_;
  ActionSpace action_space_;
  Eigen::Vector4d state_ = Eigen::Vector4d::Zero();
};

// ---------------------------------------------------------------------------------------------

/// One MountainCar step on (position, velocity); action 0/1/2 pushes left/none/right.
Eigen::Vector2d mountaincar_step(const Eigen::Vector2d& state, int64_t action);
/// position >= 0.5 and velocity >= 0.
bool mountaincar_terminated(const Eigen::Vector2d& state);

/// MountainCar-v0: reward -1 per step; limit 200; observation = state (float32); reset position
/// uniform in [-0.6, -0.4), velocity 0.
class MountainCar final : public Env {
 public:
  MountainCar();
  std::string id() const override { return "MountainCar-v0"; }
  const ObservationSpace& observation_space() const override { return obs_space_; }
  const ActionSpace& action_space() const override { return action_space_; }
  int64_t state_dim() const override { return 2; }
  int64_t max_episode_steps() const override { return 200; }
  std::vector<std::string> state_names() const override { return {"position", "velocity"}; }
  Eigen::VectorXd state() const override { return state_; }

 protected:
  Eigen::VectorXf do_reset() override;
  Eigen::VectorXf do_reset_to_state(const Eigen::VectorXd& state) override;
  StepResult do_step(const Action& action) override;

 private:
  ObservationSpace obs_space_;
  ActionSpace action_space_;
  Eigen::Vector2d state_ = Eigen::Vector2d::Zero();
};

// ---------------------------------------------------------------------------------------------

/// What one Pendulum step returns: the next (theta, theta_dot) and the reward, which Gymnasium
/// computes from the state before the step.
struct PendulumStep {
  Eigen::Vector2d state;
  double reward;
};
/// One Pendulum step (g 10, m 1, l 1, dt 0.05): torque clipped to +-2, speed to +-8.
PendulumStep pendulum_step(const Eigen::Vector2d& state, double torque);

/// Pendulum-v1 (continuous torque in [-2, 2]; larger values are clipped, as in Gymnasium):
/// never terminates; limit 200; observation (cos th, sin th, thdot); reset th uniform in
/// [-pi, pi), thdot uniform in [-1, 1).
class Pendulum final : public Env {
 public:
  Pendulum();
  std::string id() const override { return "Pendulum-v1"; }
  const ObservationSpace& observation_space() const override { return obs_space_; }
  const ActionSpace& action_space() const override { return action_space_; }
  int64_t state_dim() const override { return 2; }
  int64_t max_episode_steps() const override { return 200; }
  std::vector<std::string> state_names() const override { return {"theta", "theta_dot"}; }
  Eigen::VectorXd state() const override { return state_; }
  /// Angles by atan2(sin, cos).
  Eigen::VectorXd state_from_observation(const Eigen::VectorXf& observation) const override;

 protected:
  Eigen::VectorXf do_reset() override;
  Eigen::VectorXf do_reset_to_state(const Eigen::VectorXd& state) override;
  StepResult do_step(const Action& action) override;

 private:
  Eigen::VectorXf observe() const;
  ObservationSpace obs_space_;
  ActionSpace action_space_;
  Eigen::Vector2d state_ = Eigen::Vector2d::Zero();
};

}  // namespace ar
