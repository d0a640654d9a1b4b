#pragma once
/// \file
/// The one training loop: drives any Agent on any Env and records per-episode metrics. It
/// contains no agent-specific code.

#include "framework/agent.h"

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace ar {

/// Metrics of one episode.
struct EpisodeMetrics {
  int64_t episode = 0;  ///< from 0
  double return_ = 0.0;  ///< undiscounted sum of rewards
  int64_t length = 0;   ///< env steps
  /// Means over the episode's learning steps of UpdateInfo's fields (NaN if none measured).
  double mean_horizon = 0.0, mean_model_error = 0.0, mean_value_error = 0.0;
  double wall_seconds = 0.0;   ///< wall time of the episode, learning included
  double steps_per_second = 0.0;  ///< length / wall_seconds
  bool terminated = false, truncated = false;
  /// Diagnostics, means over the episode's learning steps of UpdateInfo's sim_trained,
  /// value_divisor and mean_value_variance (NaN if none measured).
  double mean_sim_trained = std::numeric_limits<double>::quiet_NaN();
  double mean_value_divisor = std::numeric_limits<double>::quiet_NaN();
  double mean_value_variance = std::numeric_limits<double>::quiet_NaN();
  /// How much the greedy policy changed during the episode on the run's probe states
  /// (LoopOptions::probe_states_): for discrete actions the fraction of probe states whose greedy
  /// action differs from the one before the episode; for continuous actions the mean over states
  /// and dimensions of |a - a_before| / (high - low). NaN when probes are off.
  double policy_change = std::numeric_limits<double>::quiet_NaN();
  /// Mean over the episode's learning steps of UpdateInfo::novelty and real_novelty (NaN unless
  /// RolloutOptions::record_novelty_).
  double mean_novelty = std::numeric_limits<double>::quiet_NaN();
  double mean_real_novelty = std::numeric_limits<double>::quiet_NaN();
};

/// The probe states of the policy-change diagnostic (LoopOptions::probe_states_): `count`
/// observations met by uniformly random actions from `env.reset(seed)` on (a reset after each
/// episode end; terminal observations are not kept), the actions drawn from a splitmix64 stream
/// seeded with `seed`. A function of the env (its type and options, such as the step limit),
/// count and seed alone. Leaves `env` mid-episode:
/// reset it (with a seed) before using it again. count >= 1.
std::vector<Eigen::VectorXf> probe_states(Env& env, int64_t count, uint64_t seed);

/// EpisodeMetrics::policy_change between two greedy_probe answers of the same probe states.
/// Throws std::invalid_argument when the sizes or the action kinds do not match.
double policy_change(const std::vector<Action>& before, const std::vector<Action>& after, const ActionSpace& space);

/// Options for train().
struct LoopOptions {
  /// Episodes to run. Default: 200 (the paper's).
  int64_t episodes_ = 200;
  /// Seed for the first reset; later episodes continue the env's generator. Default: 0.
  uint64_t env_seed_ = 0;
  /// Stop after this many env steps in total (0: no limit). The episode in progress ends there
  /// and is reported with the steps it had. Default: 0.
  int64_t max_steps_ = 0;

  /// Greedy evaluation (train_and_evaluate): after every eval_every_-th training episode, run
  /// eval_episodes_ episodes of Agent::act_greedy on the evaluation env. 0: never. Default: 0.
  int64_t eval_every_ = 0;
  /// Evaluation episodes each time. Default: 5.
  int64_t eval_episodes_ = 5;
  /// Seed of the evaluation env's first reset (RunRngs::eval_env_seed); later evaluation
  /// episodes continue its generator. Default: 0.
  uint64_t eval_env_seed_ = 0;

  /// Checkpoints: after every checkpoint_every_-th episode but the last, the whole state of the
  /// run (Agent::serialize, both envs' engines, the episodes and evaluations so far, the step
  /// count) is written atomically to checkpoint_path_. 0: never. Default: 0.
  int64_t checkpoint_every_ = 0;
  /// Where checkpoints go. When this file exists as the run starts, the run resumes from it
  /// (whatever checkpoint_every_ is; logged) and its result equals the uninterrupted run's bit
  /// for bit, wall-clock columns apart (restored episodes keep their recorded wall times and
  /// are not passed to on_episode again). The checkpoint must come from this run: agent, env,
  /// seeds, step budget, evaluation settings, network
  /// shapes, replay capacity, rule and uncertainty labels are checked, hyperparameters such as
  /// learning rates are not (a sweep's config.txt guards its run folders). Empty: no
  /// checkpoints. Default: empty.
  std::string checkpoint_path_;
  /// Remove checkpoint_path_ when the run completes (all episodes, or the step budget; not when
  /// on_episode stopped it). A caller that writes the run's results afterwards turns it off and
  /// removes the file itself once they are on disk (run_comparison does), so a kill between the
  /// two loses nothing. Default: true.
  bool remove_checkpoint_ = true;
  /// Agent snapshots: after each of these episode counts (1: after the first episode) the agent
  /// alone (save_agent) is written to snapshot_path(snapshot_dir_, n), before that episode's
  /// checkpoint, so a kill loses a snapshot only together with the episode it follows (the
  /// resumed run writes it again, identical). A run stopped early (step budget, on_episode)
  /// writes none after it. Each in [1, episodes_], no repeats. Default: none.
  std::vector<int64_t> snapshot_episodes_;
  /// Folder of the snapshots (created when missing). Default: empty (needed with snapshots).
  std::string snapshot_dir_;
  /// The policy-change diagnostic (EpisodeMetrics::policy_change): this many probe states, met by
  /// uniformly random actions from resets of the training env seeded with probe_seed_ before
  /// the run starts (so the same states for every agent and rule of a seed; the env is then reset
  /// with env_seed_ as without probes), and Agent::greedy_probe on them before the first episode
  /// and after each. 0: off. In [0, 100000]. Default: 0.
  int64_t probe_states_ = 0;
  /// Seed of the probe states and of Agent::greedy_probe (RunRngs::probe_seed). Default: 0.
  uint64_t probe_seed_ = 0;
  LoopOptions& episodes(int64_t v) { episodes_ = v; return *this; }
  LoopOptions& snapshots(std::vector<int64_t> v, std::string dir) {
    snapshot_episodes_ = std::move(v);
    snapshot_dir_ = std::move(dir);
    return *this;
  }
  LoopOptions& env_seed(uint64_t v) { env_seed_ = v; return *this; }
  LoopOptions& max_steps(int64_t v) { max_steps_ = v; return *this; }
  LoopOptions& eval_every(int64_t v) { eval_every_ = v; return *this; }
  LoopOptions& eval_episodes(int64_t v) { eval_episodes_ = v; return *this; }
  LoopOptions& eval_env_seed(uint64_t v) { eval_env_seed_ = v; return *this; }
  LoopOptions& checkpoint_every(int64_t v) { checkpoint_every_ = v; return *this; }
  LoopOptions& checkpoint_path(std::string v) { checkpoint_path_ = std::move(v); return *this; }
  LoopOptions& remove_checkpoint(bool v) { remove_checkpoint_ = v; return *this; }
  LoopOptions& probe_states(int64_t v) { probe_states_ = v; return *this; }
  LoopOptions& probe_seed(uint64_t v) { probe_seed_ = v; return *this; }
  void validate() const;
};

/// `<dir>/agent_ep<episodes>.pt`: the agent snapshot after `episodes` episodes
/// (LoopOptions::snapshot_episodes_), readable with load_agent.
std::string snapshot_path(const std::string& dir, int64_t episodes);

/// Called after every episode; return false to stop training early.
using EpisodeCallback = std::function<bool(const EpisodeMetrics&)>;

/// Runs `options.episodes` episodes of `agent` on `env`. Returns the metrics of every episode
/// (those a checkpoint restored included). options.eval_every_ must be 0 (evaluation needs
/// train_and_evaluate's second env). With checkpoints on, throws before any step when the agent
/// cannot checkpoint (std::invalid_argument when Agent::can_checkpoint is false; what its
/// serialize throws, e.g. a user's uncertainty source's std::logic_error), and std::runtime_error
/// naming the file and the first mismatch when the checkpoint to resume from is not one of
/// this run (another agent, env, seed or configuration); the agent is then unchanged.
std::vector<EpisodeMetrics> train(Env& env, Agent& agent, const LoopOptions& options,
                                  const EpisodeCallback& on_episode = {});

/// Whether `options` resume from a checkpoint: checkpoint_path_ is set and the file exists.
bool has_checkpoint(const LoopOptions& options);

/// Writes the agent's whole state (Agent::serialize) to `path` atomically, e.g. at chosen
/// episodes for an offline analysis of its models. Throws std::logic_error when the agent
/// cannot checkpoint, std::runtime_error naming the path on an I/O error.
void save_agent(Agent& agent, const std::string& path);
/// Loads into `agent` what save_agent wrote, or the agent part of a run's checkpoint
/// (LoopOptions::checkpoint_path_). The whole agent part is verified first: a file of another
/// agent or configuration throws std::runtime_error naming the key, with the agent unchanged.
void load_agent(Agent& agent, const std::string& path);

/// One greedy evaluation episode.
struct EvaluationMetrics {
  int64_t after_episode = 0;  ///< training episodes completed before it (eval_every_, 2 eval_every_, ...)
  int64_t index = 0;          ///< 0 .. eval_episodes_ - 1 within that evaluation
  double return_ = 0.0;       ///< undiscounted sum of rewards
  int64_t length = 0;         ///< env steps
  bool terminated = false, truncated = false;
};

/// What train_and_evaluate returns: every training episode, then every evaluation episode in order.
struct TrainResult {
  std::vector<EpisodeMetrics> episodes;
  std::vector<EvaluationMetrics> evaluations;
};

/// train() with greedy evaluation: after every options.eval_every_-th training episode,
/// options.eval_episodes_ episodes of agent.act_greedy on `eval_env` (another instance of the
/// env; its first reset is seeded options.eval_env_seed_). Evaluation episodes neither observe
/// nor update and are not counted in the training steps, max_steps_ or wall time, and an agent
/// that keeps act_greedy off its training generators (the contract of Agent::act_greedy) trains
/// exactly as without them. Throws std::invalid_argument when evaluation is on and the agent
/// has no greedy policy (before any step).
TrainResult train_and_evaluate(Env& env, Env& eval_env, Agent& agent, const LoopOptions& options,
                               const EpisodeCallback& on_episode = {});

}  // namespace ar
