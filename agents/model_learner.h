#pragma once
/// \file
/// The learned environment model every model-based agent here shares: f(s, a) -> s' (behind an
/// uncertainty source: MC dropout or a bootstrap ensemble, framework/particles.h) and
/// r(s, a, s'), their Adam optimizers, the L2 training step on real transitions and the periodic
/// refit of f's normalizers. Agents own one and hand its callbacks to the rollout component.

#include "envs/termination.h"
#include "framework/particles.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "models/models.h"

#include <ATen/core/Generator.h>
#include "models/training.h"

#include <functional>
#include <memory>

namespace ar {

/// Options of ModelLearner (the paper's section 5.2 defaults).
struct ModelLearnerConfig {
  /// Hidden width of f and r. Default: 8.
  int64_t hidden = 8;
  /// Hidden layers of f and r. Default: 2.
  int64_t hidden_layers = 2;
  /// MC-dropout probability of f (r has none). Default: 0.05.
  double dropout = 0.05;
  /// Adam learning rate of f and r. Default: 1e-3.
  double lr = 1e-3;
  /// Refit f's normalizers on the whole replay every this many env steps (0: never). Default: 100.
  int64_t refit_every = 100;
  /// f's uncertainty source, a label of particle_dynamics_registry(): "dropout" (default, the
  /// paper) or "ensemble:e=5" (bootstrap ensemble, TS-inf), "ensemble:e=5:ts=1", ...
  std::string uncertainty = "dropout";
  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// Hidden width of the learned termination classifier (RolloutOptions::termination_ = "learned").
inline constexpr int64_t kTerminationHidden = 32;

/// f and r with their optimizers, and the termination test of imagined states. Not copyable
/// (callbacks refer to it).
class ModelLearner {
 public:
  /// Actions enter the models as `encode(actions)` [N, action_dim]. Parameters from `init_gen`.
  /// `termination` (RolloutOptions::termination_): "known" and "none" add nothing; "learned"
  /// adds a classifier of s' [N, D] -> terminal (an MLP of kTerminationHidden units, its
  /// parameters drawn from `init_gen` after f's and r's) trained with each model step.
  ModelLearner(ModelLearnerConfig config, int64_t state_dim, int64_t action_dim,
               std::function<torch::Tensor(const torch::Tensor&)> encode, at::Generator& init_gen,
               const std::string& termination = "known");
  ModelLearner(const ModelLearner&) = delete;
  ModelLearner& operator=(const ModelLearner&) = delete;

  /// Refits f's normalizers from all of `replay` when `env_step` is the first call or
  /// refit_every steps after the last refit.
  void maybe_refit(int64_t env_step, const ReplayBuffer& replay);
  /// One Adam step on f (each ensemble member on its own bootstrap rows drawn from `replay`)
  /// and one on r (L2 losses, dropout on) from a batch of real transitions; under "learned"
  /// termination also one on the classifier (binary cross-entropy on batch.terminated, the
  /// positive class weighted by w, the ratio of non-terminal to terminal transitions seen so far,
  /// clamped to [1, 1000], because terminal transitions are rare: one per episode; the learned
  /// odds are divided by w again when predicting).
  void train(const TransitionBatch& batch, const ReplayBuffer& replay, at::Generator& dropout_gen);
  /// The termination test for imagined states, [N, D] -> [N] bool: `known` (the env's) under
  /// "known", never terminal under "none", the classifier's P(terminal) > 0.5 under "learned"
  /// (never terminal before its first training step). The learned test refers to this object
  /// and must not outlive it.
  TerminationFn imagined_termination(TerminationFn known) const;
  /// The classifier's P(terminal), the class weighting undone: next states [N, D] -> [N].
  /// Throws std::logic_error unless the termination is "learned".
  torch::Tensor termination_probability(const torch::Tensor& next_states) const;
  /// The termination mode ("known", "learned", "none").
  const std::string& termination() const { return termination_; }
  /// encode_action, sample_particles and reward for the rollout (policy, value_samples and
  /// terminal are the agent's to add).
  RolloutModels rollout_callbacks() const;

  const ParticleDynamics& dynamics() const { return *f_; }
  const RewardModel& reward() const { return r_; }
  torch::Tensor encode(const torch::Tensor& actions) const { return encode_(actions); }
  /// Checkpoint state: f behind its source, r, their optimizers, the last refit step and the
  /// learned termination classifier with its statistics.
  void serialize(StateArchive& archive);

 private:
  ModelLearnerConfig config_;
  std::function<torch::Tensor(const torch::Tensor&)> encode_;
  std::unique_ptr<ParticleDynamics> f_;
  RewardModel r_{nullptr};
  std::unique_ptr<Adam> opt_r_;
  int64_t last_refit_ = -1;
  std::string termination_;
  Mlp term_{nullptr};  // "learned" only
  std::unique_ptr<Adam> opt_term_;
  double seen_terminal_ = 0.0, seen_total_ = 0.0, positive_weight_ = 1.0;
  torch::Tensor term_sum_, term_sum_sq_;  // [D] double: the next states trained on, for standardizing
  torch::Tensor termination_inputs(const torch::Tensor& next_states) const;
};

}  // namespace ar
