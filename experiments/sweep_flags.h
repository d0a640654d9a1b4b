#pragma once
// The flags of a sweep main that split one sweep across processes (docs/cluster.md).

#include "framework/experiment.h"

#include <CLI/CLI.hpp>

#include <cstdlib>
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
                   "share (default: SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT when set)");
    app.add_flag("--aggregate-only", aggregate_only,
                 "run nothing: aggregate the runs complete in --out, list the missing ones (exit 1 if any)");
  }
  /// The shard in effect: --shard, else Slurm's array variables (none when aggregating), else
  /// the whole sweep. Throws std::invalid_argument naming the value.
  Shard resolve() const {
    if (!shard.empty()) return parse_shard(shard);
    if (aggregate_only) return Shard{};
    const auto slurm = shard_from_slurm(std::getenv("SLURM_ARRAY_TASK_ID"), std::getenv("SLURM_ARRAY_TASK_MIN"),
                                        std::getenv("SLURM_ARRAY_TASK_COUNT"));
    return slurm ? *slurm : Shard{};
  }
  /// Keys config.toml leaves out: they differ between the shards and the aggregation of one sweep.
  static std::vector<std::string> omissions() { return {"shard", "aggregate-only"}; }
};

/// `a` followed by `b`.
inline std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace ar
