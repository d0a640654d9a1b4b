#pragma once
/// \file
/// The built-in horizon rules and normalizers, and the registries that make them selectable by
/// label (`docs/rollout-rules.md` gives each rule's formula, source and parameters):
///
///   none, fixed:h=H (alias fixedH), adaptive:c=..:cap=.. (alias adaptive-unnorm = adaptive:norm=none),
///   random-stop:p=..|mean=..:cap=.., mbpo:x0=..:x1=..:h0=..:h1=.., macura:xi=..:zeta=..:cap=..,
///   m2ac:h=..:alpha=.., infoprop:budget=..:cap=.., steve:h=..
///
/// Every rule label also takes `norm=<normalizer>` (none, replay, replay-rownoise, running,
/// value-space) and, where the rule
/// scores uncertainty, `score=max|sum` over the normalized per-dimension model variance.

#include "framework/labels.h"
#include "framework/rollout.h"

#include <memory>
#include <string>
#include <vector>

namespace ar {

/// What a rule factory gets besides its label's parameters.
struct RuleContext {
  int64_t particles = 10;   ///< K
  int64_t max_horizon = 20; ///< RolloutOptions::max_horizon_, the default cap
};

using HorizonRuleRegistry = Registry<HorizonRule, const RuleContext&>;
using NormalizerRegistry = Registry<VarianceNormalizer, const RolloutOptions&>;

/// Rules by name. A user's rule: `horizon_rule_registry().add({"name", "summary", {keys},
/// factory})` from its own translation unit (see docs/rollout-rules.md); `add_rule_keys`
/// appends the keys every rule takes (norm).
HorizonRuleRegistry& horizon_rule_registry();
/// Normalizers by name ("none", "replay", "replay-rownoise", "running", "value-space").
NormalizerRegistry& normalizer_registry();
/// `keys` plus the keys the Rollout reads from every rule label (`norm`, `freeze`).
std::vector<ParamSpec> add_rule_keys(std::vector<ParamSpec> keys, const std::string& default_norm = "replay");

/// The `cap` key of a rule label (an integer in [1, 10^6]) or, when not given, the context's
/// default cap (--max-horizon).
int64_t rule_cap(const Params& params, const RuleContext& context);
/// Rewrites today's aliases (fixed<H>, adaptive-unnorm) into label form; other text unchanged.
std::string expand_strategy_alias(const std::string& label);
/// The canonical label of a strategy: aliases expanded, keys in declared order, then the
/// aliases restored where they apply ("fixed:h=5" -> "fixed5", "adaptive:norm=none" ->
/// "adaptive-unnorm"), so folders of earlier runs keep their names. Throws
/// std::invalid_argument on an unknown name, key or value.
std::string canonical_strategy(const std::string& label, const RuleContext& context = RuleContext());
/// The rule and normalizer a label names.
std::unique_ptr<HorizonRule> make_rule(const std::string& label, const RuleContext& context);
std::unique_ptr<VarianceNormalizer> make_normalizer(const std::string& strategy_label, const RolloutOptions& options);
/// The registered rules and normalizers with their keys and defaults (for --list-rules).
std::string describe_rules();

/// An uncertainty score per row from the normalized model variance [n, D] -> [n] (float):
/// "max" (the paper's test looks at the largest dimension) or "sum" (trace).
torch::Tensor uncertainty_score(const torch::Tensor& normalized_model_var, const std::string& kind);

// ---------------------------------------------------------------------------------------------
// The built-in rules (constructible directly; the registry builds them from labels).

/// Exactly H steps (fewer if a predicted terminal comes first). H = 0: no rollout.
class FixedHorizon final : public HorizonRule {
 public:
  explicit FixedHorizon(int64_t h);
  std::string name() const override { return h_ == 0 ? "none" : "fixed" + std::to_string(h_); }
  int64_t max_horizon() const override { return h_; }
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;

 private:
  int64_t h_;
};

/// The paper's test (Algorithm 2, line 15) with a threshold c: stop when any
/// norm(var_f)_d > c * norm(var_V), capped at `cap` steps. c = 1 is the paper.
class AdaptiveHorizon final : public HorizonRule {
 public:
  explicit AdaptiveHorizon(int64_t cap, double c = 1.0);
  std::string name() const override { return "adaptive"; }
  int64_t max_horizon() const override { return cap_; }
  bool needs_value_variance() const override { return true; }
  bool uses_normalizer() const override { return true; }
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;

 private:
  int64_t cap_;
  double c_;
};

/// Stops each row with probability p at every step (its transition not kept), capped: the
/// control with the same horizon distribution shape and no uncertainty. Expected horizon
/// (1 - p) (1 - (1 - p)^cap) / p.
class RandomStop final : public HorizonRule {
 public:
  RandomStop(double p, int64_t cap);
  std::string name() const override { return "random-stop"; }
  int64_t max_horizon() const override { return cap_; }
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;
  /// The expected number of kept steps for stop probability p and cap.
  static double expected_horizon(double p, int64_t cap);
  /// The p whose expected horizon is `mean` (0 < mean < cap), by bisection.
  static double p_for_mean(double mean, int64_t cap);
  double p() const { return p_; }

 private:
  double p_;
  int64_t cap_;
};

/// MBPO's schedule (Janner et al. 2019): H(x) = floor(h0 + clip((x - x0) / (x1 - x0), 0, 1) (h1 - h0))
/// over env steps x, refreshed by on_env_step.
class MbpoSchedule final : public HorizonRule {
 public:
  MbpoSchedule(int64_t x0, int64_t x1, int64_t h0, int64_t h1);
  std::string name() const override { return "mbpo"; }
  int64_t max_horizon() const override { return h_; }
  void on_env_step(int64_t env_step) override;
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;
  static int64_t horizon_at(int64_t x, int64_t x0, int64_t x1, int64_t h0, int64_t h1);
  void serialize(StateArchive& archive) override;

 private:
  int64_t x0_, x1_, h0_, h1_, h_;
};

/// MACURA-style (Frauenknecht et al. 2024): a row stops at its first step whose uncertainty
/// score u exceeds xi * kappa, kappa being the running mean over rollouts of the zeta-percentile
/// of the step-0 scores (the transition that fires is not kept).
class MacuraRule final : public HorizonRule {
 public:
  MacuraRule(double xi, double zeta, int64_t cap, std::string score);
  std::string name() const override { return "macura"; }
  int64_t max_horizon() const override { return cap_; }
  bool uses_normalizer() const override { return true; }
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;
  double kappa() const { return kappa_; }
  int64_t rollouts() const { return rollouts_; }
  void serialize(StateArchive& archive) override;

 private:
  double xi_, zeta_;
  int64_t cap_;
  std::string score_;
  double kappa_ = 0.0;
  int64_t rollouts_ = 0;
};

/// M2AC (Pan et al. 2020), as the MACURA repository implements it: H-step rollouts; at step h
/// only the int(w_h B) least uncertain of the B start rows' transitions are kept, w_h =
/// (H - h) / (2 (H + 1)) (0.5 when H = 1); the others are not stored but keep rolling
/// (`stop=1`: they stop, as the tianshou port's stop_uncertain). Kept rewards are penalized by
/// alpha * u.
class M2acRule final : public HorizonRule {
 public:
  M2acRule(int64_t h, double alpha, std::string score, bool stop_masked);
  std::string name() const override { return "m2ac"; }
  int64_t max_horizon() const override { return h_; }
  bool uses_normalizer() const override { return true; }
  void begin_rollout(int64_t start_rows, at::Generator& gen) override;
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;
  torch::Tensor keep_transitions(const RolloutStepStats& stats, const VarianceNormalizer& norm) override;
  torch::Tensor reward_penalty(const RolloutStepStats& stats, const VarianceNormalizer& norm) override;
  /// Transitions kept at step `step` out of `start` rows: int(w_step * start).
  static int64_t kept_rows(int64_t h, int64_t step, int64_t start);

 private:
  torch::Tensor lowest(const RolloutStepStats& stats, const VarianceNormalizer& norm);
  int64_t h_;
  double alpha_;
  std::string score_;
  bool stop_masked_;
  int64_t start_ = 0;  // B of the current rollout
  torch::Tensor keep_;  // this step's keep mask, computed once for should_stop and keep_transitions
  int64_t keep_step_ = -1;
};

/// Infoprop-style budget: a row stops at the first step where the uncertainty accumulated
/// along its trajectory, sum_{t' <= t} u_t', exceeds `budget`.
class UncertaintyBudget final : public HorizonRule {
 public:
  UncertaintyBudget(double budget, int64_t cap, std::string score);
  std::string name() const override { return "infoprop"; }
  int64_t max_horizon() const override { return cap_; }
  bool uses_normalizer() const override { return true; }
  void begin_rollout(int64_t start_rows, at::Generator& gen) override;
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;

 private:
  double budget_;
  int64_t cap_;
  std::string score_;
  std::vector<double> spent_;  // per start row
};

/// STEVE (Buckman et al. 2018): no early stop and no simulated transitions; every row rolls h
/// steps (fewer at a predicted terminal) and the agent trains on the real batch with the
/// inverse-variance-weighted mix of the 0..h-step targets (expanded_targets in
/// framework/rollout.h). Needs an agent with a target hook (V-learning, Dyna-Q, DDPG).
class SteveRule final : public HorizonRule {
 public:
  explicit SteveRule(int64_t h);
  std::string name() const override { return "steve"; }
  int64_t max_horizon() const override { return h_; }
  bool expands_targets() const override { return true; }
  torch::Tensor should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator& gen) override;
  torch::Tensor keep_transitions(const RolloutStepStats& stats, const VarianceNormalizer& norm) override;

 private:
  int64_t h_;
};

/// Exponential moving statistics of the states and values the agent meets: after each env
/// step, the newest stored state s updates an EMA of mean and variance per dimension, and
/// E[V(s)] (K samples) one of the value; divisors are those variances (1 until two steps).
class RunningNormalization final : public VarianceNormalizer {
 public:
  /// decay in (0, 1).
  explicit RunningNormalization(double decay);
  std::string name() const override { return "running"; }
  bool refreshing() const override { return true; }
  torch::Tensor model(const torch::Tensor& var) const override;
  torch::Tensor value(const torch::Tensor& var) const override;
  void on_env_step(int64_t env_step, const ReplayBuffer& replay,
                   const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                   int64_t particles, at::Generator& gen) override;
  const torch::Tensor& state_variance() const { return state_var_; }
  double value_variance() const { return value_var_; }
  void serialize(StateArchive& archive) override;

 private:
  double decay_;
  int64_t seen_ = 0;
  torch::Tensor state_mean_, state_var_;  // [D] double
  double value_mean_ = 0.0, value_var_ = 1.0;
};

/// A refreshing normalizer frozen after env step `after`: refreshes pass through while
/// env_step <= after, then its divisors stay as they were (the rule key `freeze`; issue 15 part
/// 4b's test of whether the divisor's movement drives the horizon). Checkpoints are the inner
/// normalizer's. Throws std::invalid_argument when `inner` is null, does not refresh
/// (VarianceNormalizer::refreshing), or after < 1; on_env_step throws it when the first call
/// comes after `after` (the freeze would precede every refresh and keep the divisors at 1).
class FrozenNormalization final : public VarianceNormalizer {
 public:
  FrozenNormalization(std::unique_ptr<VarianceNormalizer> inner, int64_t after);
  std::string name() const override { return inner_->name(); }
  torch::Tensor model(const torch::Tensor& var) const override { return inner_->model(var); }
  torch::Tensor value(const torch::Tensor& var) const override { return inner_->value(var); }
  bool model_in_value_units() const override { return inner_->model_in_value_units(); }
  bool refreshing() const override { return true; }
  /// The inner normalizer's state and the count of refreshes passed through.
  void serialize(StateArchive& archive) override;
  void on_env_step(int64_t env_step, const ReplayBuffer& replay,
                   const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                   int64_t particles, at::Generator& gen) override;
  /// The last env step whose refresh passes through.
  int64_t after() const { return after_; }
  const VarianceNormalizer& inner() const { return *inner_; }

 private:
  std::unique_ptr<VarianceNormalizer> inner_;
  int64_t after_;
  int64_t passed_ = 0;  // on_env_step calls passed through to inner_
};

}  // namespace ar
