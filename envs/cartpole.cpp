#include "envs/cartpole.h"

#include "envs/gym_math.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace ar {

double gym_square(double x) {
  // The volatile exponent stops gcc from folding pow(x, 2.0) into x * x.
  volatile double two = 2.0;
  return std::pow(x, two);
}

void CartPoleOptions::validate() const {
  if (max_episode_steps_ < 1) {
    throw std::invalid_argument("CartPoleOptions: max_episode_steps = " +
                                std::to_string(max_episode_steps_) + " is invalid; expected >= 1");
  }
}

Eigen::Vector4d cartpole_step(const Eigen::Vector4d& s, int64_t action) {
  using C = CartPoleConstants;
  const double x = s[0], x_dot = s[1], theta = s[2], theta_dot = s[3];
  const double force = action == 1 ? C::kForceMag : -C::kForceMag;
  const double costheta = std::cos(theta);
  const double sintheta = std::sin(theta);
  // Same operations in the same order as Gymnasium, so the doubles agree bit for bit.
  const double temp = (force + C::kPoleMassLength * gym_square(theta_dot) * sintheta) / C::kTotalMass;
  const double thetaacc = (C::kGravity * sintheta - costheta * temp) /
                          (C::kLength * (4.0 / 3.0 - C::kMassPole * gym_square(costheta) / C::kTotalMass));
  const double xacc = temp - C::kPoleMassLength * thetaacc * costheta / C::kTotalMass;
  // Explicit Euler: positions advance with the old velocities.
  return Eigen::Vector4d(x + C::kTau * x_dot, x_dot + C::kTau * xacc, theta + C::kTau * theta_dot,
                         theta_dot + C::kTau * thetaacc);
}

bool cartpole_terminated(const Eigen::Vector4d& s) {
  using C = CartPoleConstants;
  return s[0] < -C::kXThreshold || s[0] > C::kXThreshold || s[2] < -C::kThetaThresholdRadians ||
         s[2] > C::kThetaThresholdRadians;
}

CartPole::CartPole(CartPoleOptions options) : options_(options) {
  options_.validate();
  using C = CartPoleConstants;
  const double fmax = std::numeric_limits<float>::max();
  obs_space_.dim = 4;
  obs_space_.high = Eigen::Vector4d(C::kXThreshold * 2, fmax, C::kThetaThresholdRadians * 2, fmax);
  obs_space_.low = -obs_space_.high;
  action_space_ = ActionSpace::discrete(2);
}

std::string CartPole::id() const {
  if (options_.max_episode_steps_ == 500) return "CartPole-v1";
  if (options_.max_episode_steps_ == 200) return "CartPole-v0";
  return "CartPole(limit=" + std::to_string(options_.max_episode_steps_) + ")";
}

Eigen::VectorXf CartPole::do_reset() {
  for (int i = 0; i < 4; ++i) state_[i] = uniform(rng_, -0.05, 0.05);
  return state_.cast<float>();
}

Eigen::VectorXf CartPole::do_reset_to_state(const Eigen::VectorXd& state) {
  state_ = state;
  return state_.cast<float>();
}

StepResult CartPole::do_step(const Action& action) {
  state_ = cartpole_step(state_, action.index);
  StepResult r;
  r.observation = state_.cast<float>();
  r.terminated = cartpole_terminated(state_);
  r.reward = 1.0;
  return r;
}

}  // namespace ar
