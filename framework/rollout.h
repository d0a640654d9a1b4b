#pragma once
/// \file
/// The rollout component shared by every agent: the paper's Algorithm 2 (adaptive rollout with
/// MC-dropout particles) and its baselines (no rollout, fixed horizon H), as one batched
/// computation over B start states and K particles. It knows nothing of agents: an agent plugs
/// in its policy and its value-uncertainty function as callbacks. Horizon rules, normalizers
/// and uncertainty sources are open interfaces chosen by label (framework/horizon_rules.h,
/// framework/particles.h, docs/rollout-rules.md).

#include "envs/termination.h"
#include "framework/particles.h"
#include "models/mlp.h"
#include "models/models.h"

#include <ATen/core/Generator.h>
#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace ar {

class ReplayBuffer;
class StateArchive;

// ---------------------------------------------------------------------------------------------
// What the rollout calls

/// The models and callbacks one rollout uses. All callbacks run under NoGradGuard.
struct RolloutModels {
  /// Policy at the mean state: states [n, D] -> actions as the replay stores them
  /// ([n] int64 for discrete spaces, [n, A] float for continuous ones).
  std::function<torch::Tensor(const torch::Tensor&)> policy;
  /// Actions as returned by `policy` -> model inputs [n, A_enc] float (one-hot for discrete).
  std::function<torch::Tensor(const torch::Tensor&)> encode_action;
  /// Starts K particles: the uncertainty source draws what stays fixed for the rollout (dropout
  /// masks, ensemble members; Algorithm 2, lines 2-4) and returns the step function
  /// (particles [K, n, D], encoded actions [n, A_enc] -> next particles [K, n, D]).
  std::function<ParticleStep(int64_t particles, at::Generator& gen)> sample_particles;
  /// r(s, a, s'): states [n, D], encoded actions [n, A_enc], next states [n, D] -> rewards [n].
  std::function<torch::Tensor(const torch::Tensor&, const torch::Tensor&, const torch::Tensor&)> reward;
  /// Value uncertainty: states [n, D], K -> K value samples [K, n] (MC dropout).
  std::function<torch::Tensor(const torch::Tensor&, int64_t)> value_samples;
  /// Batched termination function of the env: [n, D] -> [n] bool.
  TerminationFn terminal;
  /// Optional. One value sample per particle, the value the agent's targets bootstrap from:
  /// particles [K, n, D] -> [K, n], sample k at slice k (MC dropout: mask k; an ensemble:
  /// member k mod E). Target-expanding rules (steve) read it. Unset: value_samples on each slice,
  /// keeping sample k (the same distribution, K times the work).
  std::function<torch::Tensor(const torch::Tensor&)> paired_value_samples;
  /// Optional. The value function's mean: states [n, D] -> [n] (dropout off, or the ensemble's
  /// mean). The value-space normalizer reads it. Unset: the mean of K value_samples.
  std::function<torch::Tensor(const torch::Tensor&)> value_mean;

  /// Throws std::invalid_argument naming the first callback that is missing.
  void validate() const;
};

/// Fills the model half of RolloutModels from an MC-dropout f and r: encode_action (one-hot when
/// `discrete_actions` > 0, identity for continuous actions), sample_particles (f with fixed
/// per-particle masks) and reward (deterministic r). The agent adds policy and value_samples;
/// the caller sets terminal. The models are shared, not copied.
RolloutModels model_callbacks(const DynamicsModel& f, const RewardModel& r, int64_t discrete_actions);
/// The same with any uncertainty source's particles (e.g. ParticleDynamics::sample_particles).
RolloutModels model_callbacks(std::function<ParticleStep(int64_t, at::Generator&)> sample_particles, const RewardModel& r,
                              int64_t discrete_actions);

// ---------------------------------------------------------------------------------------------
// Pluggable pieces: the variance normalizer and the horizon rule

/// Brings model and value variances to a common scale before the stop test (section 3.2).
class VarianceNormalizer {
 public:
  virtual ~VarianceNormalizer() = default;
  /// Short name for logs and file names ("none", "replay").
  virtual std::string name() const = 0;
  /// Model variance [n, D] -> normalized [n, D].
  virtual torch::Tensor model(const torch::Tensor& var) const = 0;
  /// Value variance [n] -> normalized [n].
  virtual torch::Tensor value(const torch::Tensor& var) const = 0;
  /// Whether the model's uncertainty is measured in return units: the rollout then hands rules
  /// (and model()) the variance over the K particles of V's mean at each particle, [n, 1],
  /// instead of f's per-dimension variance [n, D] (the value-space normalizer).
  virtual bool model_in_value_units() const { return false; }
  /// Whether on_env_step changes the divisors (a data-dependent normalizer): only such a
  /// normalizer can be frozen (the rule key `freeze`). Default: false.
  virtual bool refreshing() const { return false; }
  /// Checkpoint state: what the normalizer keeps across env steps (its divisors, counters).
  /// Default: nothing. A normalizer with such state must override it, or a run resumed from a
  /// checkpoint is not the uninterrupted run.
  virtual void serialize(StateArchive& archive) { (void)archive; }
  /// Called by the agent after every environment step (env_step counts from 1); a normalizer
  /// that depends on data refreshes itself here. `value_samples` is RolloutModels::value_samples.
  virtual void on_env_step(int64_t env_step, const ReplayBuffer& replay,
                           const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                           int64_t particles, at::Generator& gen) {
    (void)env_step, (void)replay, (void)value_samples, (void)particles, (void)gen;
  }
};

/// Raw variances: the paper's failing variant ("adaptive without normalization").
class NoNormalization final : public VarianceNormalizer {
 public:
  std::string name() const override { return "none"; }
  torch::Tensor model(const torch::Tensor& var) const override { return var; }
  torch::Tensor value(const torch::Tensor& var) const override { return var; }
};

/// The paper's scheme: model variance / per-dimension variance of the replay states; value
/// variance / variance of E[V(s)] over `sample_size` states drawn from replay. Both refreshed on
/// the first call and then every `every` environment steps. Until the first refresh both
/// divisors are 1. A small floor (1e-8) keeps a constant dimension from dividing by zero.
/// E[V(s)] is the mean of K samples with masks shared by the sampled states; `row_noise` draws
/// K independent masks per state instead (the PyTorch peer's divisor, "replay-rownoise"), which
/// adds the MC noise var_V(s) / K of each state's estimate to the divisor.
class ReplayNormalization final : public VarianceNormalizer {
 public:
  /// every >= 1, sample_size >= 2; else std::invalid_argument naming the field.
  ReplayNormalization(int64_t every, int64_t sample_size, bool row_noise = false);
  std::string name() const override { return row_noise_ ? "replay-rownoise" : "replay"; }
  bool refreshing() const override { return true; }
  torch::Tensor model(const torch::Tensor& var) const override;
  torch::Tensor value(const torch::Tensor& var) const override;
  void on_env_step(int64_t env_step, const ReplayBuffer& replay,
                   const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                   int64_t particles, at::Generator& gen) override;
  /// Sets the divisors directly: state variance [D], value variance (scalar). For tests and for
  /// callers with their own statistics.
  void set(const torch::Tensor& state_var, double value_var);
  const torch::Tensor& state_variance() const { return state_var_; }
  double value_variance() const { return value_var_; }
  int64_t refreshes() const { return refreshes_; }
  void serialize(StateArchive& archive) override;

 private:
  int64_t every_, sample_size_;
  bool row_noise_;
  torch::Tensor state_var_;  // undefined until the first refresh (acts as 1)
  double value_var_ = 1.0;
  int64_t refreshes_ = 0;
  int64_t last_refresh_step_ = 0;
};

/// The model's uncertainty in return units (VarianceNormalizer::model_in_value_units): no
/// divisors, the rollout compares Var_k[mean V(p_k)] over the K particles p_k with V's own
/// variance at the mean state. Reads RolloutModels::value_mean.
class ValueSpaceNormalization final : public VarianceNormalizer {
 public:
  std::string name() const override { return "value-space"; }
  torch::Tensor model(const torch::Tensor& var) const override { return var; }
  torch::Tensor value(const torch::Tensor& var) const override { return var; }
  bool model_in_value_units() const override { return true; }
};

/// What a horizon rule sees at one rollout step, for the n rows still active.
struct RolloutStepStats {
  /// Step index t, from 0 (the transition from s_t to s_{t+1}).
  int64_t step = 0;
  /// Variance of f over the K particles, [n, D] (under a value-space normalizer: the variance
  /// over the particles of V's mean, [n, 1]).
  torch::Tensor model_var;
  /// Variance of the K value samples at s_{t+1}, [n]; undefined when neither the rule nor
  /// record_errors needs it.
  torch::Tensor value_var;
  /// The start row (index into run()'s start_states) of each of the n active rows.
  const std::vector<int64_t>* rows = nullptr;
};

/// Decides how far each trajectory goes. Rules are built from labels by the registry in
/// framework/horizon_rules.h; a rule may keep state across steps of one rollout
/// (begin_rollout resets it) and across env steps (on_env_step).
class HorizonRule {
 public:
  virtual ~HorizonRule() = default;
  /// Short name ("none", "fixed5", "adaptive").
  virtual std::string name() const = 0;
  /// No trajectory is longer than this now (0: no rollout at all). May change in on_env_step.
  virtual int64_t max_horizon() const = 0;
  /// Whether should_stop reads `value_var` (the rollout then samples V at every step).
  virtual bool needs_value_variance() const { return false; }
  /// Whether the rule reads the normalizer: the rollout refreshes the normalizer only then (or
  /// when it records errors), and hands a rule that says false a normalizer that throws.
  virtual bool uses_normalizer() const { return false; }
  /// After every environment step (env_step counts from 1); schedules update here.
  virtual void on_env_step(int64_t env_step) { (void)env_step; }
  /// Checkpoint state: what the rule keeps across rollouts (a running threshold, a schedule's
  /// horizon). Default: nothing (state within one rollout is reset by begin_rollout). A rule
  /// with state across rollouts must override it, or a resumed run is not the uninterrupted one.
  virtual void serialize(StateArchive& archive) { (void)archive; }
  /// At the start of every rollout of `start_rows` rows (B, active or not).
  virtual void begin_rollout(int64_t start_rows, at::Generator& gen) { (void)start_rows, (void)gen; }
  /// Per active row: stop before keeping this step's transition? [n] bool. Random rules draw
  /// from `gen` (the rollout's generator).
  virtual torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm,
                                    at::Generator& gen) = 0;
  /// Per active row, among those that do not stop: is this step's transition stored? [n] bool,
  /// or undefined for "every row that does not stop" (the default). A row not stored but not
  /// stopped keeps rolling (M2AC's masking).
  virtual torch::Tensor keep_transitions(const RolloutStepStats& stats, const VarianceNormalizer& norm) {
    (void)stats, (void)norm;
    return {};
  }
  /// Per active row, subtracted from the model's reward of stored transitions: [n] float, or
  /// undefined for none (M2AC's alpha * u).
  virtual torch::Tensor reward_penalty(const RolloutStepStats& stats, const VarianceNormalizer& norm) {
    (void)stats, (void)norm;
    return {};
  }
  /// Whether the rule changes the learning target instead of adding simulated transitions
  /// (STEVE): the rollout then records RolloutResult::expansion and the agent's Dyna step trains
  /// on the real batch with expanded_targets(). Agents without a target hook reject such rules.
  virtual bool expands_targets() const { return false; }
};

// ---------------------------------------------------------------------------------------------
// Options, result, and the rollout itself

/// Options for Rollout.
/// Example: `Rollout r(RolloutOptions().strategy("adaptive:c=0.5").particles(10));`
struct RolloutOptions {
  /// The strategy label, `name[:key=value]...` (docs/rollout-rules.md): "none" (default, the
  /// paper's best on CartPole), "fixed5", "adaptive", "adaptive-unnorm", "mbpo:x1=3000:h1=5", ...
  std::string strategy_ = "none";
  /// Default cap of the rules that take `cap` (adaptive, random-stop, macura, infoprop).
  /// Default: 20 (paper, Figure 2).
  int64_t max_horizon_ = 20;
  /// Replay normalizer refresh period M in environment steps. Default: 100.
  int64_t normalize_every_ = 100;
  /// Replay states sampled for the value-variance normalizer. Default: 256.
  int64_t normalize_samples_ = 256;
  /// Decay of the running normalizer's moving statistics. Default: 0.99 (~100 env steps).
  double normalize_decay_ = 0.99;
  /// K: particles and value samples per step. Default: 10.
  int64_t particles_ = 10;
  /// Resample particles from N(mean, var) after each step (Algorithm 2, line 20). Default: true.
  /// false lets every particle continue on its own trajectory (for tests and ablations).
  bool resample_ = true;
  /// Record the model/value error estimates at every step even when the rule does not need the
  /// value variance (fixed H). Costs one K-sample V evaluation per step. Default: false.
  bool record_errors_ = false;
  /// How imagined states are tested for termination (agents build the test): "known" (default:
  /// the env's own function), "learned" (a classifier trained on the real transitions, the
  /// model-based option), "none" (never terminal: nothing in Algorithm 3 predicts termination).
  std::string termination_ = "known";
  /// The simulated update of the Dyna step (parse_sim_update): "full" (default: one update on the
  /// picked transitions however few, Algorithm 3 line 19), "min:n=N" (skip the update when fewer
  /// than N were picked), "weight" (the update's loss weighted by picked / N_rollout),
  /// "scale:x=F" (the loss weighted by the constant F in (0, 1]: the same updates, smaller).
  std::string sim_update_ = "full";
  /// The novelty diagnostic (UpdateInfo::novelty): the number of replay states the simulated
  /// transitions trained on are compared with (nearest_replay_distance); 0: off. Costs about
  /// (N_rollout + N) x this x D multiply-adds per learning step. In [0, 1000000]. Default: 0.
  int64_t novelty_reference_ = 0;

  RolloutOptions& strategy(std::string v) { strategy_ = std::move(v); return *this; }
  RolloutOptions& max_horizon(int64_t v) { max_horizon_ = v; return *this; }
  RolloutOptions& normalize_every(int64_t v) { normalize_every_ = v; return *this; }
  RolloutOptions& normalize_samples(int64_t v) { normalize_samples_ = v; return *this; }
  RolloutOptions& normalize_decay(double v) { normalize_decay_ = v; return *this; }
  RolloutOptions& particles(int64_t v) { particles_ = v; return *this; }
  RolloutOptions& resample(bool v) { resample_ = v; return *this; }
  RolloutOptions& record_errors(bool v) { record_errors_ = v; return *this; }
  RolloutOptions& termination(std::string v) { termination_ = std::move(v); return *this; }
  RolloutOptions& sim_update(std::string v) { sim_update_ = std::move(v); return *this; }
  RolloutOptions& novelty_reference(int64_t v) { novelty_reference_ = v; return *this; }
  /// Throws std::invalid_argument naming the field (or the label's key) and its value.
  void validate() const;
  /// The canonical strategy label used in file names and tables ("none", "fixed3", "adaptive",
  /// "adaptive-unnorm", "adaptive:c=0.5", ...).
  std::string label() const;
};

/// The parsed RolloutOptions::sim_update_.
struct SimUpdate {
  enum class Mode { kFull, kMin, kWeight, kScale };
  Mode mode = Mode::kFull;
  /// kMin: the fewest picked transitions that still get an update.
  int64_t min_count = 0;
  /// kScale: the constant weight of every simulated update's loss.
  double scale = 1.0;
  /// The canonical label ("full", "min:n=8", "weight", "scale:x=0.25").
  std::string label = "full";
  /// The weight of an update on `picked` of `n_rollout` simulated transitions: picked / n_rollout
  /// (kWeight), the scale (kScale), else 1.
  double weight(int64_t picked, int64_t n_rollout) const;
};
/// Parses "full", "min:n=N" (N in [1, 2^20]), "weight" or "scale:x=F" (F in (0, 1]). Throws
/// std::invalid_argument naming the label and what was expected.
SimUpdate parse_sim_update(const std::string& label);
/// The canonical RolloutOptions::termination_ ("known", "learned", "none"). Throws
/// std::invalid_argument naming the value and the accepted ones.
std::string canonical_termination(const std::string& mode);

/// Options whose strategy is `label` (other fields default), validated. Throws
/// std::invalid_argument naming the label and what was expected.
RolloutOptions rollout_options_from_label(const std::string& label);

/// What a target-expanding rule (STEVE) records along the rollout, per start row b and
/// candidate i = 0..depth[b]: candidate i bootstraps from the particles after i model steps
/// (i = 0: the start state itself). T = steps run.
struct ValueExpansion {
  /// [T, B] the model reward of step t along the mean path (0 where the row did not run).
  torch::Tensor rewards;
  /// [T + 1, B] mean over the K particles p_k of (1 - terminal(p_k)) v_k(p_k), v_k the k-th
  /// paired value sample (RolloutModels::paired_value_samples); NaN where not reached.
  torch::Tensor value_mean;
  /// [T + 1, B] the (unbiased) variance over the K particles of the same.
  torch::Tensor value_var;
  /// [B] int64: model steps taken from each start row (0 for inactive rows).
  torch::Tensor depth;
  bool defined() const { return depth.defined(); }
};

/// STEVE's target (Buckman et al. 2018) for each real transition (r, s') whose s' started the
/// rollout: candidates T_i = r + gamma (sum_{j<i} gamma^j r_j + gamma^i m_i) for i = 0..depth,
/// with variance gamma^(2 (i + 1)) v_i, mixed with weights 1 / max(variance, 1e-8). Rows whose
/// real transition is terminal get r. rewards [B], terminal [B] bool -> targets [B].
torch::Tensor expanded_targets(const torch::Tensor& rewards, const torch::Tensor& terminal,
                               const ValueExpansion& expansion, double gamma);

/// Simulated transitions and the per-start-state record of one rollout. M = transitions kept,
/// B = start states, T = steps run (<= max horizon).
struct RolloutResult {
  torch::Tensor states;       ///< [M, D] s_t (mean state)
  torch::Tensor actions;      ///< [M] int64 or [M, A] float, as the policy returned them
  torch::Tensor rewards;      ///< [M] r(s_t, a_t, s_{t+1})
  torch::Tensor next_states;  ///< [M, D] s_{t+1} = mean of the K particles
  torch::Tensor terminal;     ///< [M] bool: s_{t+1} is a predicted terminal state
  torch::Tensor start_index;  ///< [M] int64: the start state (row of the input) it came from
  torch::Tensor step;         ///< [M] int64: t
  /// [B] int64: transitions kept per start state (0 for a start state that was inactive).
  torch::Tensor horizon;
  /// [T, B] normalized model error max_d(norm(var_f)) at step t; NaN where not evaluated.
  torch::Tensor model_error;
  /// [T, B] normalized value error norm(var_V(s_{t+1})); NaN where not evaluated.
  torch::Tensor value_error;
  /// Recorded when the rule expands targets (HorizonRule::expands_targets), else undefined.
  ValueExpansion expansion;
  int64_t size() const { return states.defined() ? states.size(0) : 0; }
};

/// What Rollout::run shows an observer at one step t, for the n rows still active. The tensors
/// are the rollout's own (read them, do not modify them).
struct RolloutStepView {
  int64_t step = 0;         ///< t, from 0
  torch::Tensor rows;       ///< [n] int64: the start row of each active row
  torch::Tensor states;     ///< [n, D] s_t, the mean state the policy acted on
  torch::Tensor actions;    ///< [n] int64 or [n, A] float: a_t as the policy returned it
  torch::Tensor particles;  ///< [K, n, D] the K particles after the step (before resampling)
  torch::Tensor mean;       ///< [n, D] their mean s_{t+1}
  torch::Tensor var;        ///< [n, D] their unbiased variance (f's, whatever the normalizer)
  torch::Tensor value_var;  ///< [n] variance of the K value samples at s_{t+1}, or undefined
  torch::Tensor stop;       ///< [n] bool: the rule stopped the row before keeping this step
  torch::Tensor terminal;   ///< [n] bool: s_{t+1} is a predicted terminal state
};
/// Called by Rollout::run after every step's stop test (analyses such as framework/calibration.h).
using RolloutObserver = std::function<void(const RolloutStepView&)>;

/// The rollout component: a horizon rule, a variance normalizer and options. One per agent.
class Rollout {
 public:
  /// Builds the rule and normalizer the options' strategy label names (from the registries of
  /// framework/horizon_rules.h). Throws on invalid options.
  explicit Rollout(RolloutOptions options);
  /// Plug in any rule and normalizer objects; the options' strategy label is then only a name.
  Rollout(RolloutOptions options, std::unique_ptr<HorizonRule> rule, std::unique_ptr<VarianceNormalizer> norm);

  /// Algorithm 2 for B start states at once. start_states [B, D]; `active` [B] bool (rows that
  /// roll out; e.g. false where the real transition was terminal) or undefined for all rows.
  /// Masks: one per particle, shared by the B start states (see docs/architecture.md).
  /// Particle noise is drawn for all B rows at every step, so a row's trajectory does not
  /// depend on when the other rows stop. Runs under NoGradGuard. Not const: rules may keep
  /// state (running thresholds, accumulated budgets). `observer`, when set, sees every step
  /// (RolloutStepView); it draws nothing and changes nothing.
  RolloutResult run(const torch::Tensor& start_states, const torch::Tensor& active, const RolloutModels& models,
                    at::Generator& gen, const RolloutObserver& observer = {});

  /// The agent calls it after each env step: the rule's on_env_step, and the normalizer's
  /// refresh when the rule reads the normalizer or errors are recorded.
  void on_env_step(int64_t env_step, const ReplayBuffer& replay, const RolloutModels& models, at::Generator& gen);
  /// The label of this rollout (options().label(), or the plugged rule's name).
  std::string label() const { return label_; }

  const RolloutOptions& options() const { return options_; }
  /// options().sim_update_, parsed once at construction.
  const SimUpdate& sim_update() const { return sim_update_; }
  const HorizonRule& rule() const { return *rule_; }
  HorizonRule& rule() { return *rule_; }
  const VarianceNormalizer& normalizer() const { return *norm_; }
  VarianceNormalizer& normalizer() { return *norm_; }
  /// Checkpoint state: the rule's and the normalizer's (keys "rule.", "normalizer.").
  void serialize(StateArchive& archive);

 private:
  // Whether the rule reads the normalizer (declared, or implied by needing the value variance).
  bool rule_reads_normalizer() const { return rule_->uses_normalizer() || rule_->needs_value_variance(); }
  // What the rule is handed: norm_, or (when it declares no reads) a normalizer that throws.
  const VarianceNormalizer& rule_normalizer() const { return rule_reads_normalizer() ? *norm_ : *unrefreshed_; }

  RolloutOptions options_;
  std::unique_ptr<HorizonRule> rule_;
  std::unique_ptr<VarianceNormalizer> norm_;
  std::unique_ptr<VarianceNormalizer> unrefreshed_;  // built once, with the rule's name
  std::string label_;
  SimUpdate sim_update_;
};

}  // namespace ar
