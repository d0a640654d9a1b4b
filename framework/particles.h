#pragma once
/// \file
/// Uncertainty sources for the dynamics model f: what makes the K particles of a rollout
/// differ. The rollout asks an opaque source for K particles (`sample_particles`) and steps
/// them; it never sees masks or ensemble members. Two sources are built in, chosen by label
/// through `particle_dynamics_registry()`:
///
/// - `dropout` (the paper): one MC-dropout network f; particle k keeps dropout mask k for the
///   whole rollout (Algorithm 2, lines 2-4).
/// - `ensemble:e=E:ts=inf|1`: a bootstrap ensemble of E networks f_1..f_E. Member j trains on
///   its own bootstrap resample of the replay (each stored transition appears in member j's
///   resample c_j ~ Poisson(1) times, the online bootstrap); particles are split evenly over the
///   members in a random order drawn at rollout start and keep their member for the whole
///   rollout (ts=inf, PETS' TS-inf) or draw a new order at every step (ts=1, PETS' TS1).

#include "framework/labels.h"
#include "framework/replay.h"
#include "models/models.h"
#include "models/training.h"

#include <ATen/core/Generator.h>
#include <torch/types.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace ar {

class StateArchive;

/// One model step of K particles: particles [K, n, D], encoded actions [n, A] -> [K, n, D].
/// Whatever stays fixed over a rollout (masks, members) is captured inside; `gen` is the
/// rollout's generator (TS1 draws from it; the dropout source draws nothing).
using ParticleStep = std::function<torch::Tensor(const torch::Tensor&, const torch::Tensor&, at::Generator&)>;

/// Actions as stored in the replay -> model inputs [N, A] float (one-hot for discrete spaces).
using ActionEncoder = std::function<torch::Tensor(const torch::Tensor&)>;

/// An uncertainty source for f. Not copyable; the rollout callbacks refer to it.
class ParticleDynamics {
 public:
  virtual ~ParticleDynamics() = default;
  /// Canonical label ("dropout", "ensemble:e=5").
  virtual std::string label() const = 0;
  /// Deterministic prediction (no dropout; the members' mean for an ensemble):
  /// s [B, D], a [B, A] -> s' [B, D].
  virtual torch::Tensor predict(const torch::Tensor& states, const torch::Tensor& actions) const = 0;
  /// Mean and variance of s' over K samples: s [B, D], a [B, A] -> {[B, D], [B, D]}.
  virtual MeanVar predict_mc(const torch::Tensor& states, const torch::Tensor& actions, int64_t samples,
                             at::Generator& gen) const = 0;
  /// Draws what stays fixed for a rollout of K particles and returns the step function.
  virtual ParticleStep sample_particles(int64_t particles, at::Generator& gen) const = 0;
  /// Refits the input/target normalizers: states [N, D], actions [N, A] encoded, next [N, D].
  virtual void fit_normalization(const torch::Tensor& states, const torch::Tensor& actions,
                                 const torch::Tensor& next_states) = 0;
  /// One training step (L2 loss, one Adam step per network). `batch` is the agent's real
  /// minibatch and `actions` its encoded actions [N, A]; a source that resamples (the ensemble)
  /// draws its own rows from `replay` with `gen` and encodes them with `encode`.
  virtual void train(const TransitionBatch& batch, const torch::Tensor& actions, const ReplayBuffer& replay,
                     const ActionEncoder& encode, at::Generator& gen) = 0;
  /// The networks (one for dropout, E for an ensemble), for inspection and checkpoints.
  virtual std::vector<DynamicsModel> networks() const = 0;
  /// Checkpoint state: every network (its normalizers included) and its optimizer. Default:
  /// throws std::logic_error naming the source (a user's source must implement it to checkpoint).
  virtual void serialize(StateArchive& archive);
};

/// What a source needs to build its networks (the agent's f settings).
struct DynamicsContext {
  int64_t state_dim = 0;
  int64_t action_dim = 0;  ///< encoded width
  int64_t hidden = 8;
  int64_t hidden_layers = 2;
  double dropout = 0.05;
  double lr = 1e-3;
};

using ParticleDynamicsRegistry = Registry<ParticleDynamics, const DynamicsContext&, at::Generator&>;
/// The registry of uncertainty sources ("dropout", "ensemble" built in). Add your own with
/// `particle_dynamics_registry().add({...})`.
ParticleDynamicsRegistry& particle_dynamics_registry();
/// Builds the source `label` names; parameters drawn from `init_gen`. Throws
/// std::invalid_argument on a bad label.
std::unique_ptr<ParticleDynamics> make_particle_dynamics(const std::string& label, const DynamicsContext& context,
                                                         at::Generator& init_gen);
/// The canonical form of an uncertainty label (throws on a bad one).
std::string canonical_uncertainty(const std::string& label);

/// Networks behind f's uncertainty source `label`: E for "ensemble:e=E", 1 otherwise (a user's
/// own source counts as one). Throws std::invalid_argument on an unknown label.
int64_t dynamics_members(const std::string& label);

/// The ensembles' assignment of K samples to E members: sample k comes from member k mod E.
/// Returns out [K, rest...] with out[idx_j] = member(j, idx_j) for every member j < min(E, K),
/// idx_j = (j, j + E, j + 2E, ... < K) as int64 [c_j]; member(j, idx) returns [c_j, rest...].
torch::Tensor scatter_members(int64_t members, int64_t k, at::IntArrayRef rest,
                              const std::function<torch::Tensor(int64_t, const torch::Tensor&)>& member);

/// The paper's source: one MC-dropout f with a fixed mask per particle.
class DropoutDynamics final : public ParticleDynamics {
 public:
  DropoutDynamics(const DynamicsContext& context, at::Generator& init_gen);
  std::string label() const override { return "dropout"; }
  torch::Tensor predict(const torch::Tensor& states, const torch::Tensor& actions) const override;
  MeanVar predict_mc(const torch::Tensor& states, const torch::Tensor& actions, int64_t samples,
                     at::Generator& gen) const override;
  ParticleStep sample_particles(int64_t particles, at::Generator& gen) const override;
  void fit_normalization(const torch::Tensor& states, const torch::Tensor& actions,
                         const torch::Tensor& next_states) override;
  void train(const TransitionBatch& batch, const torch::Tensor& actions, const ReplayBuffer& replay,
             const ActionEncoder& encode, at::Generator& gen) override;
  std::vector<DynamicsModel> networks() const override { return {f_}; }
  void serialize(StateArchive& archive) override;
  const DynamicsModel& model() const { return f_; }

 private:
  DynamicsModel f_{nullptr};
  std::unique_ptr<Adam> opt_;
};

/// The step function of f with the given per-particle masks (particle k uses mask k).
ParticleStep masked_step(const DynamicsModel& f, DropoutMasks masks);
/// Particle steps of one bare MC-dropout f (masks drawn per rollout). For tests and agents that
/// hold a DynamicsModel of their own.
std::function<ParticleStep(int64_t, at::Generator&)> dropout_particles(const DynamicsModel& f);
/// Particle steps of f with the given masks every time (tests: the same networks in two runs).
std::function<ParticleStep(int64_t, at::Generator&)> fixed_mask_particles(const DynamicsModel& f, DropoutMasks masks);

/// A bootstrap ensemble of E deterministic-or-dropout networks (see the file comment).
class EnsembleDynamics final : public ParticleDynamics {
 public:
  /// members >= 2; `resample_every_step` is TS1 (false: TS-inf). `bootstrap_seed` keys the
  /// per-member Poisson counts. Members use `context.dropout` (the label's `dropout` key, 0 by
  /// default: their spread is then the members' disagreement alone).
  EnsembleDynamics(const DynamicsContext& context, int64_t members, bool resample_every_step, bool bootstrap,
                   at::Generator& init_gen);
  std::string label() const override;
  torch::Tensor predict(const torch::Tensor& states, const torch::Tensor& actions) const override;
  /// Sample k is member k mod E: mean and unbiased variance over the K predictions.
  MeanVar predict_mc(const torch::Tensor& states, const torch::Tensor& actions, int64_t samples,
                     at::Generator& gen) const override;
  ParticleStep sample_particles(int64_t particles, at::Generator& gen) const override;
  void fit_normalization(const torch::Tensor& states, const torch::Tensor& actions,
                         const torch::Tensor& next_states) override;
  void train(const TransitionBatch& batch, const torch::Tensor& actions, const ReplayBuffer& replay,
             const ActionEncoder& encode, at::Generator& gen) override;
  std::vector<DynamicsModel> networks() const override { return members_; }
  void serialize(StateArchive& archive) override;
  int64_t size() const { return static_cast<int64_t>(members_.size()); }
  /// How often transition number `insertion` (0 = the first ever stored) appears in member j's
  /// bootstrap resample: Poisson(1) truncated at kMaxCount, a pure function of (seed, j,
  /// insertion).
  int64_t bootstrap_count(int64_t member, int64_t insertion) const;
  static constexpr int64_t kMaxCount = 6;

 private:
  std::vector<DynamicsModel> members_;
  std::vector<std::unique_ptr<Adam>> opts_;
  bool ts1_, bootstrap_;
  uint64_t seed_;
};

// ---------------------------------------------------------------------------------------------
// Uncertainty sources for a state-value function V

/// An uncertainty source for V: what makes its K samples differ. Built in (by label through
/// `value_uncertainty_registry()`): `dropout` (the paper: one MC-dropout V, sample k = mask k)
/// and `ensemble:e=E` (E value networks; sample k is member k mod E; member j trains on its own
/// with-replacement resample of each minibatch, `boot=0`: on the minibatch itself).
class ValueUncertainty {
 public:
  virtual ~ValueUncertainty() = default;
  /// Canonical label ("dropout", "ensemble:e=5").
  virtual std::string label() const = 0;
  /// K samples: s [B, D] -> [K, B].
  virtual torch::Tensor samples(const torch::Tensor& states, int64_t k, at::Generator& gen) const = 0;
  /// One sample per slice: s [K, B, D] -> [K, B], slice k from sample k.
  virtual torch::Tensor paired_samples(const torch::Tensor& states, at::Generator& gen) const = 0;
  /// The mean prediction (dropout off; the members' mean): s [B, D] -> [B].
  virtual torch::Tensor predict(const torch::Tensor& states) const = 0;
  /// One Adam step per network toward targets [N] on states [N, D], the loss weighted by
  /// `weight` (> 0; TransitionBatch::weight); returns the mean unweighted loss.
  virtual double train(const torch::Tensor& states, const torch::Tensor& targets, at::Generator& gen, double weight) = 0;
  /// The networks (one for dropout, E for an ensemble).
  virtual std::vector<ValueModel> networks() const = 0;
  /// Checkpoint state: every network and its optimizer. Default: throws std::logic_error
  /// naming the source.
  virtual void serialize(StateArchive& archive);
};

using ValueUncertaintyRegistry = Registry<ValueUncertainty, const ValueModelOptions&, at::Generator&>;
/// The registry of V's uncertainty sources ("dropout", "ensemble" built in).
ValueUncertaintyRegistry& value_uncertainty_registry();
/// Builds the source `label` names for networks of `options` (lr included); parameters drawn
/// from `init_gen`. Throws std::invalid_argument on a bad label.
std::unique_ptr<ValueUncertainty> make_value_uncertainty(const std::string& label, const ValueModelOptions& options,
                                                         at::Generator& init_gen);
/// The canonical form of a value-uncertainty label (throws on a bad one).
std::string canonical_value_uncertainty(const std::string& label);

/// The settings a built-in value-source label names, for agents whose value or Q networks are
/// their own (Dyna-Q's Q, DDPG's critic): `dropout` is one network (members 1, dropout -1 =
/// the agent's own); `ensemble:e=E:boot=B:dropout=P` is E networks. Throws
/// std::invalid_argument for a bad label or a registered source other than these two.
struct ValueSourceSpec {
  std::string label = "dropout";  ///< canonical
  int64_t members = 1;
  bool bootstrap = false;
  double dropout = -1.0;
};
ValueSourceSpec value_source_spec(const std::string& label);

/// Networks behind V's uncertainty source `label`: E for "ensemble:e=E", 1 otherwise (a user's
/// own source counts as one). Throws std::invalid_argument on an unknown label.
int64_t value_members(const std::string& label);

/// The paper's V: one MC-dropout network.
class DropoutValue final : public ValueUncertainty {
 public:
  DropoutValue(const ValueModelOptions& options, at::Generator& init_gen);
  std::string label() const override { return "dropout"; }
  torch::Tensor samples(const torch::Tensor& states, int64_t k, at::Generator& gen) const override;
  torch::Tensor paired_samples(const torch::Tensor& states, at::Generator& gen) const override;
  torch::Tensor predict(const torch::Tensor& states) const override;
  double train(const torch::Tensor& states, const torch::Tensor& targets, at::Generator& gen, double weight) override;
  std::vector<ValueModel> networks() const override { return {v_}; }
  void serialize(StateArchive& archive) override;

 private:
  ValueModel v_{nullptr};
  std::unique_ptr<Adam> opt_;
};

/// E value networks (see ValueUncertainty).
class EnsembleValue final : public ValueUncertainty {
 public:
  /// members >= 2; each member's dropout is `options.dropout()` (the label's key, 0 by default).
  EnsembleValue(const ValueModelOptions& options, int64_t members, bool bootstrap, at::Generator& init_gen);
  std::string label() const override;
  /// Sample k is member k mod E (an MC-dropout sample of it when its dropout > 0).
  torch::Tensor samples(const torch::Tensor& states, int64_t k, at::Generator& gen) const override;
  torch::Tensor paired_samples(const torch::Tensor& states, at::Generator& gen) const override;
  torch::Tensor predict(const torch::Tensor& states) const override;
  double train(const torch::Tensor& states, const torch::Tensor& targets, at::Generator& gen, double weight) override;
  std::vector<ValueModel> networks() const override { return members_; }
  void serialize(StateArchive& archive) override;

 private:
  std::vector<ValueModel> members_;
  std::vector<std::unique_ptr<Adam>> opts_;
  bool bootstrap_;
};

}  // namespace ar
