#include "envs/env.h"

#include <sstream>
#include <stdexcept>

namespace ar {

ActionSpace ActionSpace::discrete(int64_t n) {
  if (n < 1) {
    throw std::invalid_argument("ActionSpace::discrete: n = " + std::to_string(n) +
                                " is invalid; expected n >= 1");
  }
  ActionSpace s;
  s.kind = Kind::kDiscrete;
  s.n = n;
  return s;
}

ActionSpace ActionSpace::continuous(Eigen::VectorXd low, Eigen::VectorXd high) {
  if (low.size() == 0 || low.size() != high.size()) {
    throw std::invalid_argument("ActionSpace::continuous: low has " + std::to_string(low.size()) +
                                " values and high " + std::to_string(high.size()) +
                                "; expected the same non-zero size");
  }
  ActionSpace s;
  s.kind = Kind::kContinuous;
  s.dim = low.size();
  s.low = std::move(low);
  s.high = std::move(high);
  return s;
}

std::string Action::to_string() const {
  if (is_discrete()) return std::to_string(index);
  std::ostringstream os;
  os << '[';
  for (Eigen::Index i = 0; i < value.size(); ++i) os << (i ? ", " : "") << value[i];
  os << ']';
  return os.str();
}

double uniform(EnvRng& rng, double low, double high) {
  const double u = static_cast<double>(rng() >> 11) * 0x1.0p-53;
  return low + (high - low) * u;
}

bool valid_engine_state(const std::string& text) {
  std::istringstream is(text);
  EnvRng rng;
  is >> rng;
  return !is.fail();
}

std::string Env::engine_state() const {
  std::ostringstream os;
  os << rng_;
  return os.str();
}

void Env::set_engine_state(const std::string& state) {
  std::istringstream is(state);
  EnvRng rng;
  is >> rng;
  if (is.fail()) throw std::invalid_argument(id() + ": set_engine_state got text that is not an engine state");
  rng_ = rng;
}

Eigen::VectorXf Env::reset(std::optional<uint64_t> seed) {
  if (seed) rng_.seed(*seed);
  Eigen::VectorXf obs = do_reset();
  started_ = true;
  over_ = false;
  elapsed_ = 0;
  return obs;
}

Eigen::VectorXf Env::reset_to_state(const Eigen::VectorXd& state) {
  if (state.size() != state_dim()) {
    throw std::invalid_argument(id() + ": reset_to_state got a state of " +
                                std::to_string(state.size()) + " values; expected " +
                                std::to_string(state_dim()));
  }
  if (!state.allFinite()) {
    throw std::invalid_argument(id() + ": reset_to_state got a non-finite state value");
  }
  Eigen::VectorXf obs = do_reset_to_state(state);
  started_ = true;
  over_ = false;
  elapsed_ = 0;
  return obs;
}

Eigen::VectorXd Env::state_from_observation(const Eigen::VectorXf& observation) const {
  if (observation.size() != observation_space().dim || observation.size() != state_dim()) {
    throw std::invalid_argument(id() + ": state_from_observation got an observation of " +
                                std::to_string(observation.size()) + " values; expected " +
                                std::to_string(observation_space().dim) + " (and an env whose observation is its state)");
  }
  if (!observation.allFinite()) throw std::invalid_argument(id() + ": state_from_observation got a non-finite value");
  return observation.cast<double>();
}

void Env::check_action(const Action& action) const {
  const ActionSpace& space = action_space();
  if (space.is_discrete()) {
    if (!action.is_discrete() || action.index < 0 || action.index >= space.n) {
      throw std::invalid_argument(id() + ": action " + action.to_string() +
                                  " is invalid; expected a discrete action in {0, ..., " +
                                  std::to_string(space.n - 1) + "}");
    }
    return;
  }
  if (action.is_discrete() || action.value.size() != space.dim || !action.value.allFinite()) {
    throw std::invalid_argument(id() + ": action " + action.to_string() +
                                " is invalid; expected " + std::to_string(space.dim) +
                                " finite continuous value(s)");
  }
}

StepResult Env::step(const Action& action) {
  if (!started_) {
    throw std::logic_error(id() + ": step() called before reset()");
  }
  if (over_) {
    throw std::logic_error(id() + ": step() called after the episode ended (" +
                           (ended_by_termination_ ? "terminated" : "truncated") + " at step " +
                           std::to_string(elapsed_) + "); call reset() first");
  }
  check_action(action);
  StepResult result = do_step(action);
  ++elapsed_;
  // Gymnasium's TimeLimit: truncated when the count reaches the limit, even on a terminal step.
  result.truncated = elapsed_ >= max_episode_steps();
  over_ = result.done();
  ended_by_termination_ = result.terminated;
  return result;
}

}  // namespace ar
