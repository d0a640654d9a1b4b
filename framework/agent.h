#pragma once
/// \file
/// The agent interface every learner implements, and what it reports back to the loop.

#include "envs/env.h"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace ar {

class StateArchive;
class ReplayBuffer;
class Rollout;
struct RolloutModels;

/// What analyses read of a model-based agent (framework/calibration.h): its rollout callbacks
/// (policy, models, value samples, termination), its rollout (K, rule, normalizer), its replay
/// and its discount. Pointers into the agent, valid while it lives; all null for an agent
/// without models.
struct ModelAccess {
  const RolloutModels* models = nullptr;
  const Rollout* rollout = nullptr;
  const ReplayBuffer* replay = nullptr;
  double gamma = 0.0;
  bool available() const { return models != nullptr && rollout != nullptr && replay != nullptr; }
};

/// One real environment transition, as the loop hands it to the agent.
struct Transition {
  Eigen::VectorXf observation;       ///< s [obs_dim]
  Action action;                     ///< a
  double reward = 0.0;               ///< r
  Eigen::VectorXf next_observation;  ///< s' [obs_dim]
  bool terminated = false;           ///< s' is terminal: no bootstrap
  bool truncated = false;            ///< the time limit ended the episode: bootstrap
};

/// What one learning step did, for the loop's per-episode metrics. NaN means "not measured".
struct UpdateInfo {
  /// Whether a learning step ran (false while the replay is still warming up).
  bool learned = false;
  /// Mean horizon over the start states of this step's rollout (0 for no rollout).
  double mean_horizon = std::numeric_limits<double>::quiet_NaN();
  /// Mean of the recorded model / value error estimates over this step's rollout.
  double mean_model_error = std::numeric_limits<double>::quiet_NaN();
  double mean_value_error = std::numeric_limits<double>::quiet_NaN();
  /// Simulated transitions generated (before picking N_rollout of them).
  int64_t simulated = 0;
  /// Simulated transitions the step's simulated update trained on: the picked count, 0 when the
  /// update was skipped (sim_update min:n=N, or nothing was generated); NaN without a rollout
  /// or under a target-expanding rule (no simulated transition is trained on).
  double sim_trained = std::numeric_limits<double>::quiet_NaN();
  /// The value divisor d in effect (the normalizer's norm.value(v) = v / d, measured as
  /// 1 / norm.value(1)) when this step's rollout recorded value variances, else NaN.
  double value_divisor = std::numeric_limits<double>::quiet_NaN();
  /// The raw value variance behind mean_value_error: mean_value_error x value_divisor.
  double mean_value_variance = std::numeric_limits<double>::quiet_NaN();
  /// Novelty of the simulated transitions trained on (RolloutOptions::record_novelty_): the mean
  /// over them of the distance from s' to the nearest reference replay state, in units of the
  /// replay's per-dimension standard deviation (nearest_replay_distance); real_novelty is the
  /// same for the real batch's s', the baseline (while the replay holds at most the reference
  /// count, the real s' are themselves references, at distance about 0). NaN when not recorded
  /// or nothing was trained on.
  double novelty = std::numeric_limits<double>::quiet_NaN();
  double real_novelty = std::numeric_limits<double>::quiet_NaN();
};

/// A learner the shared loop drives (acme's Actor, with learning folded into update()).
/// The loop calls, per episode: begin_episode, then per step act -> env.step -> observe -> update.
class Agent {
 public:
  virtual ~Agent() = default;
  /// Name for logs ("vlearning").
  virtual std::string name() const = 0;
  /// Start of episode `episode` (from 0): exploration schedules step here.
  virtual void begin_episode(int64_t episode) { (void)episode; }
  /// The action to take at observation [obs_dim] (with exploration).
  virtual Action act(const Eigen::VectorXf& observation) = 0;
  /// Stores a real transition.
  virtual void observe(const Transition& transition) = 0;
  /// One learning step after observe().
  virtual UpdateInfo update() = 0;
  /// Whether act_greedy is implemented (evaluation episodes need it).
  virtual bool has_greedy() const { return false; }
  /// Whether greedy_probe is implemented (the loop's policy-change diagnostic needs it).
  virtual bool has_greedy_probe() const { return false; }
  /// The greedy policy's actions at `states` (each [obs_dim]), one per state, for the loop's
  /// policy-change diagnostic (LoopOptions::probe_states_). Whatever randomness it needs (MC
  /// samples of a Q) comes from a generator seeded with `seed` alone, made afresh at each call:
  /// the answer is a function of the agent's parameters and `seed`, and no generator of the
  /// agent moves, so training and evaluation are unchanged by probing. Default: throws
  /// std::logic_error naming the agent.
  virtual std::vector<Action> greedy_probe(const std::vector<Eigen::VectorXf>& states, uint64_t seed) {
    (void)states, (void)seed;
    throw std::logic_error("agent '" + name() + "' has no greedy probe (Agent::greedy_probe); expected --probe-states 0");
  }
  /// The action of the greedy policy (no exploration) at observation [obs_dim], for evaluation
  /// episodes. Must not draw from the generators training uses (RunRngs::evaluation is there
  /// for this), so that evaluating leaves the training run unchanged. Default: throws
  /// std::logic_error naming the agent.
  virtual Action act_greedy(const Eigen::VectorXf& observation) {
    (void)observation;
    throw std::logic_error("agent '" + name() + "' has no greedy policy (Agent::act_greedy); expected evaluation off");
  }
  /// The agent's models and rollout for analyses. Default: none (ModelAccess::available() false).
  /// Calling the callbacks draws from the agent's own generators: analyse a copy (load_agent
  /// into a second agent), not an agent that is still training.
  virtual ModelAccess model_access() const { return {}; }
  /// Whether serialize is implemented (checkpoints need it).
  virtual bool can_checkpoint() const { return false; }
  /// Checkpoint state (models/state.h): everything the agent needs to continue exactly as if it
  /// had not been interrupted: networks, optimizer moments, replay, normalizers, rule state,
  /// generators, counters. The loop calls it between episodes only. Default: throws
  /// std::logic_error naming the agent.
  virtual void serialize(StateArchive& archive) {
    (void)archive;
    throw std::logic_error("agent '" + name() + "' cannot checkpoint (Agent::serialize); expected --checkpoint-every 0");
  }
};

}  // namespace ar
