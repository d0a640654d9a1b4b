#include "envs/classic.h"

#include "envs/gym_math.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ar {
namespace {

constexpr double kPi = 3.141592653589793;

// np.clip / Gymnasium's bound(): min(max(x, lo), hi).
double clip(double x, double lo, double hi) { return std::min(std::max(x, lo), hi); }

// Acrobot's wrap(): shift by whole turns until lo <= x <= hi. Gymnasium's loop never ends for an
// infinite angle and takes ~|x| / 2 pi turns for a huge one (found by tests/fuzz); both can only
// come from a state set by hand (reset_to_state), so they are refused instead.
double wrap(double x, double lo, double hi) {
  const double diff = hi - lo;
  if (!(std::abs(x) <= 1e6)) {
    if (std::isnan(x)) return x;
    throw std::invalid_argument("Acrobot: angle " + std::to_string(x) +
                                " is invalid; expected |angle| <= 1e6 (Gymnasium's wrap would not finish)");
  }
  while (x > hi) x = x - diff;
  while (x < lo) x = x + diff;
  return x;
}

// Acrobot's _dsdt on the augmented state (theta1, theta2, dtheta1, dtheta2, torque), "book"
// dynamics, in Gymnasium's order of operations.
using Vec5 = Eigen::Matrix<double, 5, 1>;
Vec5 acrobot_dsdt(const Vec5& s) {
  const double m1 = 1.0, m2 = 1.0, l1 = 1.0, lc1 = 0.5, lc2 = 0.5, i1 = 1.0, i2 = 1.0, g = 9.8;
  const double a = s[4];
  const double theta1 = s[0], theta2 = s[1], dtheta1 = s[2], dtheta2 = s[3];
  const double d1 =
      m1 * gym_square(lc1) + m2 * (gym_square(l1) + gym_square(lc2) + 2 * l1 * lc2 * std::cos(theta2)) + i1 + i2;
  const double d2 = m2 * (gym_square(lc2) + l1 * lc2 * std::cos(theta2)) + i2;
  const double phi2 = m2 * lc2 * g * std::cos(theta1 + theta2 - kPi / 2.0);
  const double phi1 = -m2 * l1 * lc2 * gym_square(dtheta2) * std::sin(theta2) -
                      2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * std::sin(theta2) +
                      (m1 * lc1 + m2 * l1) * g * std::cos(theta1 - kPi / 2) + phi2;
  const double ddtheta2 =
      (a + d2 / d1 * phi1 - m2 * l1 * lc2 * gym_square(dtheta1) * std::sin(theta2) - phi2) /
      (m2 * gym_square(lc2) + i2 - gym_square(d2) / d1);
  const double ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
  Vec5 out;
  out << dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0;
  return out;
}

}  // namespace

double python_mod(double x, double m) {
  double r = std::fmod(x, m);
  if (r != 0.0) {
    if ((m < 0) != (r < 0)) r += m;
  } else {
    r = std::copysign(0.0, m);
  }
  return r;
}

// ---------------------------------------------------------------------------------------------
// Acrobot

Eigen::Vector4d acrobot_step(const Eigen::Vector4d& state, int64_t action) {
  static const double kTorque[3] = {-1.0, 0.0, 1.0};
  Vec5 y0;
  y0 << state[0], state[1], state[2], state[3], kTorque[action];
  // Gymnasium's rk4 over t = [0, dt]: one classic fourth-order step, evaluated elementwise.
  const double dt = 0.2 - 0.0, dt2 = dt / 2.0;
  const Vec5 k1 = acrobot_dsdt(y0);
  const Vec5 k2 = acrobot_dsdt((y0.array() + dt2 * k1.array()).matrix());
  const Vec5 k3 = acrobot_dsdt((y0.array() + dt2 * k2.array()).matrix());
  const Vec5 k4 = acrobot_dsdt((y0.array() + dt * k3.array()).matrix());
  Eigen::Vector4d ns;
  for (int i = 0; i < 4; ++i) ns[i] = y0[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  ns[0] = wrap(ns[0], -kPi, kPi);
  ns[1] = wrap(ns[1], -kPi, kPi);
  ns[2] = clip(ns[2], -4 * kPi, 4 * kPi);
  ns[3] = clip(ns[3], -9 * kPi, 9 * kPi);
  return ns;
}

bool acrobot_terminated(const Eigen::Vector4d& s) { return -std::cos(s[0]) - std::cos(s[1] + s[0]) > 1.0; }

Acrobot::Acrobot() {
  obs_space_.dim = 6;
  obs_space_.high.resize(6);
  obs_space_.high << 1.0, 1.0, 1.0, 1.0, 4 * kPi, 9 * kPi;
  obs_space_.low = -obs_space_.high;
  action_space_ = ActionSpace::discrete(3);
}

Eigen::VectorXf Acrobot::observe() const {
  Eigen::VectorXf o(6);
  o << static_cast<float>(std::cos(state_[0])), static_cast<float>(std::sin(state_[0])),
      static_cast<float>(std::cos(state_[1])), static_cast<float>(std::sin(state_[1])), static_cast<float>(state_[2]),
      static_cast<float>(state_[3]);
  return o;
}

namespace {
// The angle an observed (cos, sin) pair shows; the pair must lie on the unit circle up to float32
// rounding (a model's prediction off the circle is not an observation).
double observed_angle(const std::string& env, float c, float s, const char* name) {
  const double r2 = static_cast<double>(c) * c + static_cast<double>(s) * s;
  if (!std::isfinite(r2) || std::abs(r2 - 1.0) > 1e-4) {
    throw std::invalid_argument(env + ": state_from_observation got (cos, sin) of " + name + " = (" + std::to_string(c) +
                                ", " + std::to_string(s) + "); expected a point on the unit circle");
  }
  return std::atan2(static_cast<double>(s), static_cast<double>(c));
}

void check_observation(const Env& env, const Eigen::VectorXf& o) {
  if (o.size() != env.observation_space().dim) {
    throw std::invalid_argument(env.id() + ": state_from_observation got an observation of " + std::to_string(o.size()) +
                                " values; expected " + std::to_string(env.observation_space().dim));
  }
  if (!o.allFinite()) throw std::invalid_argument(env.id() + ": state_from_observation got a non-finite value");
}
}  // namespace

Eigen::VectorXd Acrobot::state_from_observation(const Eigen::VectorXf& o) const {
  check_observation(*this, o);
  Eigen::VectorXd s(4);
  s << observed_angle(id(), o[0], o[1], "theta1"), observed_angle(id(), o[2], o[3], "theta2"), o[4], o[5];
  return s;
}

Eigen::VectorXf Acrobot::do_reset() {
  // Gymnasium stores the start state as float32 (`.astype(np.float32)`).
  for (int i = 0; i < 4; ++i) state_[i] = static_cast<double>(static_cast<float>(uniform(rng_, -0.1, 0.1)));
  return observe();
}

Eigen::VectorXf Acrobot::do_reset_to_state(const Eigen::VectorXd& state) {
  state_ = state;
  return observe();
}

StepResult Acrobot::do_step(const Action& action) {
  state_ = acrobot_step(state_, action.index);
  StepResult r;
  r.observation = observe();
  r.terminated = acrobot_terminated(state_);
  r.reward = r.terminated ? 0.0 : -1.0;
  return r;
}

// ---------------------------------------------------------------------------------------------
// MountainCar

Eigen::Vector2d mountaincar_step(const Eigen::Vector2d& state, int64_t action) {
  const double force = 0.001, gravity = 0.0025, max_speed = 0.07, min_position = -1.2, max_position = 0.6;
  double position = state[0], velocity = state[1];
  velocity += static_cast<double>(action - 1) * force + std::cos(3 * position) * (-gravity);
  velocity = clip(velocity, -max_speed, max_speed);
  position += velocity;
  position = clip(position, min_position, max_position);
  if (position == min_position && velocity < 0) velocity = 0;
  return Eigen::Vector2d(position, velocity);
}

bool mountaincar_terminated(const Eigen::Vector2d& s) { return s[0] >= 0.5 && s[1] >= 0.0; }

MountainCar::MountainCar() {
  obs_space_.dim = 2;
  obs_space_.low = Eigen::Vector2d(-1.2, -0.07);
  obs_space_.high = Eigen::Vector2d(0.6, 0.07);
  action_space_ = ActionSpace::discrete(3);
}

Eigen::VectorXf MountainCar::do_reset() {
  state_ = Eigen::Vector2d(uniform(rng_, -0.6, -0.4), 0.0);
  return state_.cast<float>();
}

Eigen::VectorXf MountainCar::do_reset_to_state(const Eigen::VectorXd& state) {
  state_ = state;
  return state_.cast<float>();
}

StepResult MountainCar::do_step(const Action& action) {
  state_ = mountaincar_step(state_, action.index);
  StepResult r;
  r.observation = state_.cast<float>();
  r.terminated = mountaincar_terminated(state_);
  r.reward = -1.0;
  return r;
}

// ---------------------------------------------------------------------------------------------
// Pendulum

PendulumStep pendulum_step(const Eigen::Vector2d& state, double torque) {
  const double max_speed = 8, max_torque = 2.0, dt = 0.05, g = 10.0, m = 1.0, l = 1.0;
  const double th = state[0], thdot = state[1];
  const double u = clip(torque, -max_torque, max_torque);
  const double angle = python_mod(th + kPi, 2 * kPi) - kPi;
  const double costs = gym_square(angle) + 0.1 * gym_square(thdot) + 0.001 * gym_square(u);
  double newthdot = thdot + (3 * g / (2 * l) * std::sin(th) + 3.0 / (m * gym_square(l)) * u) * dt;
  newthdot = clip(newthdot, -max_speed, max_speed);
  const double newth = th + newthdot * dt;
  return PendulumStep{Eigen::Vector2d(newth, newthdot), -costs};
}

Pendulum::Pendulum() {
  obs_space_.dim = 3;
  obs_space_.high = Eigen::Vector3d(1.0, 1.0, 8.0);
  obs_space_.low = -obs_space_.high;
  action_space_ = ActionSpace::continuous(Eigen::VectorXd::Constant(1, -2.0), Eigen::VectorXd::Constant(1, 2.0));
}

Eigen::VectorXf Pendulum::observe() const {
  return Eigen::Vector3f(static_cast<float>(std::cos(state_[0])), static_cast<float>(std::sin(state_[0])),
                         static_cast<float>(state_[1]));
}

Eigen::VectorXd Pendulum::state_from_observation(const Eigen::VectorXf& o) const {
  check_observation(*this, o);
  Eigen::VectorXd s(2);
  s << observed_angle(id(), o[0], o[1], "theta"), o[2];
  return s;
}

Eigen::VectorXf Pendulum::do_reset() {
  const double th = uniform(rng_, -kPi, kPi);
  const double thdot = uniform(rng_, -1.0, 1.0);
  state_ = Eigen::Vector2d(th, thdot);
  return observe();
}

Eigen::VectorXf Pendulum::do_reset_to_state(const Eigen::VectorXd& state) {
  state_ = state;
  return observe();
}

StepResult Pendulum::do_step(const Action& action) {
  const PendulumStep s = pendulum_step(state_, action.value[0]);
  state_ = s.state;
  StepResult r;
  r.observation = observe();
  r.reward = s.reward;
  r.terminated = false;
  return r;
}

}  // namespace ar
