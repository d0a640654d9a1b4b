#include "framework/horizon_rules.h"

#include "framework/replay.h"
#include "framework/seeding.h"
#include "models/state.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

constexpr double kFloor = 1e-8;

template <typename T>
[[noreturn]] void fail(const char* owner, const char* field, const T& value, const char* expected) {
  std::ostringstream os;
  os << owner << ": " << field << " = " << value << " is invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

torch::Tensor no_stop(const RolloutStepStats& stats) { return torch::zeros({stats.model_var.size(0)}, torch::kBool); }

// Scores as doubles on the host: the rules below rank and accumulate a few hundred values.
std::vector<double> host_scores(const RolloutStepStats& stats, const VarianceNormalizer& norm, const std::string& kind) {
  const torch::Tensor u = uncertainty_score(norm.model(stats.model_var), kind).to(torch::kDouble).contiguous();
  return std::vector<double>(u.data_ptr<double>(), u.data_ptr<double>() + u.numel());
}

torch::Tensor bool_tensor(const std::vector<bool>& v) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(v.size())}, torch::kBool);
  bool* p = t.data_ptr<bool>();
  for (size_t i = 0; i < v.size(); ++i) p[i] = v[i];
  return t;
}

const std::vector<std::string> kScores = {"max", "sum"};

}  // namespace

torch::Tensor uncertainty_score(const torch::Tensor& v, const std::string& kind) {
  if (kind == "max") return v.amax(1);
  if (kind == "sum") return v.sum(1);
  throw std::invalid_argument("uncertainty score '" + kind + "' is invalid; expected max or sum");
}

// ---------------------------------------------------------------------------------------------

FixedHorizon::FixedHorizon(int64_t h) : h_(h) {
  if (h < 0) fail("FixedHorizon", "h", h, ">= 0");
}

torch::Tensor FixedHorizon::should_stop(const RolloutStepStats& stats, const VarianceNormalizer&, at::Generator&) {
  return no_stop(stats);
}

AdaptiveHorizon::AdaptiveHorizon(int64_t cap, double c) : cap_(cap), c_(c) {
  if (cap < 1) fail("AdaptiveHorizon", "max_horizon", cap, ">= 1");
  if (!(c > 0) || !std::isfinite(c)) fail("AdaptiveHorizon", "c", c, "a finite value > 0");
}

torch::Tensor AdaptiveHorizon::should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator&) {
  if (!stats.value_var.defined()) {
    throw std::logic_error("AdaptiveHorizon::should_stop: the value variance was not computed");
  }
  torch::Tensor v = norm.value(stats.value_var);
  // c = 1 skips the product so the paper's rule is bit for bit what it was before c existed.
  if (c_ != 1.0) v = v * c_;
  return norm.model(stats.model_var).gt(v.unsqueeze(1)).any(1);
}

RandomStop::RandomStop(double p, int64_t cap) : p_(p), cap_(cap) {
  if (!(p >= 0 && p < 1)) fail("RandomStop", "p", p, "a value in [0, 1)");
  if (cap < 1) fail("RandomStop", "cap", cap, ">= 1");
}

double RandomStop::expected_horizon(double p, int64_t cap) {
  if (p == 0) return static_cast<double>(cap);
  return (1 - p) * (1 - std::pow(1 - p, static_cast<double>(cap))) / p;
}

double RandomStop::p_for_mean(double mean, int64_t cap) {
  if (!(mean > 0 && mean < static_cast<double>(cap))) {
    std::ostringstream os;
    os << "random-stop: mean = " << mean << " is invalid; expected 0 < mean < cap (" << cap << ")";
    throw std::invalid_argument(os.str());
  }
  // expected_horizon falls monotonically from cap (p = 0) to 0 (p -> 1).
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (expected_horizon(mid, cap) > mean ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

torch::Tensor RandomStop::should_stop(const RolloutStepStats& stats, const VarianceNormalizer&, at::Generator& gen) {
  const int64_t n = stats.model_var.size(0);
  std::vector<bool> stop(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) stop[static_cast<size_t>(i)] = uniform01(gen) < p_;
  return bool_tensor(stop);
}

MbpoSchedule::MbpoSchedule(int64_t x0, int64_t x1, int64_t h0, int64_t h1) : x0_(x0), x1_(x1), h0_(h0), h1_(h1), h_(h0) {
  if (x0 < 0) fail("mbpo", "x0", x0, ">= 0");
  if (x1 <= x0) fail("mbpo", "x1", x1, "> x0");
  if (h0 < 0) fail("mbpo", "h0", h0, ">= 0");
  if (h1 < 0) fail("mbpo", "h1", h1, ">= 0");
}

int64_t MbpoSchedule::horizon_at(int64_t x, int64_t x0, int64_t x1, int64_t h0, int64_t h1) {
  const double dx = std::min(1.0, std::max(0.0, static_cast<double>(x - x0) / static_cast<double>(x1 - x0)));
  return static_cast<int64_t>(std::floor(static_cast<double>(h0) + dx * static_cast<double>(h1 - h0)));
}

void MbpoSchedule::on_env_step(int64_t env_step) { h_ = horizon_at(env_step, x0_, x1_, h0_, h1_); }

void MbpoSchedule::serialize(StateArchive& archive) { archive.value("h", h_); }

torch::Tensor MbpoSchedule::should_stop(const RolloutStepStats& stats, const VarianceNormalizer&, at::Generator&) {
  // The rollout runs max_horizon() = H(x) steps; no row stops earlier.
  return no_stop(stats);
}

MacuraRule::MacuraRule(double xi, double zeta, int64_t cap, std::string score)
    : xi_(xi), zeta_(zeta), cap_(cap), score_(std::move(score)) {
  if (!(xi > 0)) fail("macura", "xi", xi, "> 0");
  if (!(zeta >= 0 && zeta <= 100)) fail("macura", "zeta", zeta, "a percentile in [0, 100]");
  if (cap < 1) fail("macura", "cap", cap, ">= 1");
}

torch::Tensor MacuraRule::should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator&) {
  const std::vector<double> u = host_scores(stats, norm, score_);
  if (stats.step == 0 && !u.empty()) {
    // Linear-interpolated percentile (numpy's default) of this rollout's step-0 scores, then a
    // running mean over rollouts.
    std::vector<double> sorted = u;
    std::sort(sorted.begin(), sorted.end());
    const double pos = zeta_ / 100.0 * static_cast<double>(sorted.size() - 1);
    const auto lo = static_cast<size_t>(std::floor(pos));
    const size_t hi = std::min(lo + 1, sorted.size() - 1);
    const double q = sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
    ++rollouts_;
    kappa_ += (q - kappa_) / static_cast<double>(rollouts_);
  }
  const double threshold = xi_ * kappa_;
  std::vector<bool> stop(u.size());
  for (size_t i = 0; i < u.size(); ++i) stop[i] = u[i] > threshold;
  return bool_tensor(stop);
}

M2acRule::M2acRule(int64_t h, double alpha, std::string score, bool stop_masked)
    : h_(h), alpha_(alpha), score_(std::move(score)), stop_masked_(stop_masked) {
  if (h < 1) fail("m2ac", "h", h, ">= 1");
  if (!(alpha >= 0) || !std::isfinite(alpha)) fail("m2ac", "alpha", alpha, "a finite value >= 0");
}

int64_t M2acRule::kept_rows(int64_t h, int64_t step, int64_t start) {
  const double w = h == 1 ? 0.5 : static_cast<double>(h - step) / (2.0 * static_cast<double>(h + 1));
  // The small epsilon keeps products such as 0.5 * 12 = 6 from flooring to 5 by rounding.
  return static_cast<int64_t>(std::floor(w * static_cast<double>(start) + 1e-9));
}

void M2acRule::begin_rollout(int64_t start_rows, at::Generator&) {
  start_ = start_rows;
  keep_step_ = -1;
}

torch::Tensor M2acRule::lowest(const RolloutStepStats& stats, const VarianceNormalizer& norm) {
  if (keep_step_ == stats.step) return keep_;
  const std::vector<double> u = host_scores(stats, norm, score_);
  const auto n = static_cast<int64_t>(u.size());
  // B is the rows that started rolling out (start rows whose real transition was terminal never do).
  if (stats.step == 0) start_ = n;
  const int64_t keep = std::min(n, kept_rows(h_, stats.step, start_));
  // The `keep` rows with the lowest uncertainty are stored; ties broken by row order.
  std::vector<int64_t> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int64_t a, int64_t b) { return u[static_cast<size_t>(a)] < u[static_cast<size_t>(b)]; });
  std::vector<bool> k(static_cast<size_t>(n), false);
  for (int64_t i = 0; i < keep; ++i) k[static_cast<size_t>(order[static_cast<size_t>(i)])] = true;
  keep_ = bool_tensor(k);
  keep_step_ = stats.step;
  return keep_;
}

torch::Tensor M2acRule::should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator&) {
  if (!stop_masked_) return no_stop(stats);
  return lowest(stats, norm).logical_not();
}

torch::Tensor M2acRule::keep_transitions(const RolloutStepStats& stats, const VarianceNormalizer& norm) {
  return lowest(stats, norm);
}

torch::Tensor M2acRule::reward_penalty(const RolloutStepStats& stats, const VarianceNormalizer& norm) {
  if (alpha_ == 0) return {};
  return (alpha_ * uncertainty_score(norm.model(stats.model_var), score_)).to(torch::kFloat32);
}

UncertaintyBudget::UncertaintyBudget(double budget, int64_t cap, std::string score)
    : budget_(budget), cap_(cap), score_(std::move(score)) {
  if (!(budget > 0) || !std::isfinite(budget)) fail("infoprop", "budget", budget, "a finite value > 0");
  if (cap < 1) fail("infoprop", "cap", cap, ">= 1");
}

void UncertaintyBudget::begin_rollout(int64_t start_rows, at::Generator&) {
  spent_.assign(static_cast<size_t>(start_rows), 0.0);
}

torch::Tensor UncertaintyBudget::should_stop(const RolloutStepStats& stats, const VarianceNormalizer& norm, at::Generator&) {
  const std::vector<double> u = host_scores(stats, norm, score_);
  std::vector<bool> stop(u.size());
  for (size_t i = 0; i < u.size(); ++i) {
    double& spent = spent_.at(static_cast<size_t>((*stats.rows)[i]));
    spent += u[i];
    stop[i] = spent > budget_;
  }
  return bool_tensor(stop);
}

// ---------------------------------------------------------------------------------------------

RunningNormalization::RunningNormalization(double decay) : decay_(decay) {
  if (!(decay > 0 && decay < 1)) fail("RunningNormalization", "decay", decay, "a value in (0, 1)");
}

void MacuraRule::serialize(StateArchive& archive) {
  archive.value("kappa", kappa_);
  archive.value("rollouts", rollouts_);
}

void RunningNormalization::serialize(StateArchive& archive) {
  archive.value("seen", seen_);
  archive.replace("state_mean", state_mean_);
  archive.replace("state_var", state_var_);
  archive.value("value_mean", value_mean_);
  archive.value("value_var", value_var_);
}

torch::Tensor RunningNormalization::model(const torch::Tensor& var) const {
  return state_var_.defined() ? var / state_var_.to(torch::kFloat32).clamp_min(kFloor) : var;
}

torch::Tensor RunningNormalization::value(const torch::Tensor& var) const { return var / std::max(value_var_, kFloor); }

void RunningNormalization::on_env_step(int64_t, const ReplayBuffer& replay,
                                       const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                                       int64_t particles, at::Generator&) {
  if (replay.size() == 0) return;
  torch::NoGradGuard no_grad;
  const int64_t newest = (replay.next_slot() + replay.capacity() - 1) % replay.capacity();
  const torch::Tensor s = replay.states().narrow(0, newest, 1);  // [1, D]
  const torch::Tensor x = s[0].to(torch::kDouble);
  const double v = value_samples(s, particles).mean().item<double>();
  ++seen_;
  if (seen_ == 1) {
    state_mean_ = x.clone();
    state_var_ = torch::zeros_like(x);
    value_mean_ = v;
    return;
  }
  // West's exponentially weighted mean and variance.
  const double a = 1 - decay_;
  const torch::Tensor dx = x - state_mean_;
  state_mean_ = state_mean_ + a * dx;
  state_var_ = decay_ * (state_var_ + a * dx * dx);
  const double dv = v - value_mean_;
  value_mean_ += a * dv;
  value_var_ = seen_ == 2 ? decay_ * a * dv * dv : decay_ * (value_var_ + a * dv * dv);
}

FrozenNormalization::FrozenNormalization(std::unique_ptr<VarianceNormalizer> inner, int64_t after)
    : inner_(std::move(inner)), after_(after) {
  if (!inner_) throw std::invalid_argument("FrozenNormalization: the normalizer to freeze is not set");
  if (!inner_->refreshing()) {
    throw std::invalid_argument("FrozenNormalization: normalizer '" + inner_->name() +
                                "' never refreshes, so freezing it does nothing; expected a refreshing one "
                                "(replay, replay-rownoise, running)");
  }
  if (after < 1) fail("FrozenNormalization", "after", after, ">= 1");
}

void FrozenNormalization::on_env_step(int64_t env_step, const ReplayBuffer& replay,
                                      const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                                      int64_t particles, at::Generator& gen) {
  if (env_step <= after_) {
    inner_->on_env_step(env_step, replay, value_samples, particles, gen);
    ++passed_;
    return;
  }
  // The rollout calls this from the first learning step on: a freeze step before it would leave
  // the divisors at their initial 1 without a word.
  if (passed_ == 0) {
    throw std::invalid_argument("normalizer freeze = " + std::to_string(after_) + " comes before its first refresh (the first "
                                "learning step is env step " + std::to_string(env_step) +
                                "); expected a freeze step after learning starts");
  }
}

void FrozenNormalization::serialize(StateArchive& archive) {
  inner_->serialize(archive);
  archive.value("refreshes_passed", passed_);
}

SteveRule::SteveRule(int64_t h) : h_(h) {
  if (h < 1) fail("steve", "h", h, ">= 1");
}

torch::Tensor SteveRule::should_stop(const RolloutStepStats& stats, const VarianceNormalizer&, at::Generator&) {
  return no_stop(stats);
}

torch::Tensor SteveRule::keep_transitions(const RolloutStepStats& stats, const VarianceNormalizer&) {
  return no_stop(stats);  // nothing stored: the rollout only feeds the targets
}

// ---------------------------------------------------------------------------------------------

int64_t rule_cap(const Params& p, const RuleContext& context) {
  return p.given("cap") ? p.integer("cap", 1, 1000000) : context.max_horizon;
}

std::vector<ParamSpec> add_rule_keys(std::vector<ParamSpec> keys, const std::string& default_norm) {
  keys.push_back({"norm", default_norm, "variance normalizer: none, replay, replay-rownoise, running or value-space"});
  keys.push_back({"freeze", "", "env step after which the normalizer's divisors stay fixed (a refreshing normalizer only; default: never)"});
  return keys;
}

NormalizerRegistry& normalizer_registry() {
  static NormalizerRegistry* registry = [] {
    auto* r = new NormalizerRegistry("normalizer");
    r->add({"none", "raw variances (the paper's failing variant)", {},
            [](const Params&, const RolloutOptions&) -> std::unique_ptr<VarianceNormalizer> {
              return std::make_unique<NoNormalization>();
            }});
    r->add({"replay",
            "model variance / per-dimension variance of the replay states; value variance / variance of E[V(s)] "
            "over sampled replay states; refreshed every normalize_every env steps (the paper)",
            {},
            [](const Params&, const RolloutOptions& o) -> std::unique_ptr<VarianceNormalizer> {
              return std::make_unique<ReplayNormalization>(o.normalize_every_, o.normalize_samples_);
            }});
    r->add({"replay-rownoise",
            "replay, with E[V(s)] of each sampled state from its own K dropout masks (the PyTorch peer's divisor)",
            {},
            [](const Params&, const RolloutOptions& o) -> std::unique_ptr<VarianceNormalizer> {
              return std::make_unique<ReplayNormalization>(o.normalize_every_, o.normalize_samples_, true);
            }});
    r->add({"value-space",
            "the model's uncertainty in return units: Var over particles of V's mean, against V's own variance",
            {},
            [](const Params&, const RolloutOptions&) -> std::unique_ptr<VarianceNormalizer> {
              return std::make_unique<ValueSpaceNormalization>();
            }});
    r->add({"running",
            "exponential moving variance (decay normalize_decay) of the states met and of E[V] at them",
            {},
            [](const Params&, const RolloutOptions& o) -> std::unique_ptr<VarianceNormalizer> {
              return std::make_unique<RunningNormalization>(o.normalize_decay_);
            }});
    return r;
  }();
  return *registry;
}

HorizonRuleRegistry& horizon_rule_registry() {
  static HorizonRuleRegistry* registry = [] {
    auto* r = new HorizonRuleRegistry("rollout strategy");
    using Ptr = std::unique_ptr<HorizonRule>;
    r->add({"none", "no rollout (H = 0)", add_rule_keys({}),
            [](const Params&, const RuleContext&) -> Ptr { return std::make_unique<FixedHorizon>(0); }});
    r->add({"fixed", "exactly h steps (alias fixed<h>)", add_rule_keys({{"h", "", "horizon (>= 1), required"}}),
            [](const Params& p, const RuleContext&) -> Ptr {
              if (!p.given("h")) p.fail("h", "a horizon, e.g. fixed:h=5 or fixed5");
              return std::make_unique<FixedHorizon>(p.integer("h", 1, 1000000));
            }});
    r->add({"adaptive", "the paper's test: stop when any norm(var_f) > c * norm(var_V) (alias adaptive-unnorm = norm=none)",
            add_rule_keys({{"c", "1", "threshold multiplier on the normalized value variance (> 0)"},
                           {"cap", "", "maximum horizon (default: --max-horizon)"}}),
            [](const Params& p, const RuleContext& c) -> Ptr {
              const int64_t cap = rule_cap(p, c);
              return std::make_unique<AdaptiveHorizon>(cap, p.real("c", 1e-12, 1e12));
            }});
    r->add({"random-stop", "stop with probability p per step, or with p matching a mean horizon (control)",
            add_rule_keys({{"p", "", "per-step stop probability in [0, 1)"},
                           {"mean", "", "expected horizon, 0 < mean < cap (sets p; give p or mean)"},
                           {"cap", "", "maximum horizon (default: --max-horizon)"}}),
            [](const Params& p, const RuleContext& c) -> Ptr {
              const int64_t cap = rule_cap(p, c);
              if (p.given("p") == p.given("mean")) p.fail("p", "exactly one of p and mean");
              const double prob = p.given("p") ? p.real("p", 0.0, 1.0 - 1e-12)
                                               : RandomStop::p_for_mean(p.real("mean", 1e-12, 1e12), cap);
              return std::make_unique<RandomStop>(prob, cap);
            }});
    r->add({"mbpo", "MBPO's linear schedule over env steps x: H = floor(h0 + clip((x - x0)/(x1 - x0), 0, 1) (h1 - h0))",
            add_rule_keys({{"x0", "0", "env step where the ramp starts"},
                           {"x1", "5000", "env step where it ends (> x0)"},
                           {"h0", "1", "horizon before x0"},
                           {"h1", "5", "horizon after x1"}}),
            [](const Params& p, const RuleContext&) -> Ptr {
              const int64_t big = int64_t{1} << 40;
              return std::make_unique<MbpoSchedule>(p.integer("x0", 0, big), p.integer("x1", 1, big),
                                                    p.integer("h0", 0, 1000000), p.integer("h1", 0, 1000000));
            }});
    r->add({"macura", "stop at the first step whose score u > xi * running mean of the zeta-percentile of step-0 scores",
            add_rule_keys({{"xi", "2", "threshold multiplier (> 0)"},
                           {"zeta", "95", "percentile of the step-0 scores, in [0, 100]"},
                           {"cap", "", "maximum horizon (default: --max-horizon)"},
                           {"score", "max", "max or sum of the normalized per-dimension model variance"}}),
            [](const Params& p, const RuleContext& c) -> Ptr {
              const int64_t cap = rule_cap(p, c);
              return std::make_unique<MacuraRule>(p.real("xi", 1e-12, 1e12), p.real("zeta", 0, 100), cap,
                                                  p.choice("score", kScores));
            }});
    r->add({"m2ac", "store the int((H - h) / (2 (H + 1)) B) least uncertain transitions at step h, reward - alpha * u",
            add_rule_keys({{"h", "10", "rollout length H (>= 1)"},
                           {"alpha", "0.001", "reward penalty per unit of uncertainty score (>= 0)"},
                           {"score", "max", "max or sum of the normalized per-dimension model variance"},
                           {"stop", "0", "0: rows not kept keep rolling (MACURA repo); 1: they stop"}}),
            [](const Params& p, const RuleContext&) -> Ptr {
              return std::make_unique<M2acRule>(p.integer("h", 1, 1000000), p.real("alpha", 0, 1e12),
                                                p.choice("score", kScores), p.integer("stop", 0, 1) == 1);
            }});
    r->add({"infoprop", "stop when the uncertainty accumulated along the trajectory exceeds a budget",
            add_rule_keys({{"budget", "1", "budget in units of the score (> 0)"},
                           {"cap", "", "maximum horizon (default: --max-horizon)"},
                           {"score", "max", "max or sum of the normalized per-dimension model variance"}}),
            [](const Params& p, const RuleContext& c) -> Ptr {
              const int64_t cap = rule_cap(p, c);
              return std::make_unique<UncertaintyBudget>(p.real("budget", 1e-12, 1e12), cap, p.choice("score", kScores));
            }});
    r->add({"steve", "STEVE: h-step expansion, target = inverse-variance-weighted mix of the 0..h-step targets",
            add_rule_keys({{"h", "3", "expansion horizon (>= 1; STEVE's experiments used 3)"}}),
            [](const Params& p, const RuleContext&) -> Ptr { return std::make_unique<SteveRule>(p.integer("h", 1, 1000000)); }});
    return r;
  }();
  return *registry;
}

std::string expand_strategy_alias(const std::string& label) {
  if (label == "adaptive-unnorm") return "adaptive:norm=none";
  if (label.rfind("fixed", 0) == 0 && label.size() > 5 && label[5] != ':') {
    const std::string digits = label.substr(5);
    if (digits.find_first_not_of("0123456789") == std::string::npos) return "fixed:h=" + digits;
  }
  return label;
}

namespace {
// Errors about an alias name what the user wrote too ("'fixed0' (fixed:h=0): ...").
template <typename F>
auto explain_alias(const std::string& label, F&& f) -> decltype(f()) {
  const std::string expanded = expand_strategy_alias(label);
  if (expanded == label) return f();
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("strategy '" + label + "' (= " + expanded + "): " + e.what());
  }
}
}  // namespace

std::unique_ptr<HorizonRule> make_rule(const std::string& label, const RuleContext& context) {
  return explain_alias(label, [&] { return horizon_rule_registry().make(expand_strategy_alias(label), context); });
}

std::unique_ptr<VarianceNormalizer> make_normalizer(const std::string& strategy_label, const RolloutOptions& options) {
  const Params p =
      explain_alias(strategy_label, [&] { return horizon_rule_registry().params(expand_strategy_alias(strategy_label)); });
  const std::string norm = p.text("norm");
  if (!normalizer_registry().contains(norm)) {
    std::string names;
    for (const std::string& n : normalizer_registry().names()) names += (names.empty() ? "" : ", ") + n;
    p.fail("norm", "one of: " + names);
  }
  std::unique_ptr<VarianceNormalizer> n = normalizer_registry().make(norm, options);
  if (!p.given("freeze")) return n;
  const int64_t after = p.integer("freeze", 1, int64_t{1} << 50);
  if (!n->refreshing()) p.fail("freeze", "no freeze key: norm=" + norm + " never refreshes (freeze needs replay, replay-rownoise or running)");
  return std::make_unique<FrozenNormalization>(std::move(n), after);
}

std::string canonical_strategy(const std::string& label, const RuleContext& context) {
  const Params p = explain_alias(label, [&] { return horizon_rule_registry().params(expand_strategy_alias(label)); });
  make_rule(label, context);  // every value checked by the factory
  make_normalizer(label, RolloutOptions());
  const std::string c = p.canonical();
  if (p.name() == "fixed" && c == "fixed:h=" + p.text("h")) return "fixed" + std::to_string(p.integer("h", 1, 1000000));
  if (c == "adaptive:norm=none") return "adaptive-unnorm";
  return c;
}

std::string describe_rules() {
  return "Rollout strategies (name[:key=value]...):\n" + horizon_rule_registry().describe() +
         "Normalizers (the norm key):\n" + normalizer_registry().describe();
}

}  // namespace ar
