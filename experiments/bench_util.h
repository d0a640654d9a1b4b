#pragma once
// Pieces shared by the speed mains (bench_vlearning, bench_agents): the totals of a run's
// episodes and the process's peak RSS.
#include "framework/loop.h"

#include <sys/resource.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace ar {

/// Totals over a run's episodes.
struct EpisodeTotals {
  int64_t steps = 0;         ///< env steps of all episodes
  double mean_return = 0.0;  ///< mean undiscounted return per episode (0 without episodes)
  /// Mean simulated horizon, each episode's mean weighted by its length; episodes before learning
  /// starts (NaN horizon) are left out; 0 when no episode has one.
  double mean_horizon = 0.0;
};

/// The totals of `episodes`.
inline EpisodeTotals episode_totals(const std::vector<EpisodeMetrics>& episodes) {
  EpisodeTotals t;
  int64_t horizon_steps = 0;
  double ret = 0.0, horizon_sum = 0.0;
  for (const EpisodeMetrics& m : episodes) {
    t.steps += m.length;
    ret += m.return_;
    if (std::isfinite(m.mean_horizon)) {
      horizon_sum += m.mean_horizon * static_cast<double>(m.length);
      horizon_steps += m.length;
    }
  }
  if (!episodes.empty()) t.mean_return = ret / static_cast<double>(episodes.size());
  if (horizon_steps > 0) t.mean_horizon = horizon_sum / static_cast<double>(horizon_steps);
  return t;
}

/// This process's peak resident set size so far, in MiB (getrusage's ru_maxrss, KiB, / 1024).
inline double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

}  // namespace ar
