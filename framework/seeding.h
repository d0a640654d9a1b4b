#pragma once
/// \file
/// Seeding: one experiment seed derives independent random streams for every consumer. The
/// library never seeds or reads torch's global generator; it uses the generators passed in.

#include <ATen/core/Generator.h>

#include <cstdint>

namespace ar {

class StateArchive;

/// The consumers of randomness in one run. The value is the stream id fed to derive_seed.
enum class RngStream : uint64_t {
  kEnv = 1,          ///< env resets
  kExploration = 2,  ///< epsilon-greedy draws, exploration noise
  kModelInit = 3,    ///< parameter initialisation
  kDropout = 4,      ///< MC-dropout masks and rollout particle noise
  kReplay = 5,       ///< minibatch and normalizer-sample indices
  kEvalEnv = 6,      ///< resets of the evaluation env (greedy episodes)
  kEvaluation = 7,   ///< an agent's draws while acting greedily (MC-dropout samples of its Q)
  kAnalysis = 8,     ///< analyses of agent snapshots (framework/calibration.h: start states, particles, bootstrap)
  kProbe = 9,        ///< the policy-change diagnostic's probe states and greedy draws (LoopOptions::probe_states_)
};

/// A 64-bit seed for `stream` from the experiment `seed`: splitmix64 over (seed, stream), so
/// streams are decorrelated and adding a stream never changes the others.
uint64_t derive_seed(uint64_t seed, RngStream stream);

/// A CPU generator seeded with `seed`.
at::Generator make_generator(uint64_t seed);

/// The generators of one run, all derived from one experiment seed.
struct RunRngs {
  /// Builds every stream from `seed` with derive_seed.
  explicit RunRngs(uint64_t seed);
  uint64_t seed;
  /// Seed for `Env::reset(seed)` of the first episode (later episodes continue the env's engine).
  uint64_t env_seed;
  at::Generator exploration;
  at::Generator model_init;
  at::Generator dropout;
  at::Generator replay;
  /// Seed for the evaluation env's first reset (LoopOptions::eval_env_seed_).
  uint64_t eval_env_seed;
  /// Draws of Agent::act_greedy, so evaluating never moves the training streams.
  at::Generator evaluation;
  /// Seed of the policy-change diagnostic (LoopOptions::probe_seed_): its probe states and the
  /// generator Agent::greedy_probe builds afresh at every probe.
  uint64_t probe_seed;
  /// Checkpoint state: every generator's state (the seeds must match the saved run's).
  void serialize(StateArchive& archive);
};

/// A uniform double in [0, 1) from 53 bits of `gen` (cheaper than a one-element tensor draw).
double uniform01(at::Generator& gen);
/// A uniform integer in [0, n) from `gen`; n >= 1.
int64_t uniform_int(at::Generator& gen, int64_t n);

}  // namespace ar
