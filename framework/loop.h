#pragma once
/// \file
/// The one training loop: drives any Agent on any Env and records per-episode metrics. It
/// contains no agent-specific code.

#include "framework/agent.h"

#include <cstdint>
#include <functional>
#include <optional>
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
};

/// Options for train().
struct LoopOptions {
  /// Episodes to run. Default: 200 (the paper's).
  int64_t episodes_ = 200;
  /// Seed for the first reset; later episodes continue the env's generator. Default: 0.
  uint64_t env_seed_ = 0;
  /// Stop after this many env steps in total (0: no limit). The episode in progress ends there
  /// and is reported with the steps it had. Default: 0.
  int64_t max_steps_ = 0;

  LoopOptions& episodes(int64_t v) { episodes_ = v; return *this; }
  LoopOptions& env_seed(uint64_t v) { env_seed_ = v; return *this; }
  LoopOptions& max_steps(int64_t v) { max_steps_ = v; return *this; }
  void validate() const;
};

/// Called after every episode; return false to stop training early.
using EpisodeCallback = std::function<bool(const EpisodeMetrics&)>;

/// Runs `options.episodes` episodes of `agent` on `env`. Returns the metrics of every episode.
std::vector<EpisodeMetrics> train(Env& env, Agent& agent, const LoopOptions& options,
                                  const EpisodeCallback& on_episode = {});

}  // namespace ar
