#pragma once
// The flags of a sweep main that split one sweep across processes (docs/cluster.md).

#include "framework/experiment.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <cstdlib>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace ar {

/// --shard I/N and --aggregate-only of the sweep mains (run_sweep; docs/cluster.md).
struct SweepFlags {
  std::string shard;  ///< "I/N"; empty: Slurm's array variables, else the whole sweep
  bool aggregate_only = false;

  void add(CLI::App& app) {
    app.add_option("--shard", shard,
                   "run shard I/N (0 <= I < N) of the sweep's runs, cost-balanced, into a folder the other shards "
                   "share (default: SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT in a job "
                   "array task; --shard 0/1 runs the whole sweep there)");
    app.add_flag("--aggregate-only", aggregate_only,
                 "run nothing: aggregate the runs complete in --out, list the missing ones (exit 1 if any)");
  }
  /// The shard in effect: --shard, else Slurm's array variables (none when aggregating), else
  /// the whole sweep. Throws std::invalid_argument naming the value.
  Shard resolve() const {
    if (!shard.empty()) return parse_shard(shard);
    if (aggregate_only) return Shard{};
    const auto slurm = shard_from_slurm(std::getenv("SLURM_ARRAY_TASK_ID"), std::getenv("SLURM_ARRAY_TASK_MIN"),
                                        std::getenv("SLURM_ARRAY_TASK_MAX"), std::getenv("SLURM_ARRAY_TASK_COUNT"));
    if (slurm && !slurm->whole()) {
      // An array over configurations (one --out per task) must not split each sweep silently.
      spdlog::warn("running shard {} of this sweep, from Slurm's array variables; pass --shard 0/1 to run the whole "
                   "sweep in an array task", slurm->label());
    }
    return slurm ? *slurm : Shard{};
  }
  /// Keys config.toml leaves out: they differ between the shards and the aggregation of one sweep.
  static std::vector<std::string> omissions() { return {"shard", "aggregate-only"}; }
};

/// The loop options of every run: --eval-every N and --eval-episodes M (greedy evaluation
/// episodes, train_and_evaluate), --checkpoint-every C (checkpoints in the run folder), and the
/// diagnostics --probe-states P (LoopOptions::probe_states_) and --novelty-reference R
/// (RolloutOptions::novelty_reference_: the main copies it into its rollout options).
struct LoopFlags {
  int64_t every = 0, episodes = LoopOptions{}.eval_episodes_;
  int64_t checkpoint_every = 0;
  int64_t probe_states = 0, novelty_reference = 0;

  void add(CLI::App& app) {
    app.add_option("--eval-every", every,
                   "after every N-th training episode, run --eval-episodes greedy episodes on a separately seeded env "
                   "(evaluations.csv per run, greedy returns in summary.md); 0: none")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{10000000}));
    app.add_option("--eval-episodes", episodes, "greedy episodes per evaluation")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{1}, int64_t{100000}));
    app.add_option("--checkpoint-every", checkpoint_every,
                   "write the whole state of each run to <run folder>/checkpoint.pt after every N-th episode; a "
                   "killed run resumes from its checkpoint with the uninterrupted run's result (removed once the "
                   "run is complete); 0: none (a checkpoint on disk is still resumed from)")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{10000000}));
    app.add_option("--probe-states", probe_states,
                   "diagnostic: the greedy policy's change per episode on this many fixed probe states (random-action "
                   "states of the env, the same for every strategy of a seed), episodes.csv column policy_change; 0: off")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{100000}));
    app.add_option("--novelty-reference", novelty_reference,
                   "diagnostic: distance of the simulated s' trained on (and of the real batch's s') to the nearest of this "
                   "many replay states, in replay standard deviations, episodes.csv columns mean_novelty and "
                   "mean_real_novelty; 0: off")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{1000000}));
  }
  /// The loop options of a run with seed generators `rngs` and `episodes` training episodes,
  /// checkpointing to (and resuming from) `checkpoint_path` (run_checkpoint_path).
  LoopOptions options(int64_t training_episodes, const RunRngs& rngs, const std::string& checkpoint_path) const {
    return LoopOptions()
        .episodes(training_episodes)
        .env_seed(rngs.env_seed)
        .eval_every(every)
        .eval_episodes(episodes)
        .eval_env_seed(rngs.eval_env_seed)
        .checkpoint_every(checkpoint_every)
        .checkpoint_path(checkpoint_path)
        // run_comparison removes it once the run's CSVs are on disk.
        .remove_checkpoint(false)
        .probe_states(probe_states)
        .probe_seed(rngs.probe_seed);
  }
  /// For the summary's scale line: what evaluation ran (empty when none).
  std::string scale_note() const {
    return every > 0 ? " Greedy evaluation: " + std::to_string(episodes) + " episodes after training episodes " +
                           std::to_string(every) + ", " + std::to_string(2 * every) + ", ..." : "";
  }
  /// config.txt lines, only when evaluating or diagnosing (folders made without them resume
  /// unchanged).
  std::string config_lines() const {
    std::string s = every > 0 ? "eval_every " + std::to_string(every) + "\neval_episodes " + std::to_string(episodes) + "\n" : "";
    if (probe_states > 0) s += "probe_states " + std::to_string(probe_states) + "\n";
    if (novelty_reference > 0) s += "novelty_reference " + std::to_string(novelty_reference) + "\n";
    return s;
  }
  /// Throws std::invalid_argument when evaluating with an agent that has no greedy policy,
  /// probing with one that has no greedy probe, or checkpointing with one that cannot checkpoint.
  void check(const Agent& agent) const {
    if (checkpoint_every > 0 && !agent.can_checkpoint()) {
      throw std::invalid_argument("--checkpoint-every " + std::to_string(checkpoint_every) + " needs an agent that checkpoints, which '" +
                                  agent.name() + "' does not (Agent::serialize); expected --checkpoint-every 0");
    }
    if (every > 0 && !agent.has_greedy()) {
      throw std::invalid_argument("--eval-every " + std::to_string(every) + " needs a greedy policy, which agent '" +
                                  agent.name() + "' does not have (Agent::act_greedy); expected --eval-every 0");
    }
    if (probe_states > 0 && !agent.has_greedy_probe()) {
      throw std::invalid_argument("--probe-states " + std::to_string(probe_states) + " needs a greedy probe, which agent '" +
                                  agent.name() + "' does not have (Agent::greedy_probe); expected --probe-states 0");
    }
  }
  /// One run: train() without evaluation, train_and_evaluate on a second instance of the env with.
  RunResult run(Env& env, const std::function<std::unique_ptr<Env>()>& make_eval_env, Agent& agent,
                const LoopOptions& options, const EpisodeCallback& on_episode) const {
    if (options.eval_every_ == 0) return train(env, agent, options, on_episode);
    const std::unique_ptr<Env> eval_env = make_eval_env();
    return train_and_evaluate(env, *eval_env, agent, options, on_episode);
  }
};

/// `a` followed by `b`.
inline std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace ar
