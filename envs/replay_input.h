#pragma once
/// \file
/// The text inputs of `env_replay` (a state and an action sequence, comma-separated) and the
/// checked replay itself, as library functions so that the parser is unit-tested and fuzzed.

#include "envs/env.h"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace ar {

/// `text` = D comma-separated finite numbers for `env`'s internal state (Env::state_dim()).
/// Throws std::invalid_argument naming the position and what was expected.
Eigen::VectorXd parse_replay_state(const Env& env, const std::string& text);

/// `text` = comma-separated actions: integers in [0, n) for discrete spaces, finite numbers
/// for one-dimensional continuous ones (Pendulum's torque). Throws std::invalid_argument
/// naming the position and what was expected.
std::vector<Action> parse_replay_actions(const Env& env, const std::string& text);

/// One step of a replay: the internal state after it and the step's result.
struct ReplayStep {
  Eigen::VectorXd state;
  StepResult result;
};

/// Resets `env` to `state` and steps it under `actions` until the episode ends. Throws
/// std::invalid_argument naming the step when a state or reward stops being finite (a state
/// whose dynamics overflow), so nothing non-finite is ever printed.
std::vector<ReplayStep> replay_env(Env& env, const Eigen::VectorXd& state, const std::vector<Action>& actions);

}  // namespace ar
