#pragma once
/// \file
/// The environment interface of adaptive-rollout: Gymnasium-style reset/step over plain Eigen
/// vectors. Dynamics live in double precision; observations are float32 like Gymnasium's.
/// Nothing here includes torch; tensor conversion and the batched termination functions live
/// in envs/tensor.h and envs/termination.h.

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace ar {

/// Observation space: a box of `dim` float32 values. Bounds may be +-infinity.
struct ObservationSpace {
  /// Number of observation values.
  int64_t dim = 0;
  /// Per-value bounds, each of size `dim` (Gymnasium's `Box.low` / `Box.high`).
  Eigen::VectorXd low, high;
};

/// Action space: either `n` discrete actions {0, ..., n-1} or a box of `dim` continuous values.
struct ActionSpace {
  enum class Kind { kDiscrete, kContinuous };
  Kind kind = Kind::kDiscrete;
  /// Number of discrete actions (0 for continuous spaces).
  int64_t n = 0;
  /// Number of continuous action values (0 for discrete spaces).
  int64_t dim = 0;
  /// Continuous bounds, each of size `dim` (empty for discrete spaces).
  Eigen::VectorXd low, high;

  /// A discrete space with `n` actions.
  static ActionSpace discrete(int64_t n);
  /// A continuous box space with the given bounds (same size).
  static ActionSpace continuous(Eigen::VectorXd low, Eigen::VectorXd high);

  bool is_discrete() const { return kind == Kind::kDiscrete; }
  /// Width of the action as a model input: `n` (one-hot) for discrete, `dim` for continuous.
  int64_t encoded_width() const { return is_discrete() ? n : dim; }
};

/// One action: a discrete index or a continuous vector. Build with `Action::discrete(i)` or
/// `Action::continuous(v)`.
struct Action {
  /// Discrete index; -1 when the action is continuous.
  int64_t index = -1;
  /// Continuous values; empty when the action is discrete.
  Eigen::VectorXd value;

  static Action discrete(int64_t i) { return Action{i, {}}; }
  static Action continuous(Eigen::VectorXd v) { return Action{-1, std::move(v)}; }
  bool is_discrete() const { return value.size() == 0; }
  /// Human-readable form for error messages, e.g. "2" or "[0.5, -1]".
  std::string to_string() const;
};

/// What `Env::step` returns (Gymnasium's 5-tuple without `info`).
struct StepResult {
  /// Observation after the step, float32 like Gymnasium's `np.float32` arrays. Shape [obs_dim].
  Eigen::VectorXf observation;
  double reward = 0.0;
  /// The MDP reached a terminal state (no bootstrapping past it).
  bool terminated = false;
  /// The time limit was reached (bootstrap: the state is not terminal). Can be set together with
  /// `terminated`, exactly as Gymnasium's TimeLimit wrapper does.
  bool truncated = false;
  /// True when the episode is over for either reason.
  bool done() const { return terminated || truncated; }
};

/// The env's own random engine, seeded by `reset(seed)`.
using EnvRng = std::mt19937_64;

/// A uniform double in [low, high) from 53 random bits: `low + (high - low) * u`, the form of
/// numpy's `Generator.uniform`. Independent of the standard library's distribution code, so
/// resets are identical across compilers.
double uniform(EnvRng& rng, double low, double high);

/// Whether `text` is an engine state as Env::engine_state() writes it.
bool valid_engine_state(const std::string& text);

/// Gymnasium-style environment with the TimeLimit wrapper built in.
///
/// The public methods are non-virtual: they check the call order, the action and the state
/// size, count steps and set `truncated`, then call the protected `do_*` hooks a concrete env
/// implements. Not thread-safe; one instance per run.
class Env {
 public:
  virtual ~Env() = default;

  /// Gymnasium id, e.g. "CartPole-v1".
  virtual std::string id() const = 0;
  virtual const ObservationSpace& observation_space() const = 0;
  virtual const ActionSpace& action_space() const = 0;
  /// Size of the internal (double) state; equals the observation dim for CartPole.
  virtual int64_t state_dim() const = 0;
  /// Truncation limit: `truncated` is set on the step whose count reaches it.
  virtual int64_t max_episode_steps() const = 0;
  /// Names of the internal state values, size `state_dim()` (CSV headers of env_replay).
  virtual std::vector<std::string> state_names() const = 0;

  /// Starts an episode and returns its first observation [obs_dim]. With a seed the env's
  /// generator is reseeded first (Gymnasium's `reset(seed=...)`); without one it continues from
  /// where it stands (a never-seeded env starts from seed 0).
  Eigen::VectorXf reset(std::optional<uint64_t> seed = std::nullopt);
  /// Starts an episode at the given internal state [state_dim], for replays and tests.
  /// Throws std::invalid_argument on a wrong size or a non-finite value.
  Eigen::VectorXf reset_to_state(const Eigen::VectorXd& state);
  /// Advances one step. Throws std::invalid_argument on an invalid action and std::logic_error
  /// when called before reset() or after the episode ended.
  StepResult step(const Action& action);

  /// The internal double state [state_dim].
  virtual Eigen::VectorXd state() const = 0;
  /// The internal state an observation [obs_dim] shows, for reset_to_state from replay data
  /// (ground-truth rollouts from a model's start states). Default: the observation itself, for
  /// envs whose observation is their state; envs that observe angles as (cos, sin) recover them
  /// with atan2 (exact up to float32 rounding). Throws std::invalid_argument on a wrong size or a
  /// value no state shows.
  virtual Eigen::VectorXd state_from_observation(const Eigen::VectorXf& observation) const;
  /// Steps taken in the current episode.
  int64_t elapsed_steps() const { return elapsed_; }
  /// True between the end of an episode and the next reset.
  bool episode_over() const { return over_; }
  /// The env's random engine as text (for checkpoints taken between episodes).
  std::string engine_state() const;
  /// Restores what engine_state() returned, so the next reset() draws what it would have.
  /// Throws std::invalid_argument when the text is not such a state.
  void set_engine_state(const std::string& state);

 protected:
  /// Draws a start state from `rng_` and returns the observation.
  virtual Eigen::VectorXf do_reset() = 0;
  /// Sets the (already size-checked) state and returns the observation.
  virtual Eigen::VectorXf do_reset_to_state(const Eigen::VectorXd& state) = 0;
  /// Applies an already validated action; fills observation, reward and terminated.
  virtual StepResult do_step(const Action& action) = 0;

  EnvRng rng_{0};

 private:
  void check_action(const Action& action) const;
  bool started_ = false;
  bool over_ = false;
  bool ended_by_termination_ = false;
  int64_t elapsed_ = 0;
};

}  // namespace ar
