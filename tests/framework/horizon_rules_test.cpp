// Every registered horizon rule on analytic fake models with closed-form horizons, the label
// grammar, the normalizer refresh contract, and the running normalizer.
#include "framework/horizon_rules.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "tests/framework/fake_worlds.h"
#include "framework/seeding.h"
#include "models/models.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <vector>

namespace ar {
namespace {

using fakes::unit_pattern;

// State (counter, x, level). After step t (counter t + 1) the particle variance of x is
// (t + 1) * level and every other dimension agrees across particles, so the normalizer-free
// score (max or sum over dimensions) at step t is exactly (t + 1) * level. V samples have
// variance `level`. Reward: the next counter. Never terminal.
struct ScaledVarianceWorld {
  std::vector<int64_t> rows_per_call;
  RolloutModels models() {
    RolloutModels m;
    m.policy = [](const torch::Tensor& s) { return torch::ones({s.size(0)}, torch::kLong); };
    m.encode_action = [](const torch::Tensor& a) { return one_hot_actions(a, 2); };
    m.sample_particles = [this](int64_t k, at::Generator&) -> ParticleStep {
      const torch::Tensor z = unit_pattern(k).unsqueeze(1).to(torch::kDouble);  // [K, 1]
      return [this, z](const torch::Tensor& p, const torch::Tensor&, at::Generator&) {
        rows_per_call.push_back(p.size(1));
        torch::Tensor out = p.clone();
        const torch::Tensor counter = p.select(2, 0) + 1;
        out.select(2, 0).copy_(counter);
        // Computed in double so that the float variance sits within rounding of (t + 1) * level.
        const torch::Tensor level = p.select(2, 2).to(torch::kDouble);
        out.select(2, 1).copy_((counter.to(torch::kDouble) * level).sqrt() * z);
        return out;
      };
    };
    m.reward = [](const torch::Tensor&, const torch::Tensor&, const torch::Tensor& s2) { return s2.select(1, 0); };
    m.value_samples = [](const torch::Tensor& s, int64_t k) {
      return s.select(1, 2).sqrt().unsqueeze(0) * unit_pattern(k).unsqueeze(1);
    };
    m.terminal = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kBool); };
    return m;
  }
};

torch::Tensor starts(const std::vector<float>& levels) { return fakes::level_starts(levels); }

std::vector<int64_t> horizons(Rollout& r, const std::vector<float>& levels, ScaledVarianceWorld& w, uint64_t seed = 0) {
  at::Generator g = make_generator(seed);
  const RolloutResult res = r.run(starts(levels), {}, w.models(), g);
  std::vector<int64_t> h;
  for (int64_t i = 0; i < res.horizon.size(0); ++i) h.push_back(res.horizon[i].item<int64_t>());
  return h;
}

Rollout rollout(const std::string& label, int64_t cap = 20) {
  return Rollout(RolloutOptions().strategy(label).particles(10).max_horizon(cap));
}

TEST(AdaptiveRule, ThresholdCScalesTheValueSideOfTheTest) {
  // Model variance (t + 1) L against c times the value variance L: the test fires at the first
  // t + 1 > c, so the horizon is floor(c) for non-integer c, whatever the level.
  ScaledVarianceWorld w;
  for (double c : {0.5, 2.5, 4.5, 7.5}) {
    Rollout r = rollout("adaptive:c=" + std::to_string(c) + ":norm=none");
    const auto h = horizons(r, {1.0f, 3.0f}, w);
    const auto expected = static_cast<int64_t>(std::floor(c));
    EXPECT_EQ(h, (std::vector<int64_t>{expected, expected})) << "c " << c;
  }
  Rollout capped = rollout("adaptive:c=100:cap=6:norm=none");
  EXPECT_EQ(horizons(capped, {1.0f}, w), std::vector<int64_t>{6});
}

TEST(RandomStopRule, MeanHorizonMatchesTheClosedFormWithinSamplingError) {
  for (const auto& [p, cap] : std::vector<std::pair<double, int64_t>>{{0.3, 5}, {0.1, 20}, {0.6, 3}}) {
    const double mean = RandomStop::expected_horizon(p, cap);
    // Variance of the truncated geometric horizon, from its distribution.
    double m2 = 0;
    for (int64_t j = 0; j <= cap; ++j) {
      const double pj = j < cap ? p * std::pow(1 - p, static_cast<double>(j)) : std::pow(1 - p, static_cast<double>(cap));
      m2 += pj * static_cast<double>(j * j);
    }
    const double sd = std::sqrt(m2 - mean * mean);
    ScaledVarianceWorld w;
    Rollout r = rollout("random-stop:p=" + std::to_string(p) + ":cap=" + std::to_string(cap));
    const std::vector<float> levels(4000, 1.0f);
    const auto h = horizons(r, levels, w, 7);
    double sum = 0;
    for (int64_t x : h) sum += static_cast<double>(x);
    // 5 standard errors: fails by chance with probability ~6e-7.
    EXPECT_NEAR(sum / 4000.0, mean, 5 * sd / std::sqrt(4000.0)) << "p " << p << " cap " << cap;
  }
  // mean= solves for p exactly.
  EXPECT_NEAR(RandomStop::expected_horizon(RandomStop::p_for_mean(3.0, 20), 20), 3.0, 1e-9);
  EXPECT_NEAR(RandomStop::expected_horizon(0.5, 1), 0.5, 1e-12);
  EXPECT_THROW(rollout("random-stop:mean=25:cap=20"), std::invalid_argument);
  EXPECT_THROW(rollout("random-stop:p=0.2:mean=2"), std::invalid_argument);
  EXPECT_THROW(rollout("random-stop"), std::invalid_argument);
}

TEST(MbpoRule, FollowsTheTruncatedLinearScheduleOverEnvSteps) {
  EXPECT_EQ(MbpoSchedule::horizon_at(0, 100, 300, 1, 5), 1);
  EXPECT_EQ(MbpoSchedule::horizon_at(100, 100, 300, 1, 5), 1);
  EXPECT_EQ(MbpoSchedule::horizon_at(199, 100, 300, 1, 5), 2);  // 1 + 0.495 * 4 = 2.98 -> 2
  EXPECT_EQ(MbpoSchedule::horizon_at(200, 100, 300, 1, 5), 3);
  EXPECT_EQ(MbpoSchedule::horizon_at(300, 100, 300, 1, 5), 5);
  EXPECT_EQ(MbpoSchedule::horizon_at(100000, 100, 300, 1, 5), 5);
  EXPECT_EQ(MbpoSchedule::horizon_at(200, 100, 300, 5, 1), 3);  // decreasing schedules work too
  ScaledVarianceWorld w;
  Rollout r = rollout("mbpo:x0=100:x1=300:h0=1:h1=5");
  ReplayBuffer replay(ReplayOptions(3).capacity(10));
  at::Generator g = make_generator(0);
  for (const auto& [step, h] : std::vector<std::pair<int64_t, int64_t>>{{1, 1}, {200, 3}, {250, 4}, {400, 5}}) {
    r.on_env_step(step, replay, w.models(), g);
    EXPECT_EQ(r.rule().max_horizon(), h);
    EXPECT_EQ(horizons(r, {1.0f, 2.0f}, w), (std::vector<int64_t>{h, h})) << "env step " << step;
  }
  EXPECT_THROW(rollout("mbpo:x0=5:x1=5"), std::invalid_argument);
}

TEST(MacuraRule, ThresholdIsXiTimesTheRunningPercentileOfStepZeroScores) {
  // Step-0 scores are the levels 1..5. zeta 50: kappa = 3, xi 2.1: threshold 6.3, so a row of
  // level L keeps the steps with (t + 1) L <= 6.3.
  ScaledVarianceWorld w;
  Rollout r = rollout("macura:xi=2.1:zeta=50:norm=none");
  EXPECT_EQ(horizons(r, {1, 2, 3, 4, 5}, w), (std::vector<int64_t>{6, 3, 2, 1, 1}));
  const auto* rule = dynamic_cast<const MacuraRule*>(&r.rule());
  ASSERT_NE(rule, nullptr);
  EXPECT_NEAR(rule->kappa(), 3.0, 1e-5);
  // Linear interpolation between order statistics (numpy's default): zeta 90 of 1..5 is 4.6;
  // the running mean over two rollouts with percentiles 4.6 and (of 1..3) 2.8 is 3.7.
  Rollout r90 = rollout("macura:xi=1:zeta=90:norm=none");
  horizons(r90, {1, 2, 3, 4, 5}, w);
  horizons(r90, {1, 2, 3}, w);
  const auto* rule90 = dynamic_cast<const MacuraRule*>(&r90.rule());
  EXPECT_NEAR(rule90->kappa(), 3.7, 1e-5);
  EXPECT_EQ(rule90->rollouts(), 2);
}

TEST(M2acRule, StoresTheLeastUncertainFractionPerStepAndPenalizesRewards) {
  EXPECT_EQ(M2acRule::kept_rows(3, 0, 12), 4);  // 3/8 * 12 = 4.5
  EXPECT_EQ(M2acRule::kept_rows(3, 1, 12), 3);
  EXPECT_EQ(M2acRule::kept_rows(3, 2, 12), 1);
  EXPECT_EQ(M2acRule::kept_rows(1, 0, 12), 6);  // H = 1: half
  std::vector<float> levels;
  for (int i = 12; i >= 1; --i) levels.push_back(static_cast<float>(i));  // level 1 is the last row
  const std::vector<int64_t> expected = {0, 0, 0, 0, 0, 0, 0, 0, 1, 2, 2, 3};
  for (int stop : {0, 1}) {
    ScaledVarianceWorld w;
    Rollout r = rollout("m2ac:h=3:alpha=0.5:norm=none:stop=" + std::to_string(stop));
    at::Generator g = make_generator(0);
    const RolloutResult res = r.run(starts(levels), {}, w.models(), g);
    std::vector<int64_t> h;
    for (int64_t i = 0; i < 12; ++i) h.push_back(res.horizon[i].item<int64_t>());
    EXPECT_EQ(h, expected) << "stop " << stop;
    // stop=0: every row rolls all 3 steps; stop=1: rows not stored leave.
    EXPECT_EQ(w.rows_per_call, stop == 0 ? (std::vector<int64_t>{12, 12, 12}) : (std::vector<int64_t>{12, 4, 3}));
    // Stored reward = next counter (t + 1) - alpha * (t + 1) * level.
    for (int64_t m = 0; m < res.size(); ++m) {
      const double t1 = static_cast<double>(res.step[m].item<int64_t>() + 1);
      const double level = levels[static_cast<size_t>(res.start_index[m].item<int64_t>())];
      EXPECT_NEAR(res.rewards[m].item<float>(), t1 - 0.5 * t1 * level, 1e-3);
    }
  }
}

TEST(InfopropRule, StopsWhenTheAccumulatedScoreExceedsTheBudget) {
  // Accumulated score after step t: L (t + 1)(t + 2) / 2.
  ScaledVarianceWorld w;
  Rollout r = rollout("infoprop:budget=10.5:norm=none");
  EXPECT_EQ(horizons(r, {1, 2, 3, 5, 11}, w), (std::vector<int64_t>{4, 2, 2, 1, 0}));
  // State is per rollout: a second rollout starts from zero.
  EXPECT_EQ(horizons(r, {1}, w), std::vector<int64_t>{4});
  Rollout sum = rollout("infoprop:budget=10.5:norm=none:score=sum");
  EXPECT_EQ(horizons(sum, {1, 2}, w), (std::vector<int64_t>{4, 2}));  // one noisy dimension: sum = max
}

TEST(RuleRegistry, LabelsAreCanonicalAndBadOnesNameTheProblem) {
  EXPECT_EQ(canonical_strategy("fixed:h=5"), "fixed5");
  EXPECT_EQ(canonical_strategy("fixed5"), "fixed5");
  EXPECT_EQ(canonical_strategy("adaptive:norm=none"), "adaptive-unnorm");
  EXPECT_EQ(canonical_strategy("adaptive-unnorm"), "adaptive-unnorm");
  EXPECT_EQ(canonical_strategy("adaptive:cap=5:c=0.5"), "adaptive:c=0.5:cap=5");
  EXPECT_EQ(canonical_strategy("adaptive:norm=running"), "adaptive:norm=running");
  EXPECT_EQ(canonical_strategy("mbpo:h1=3"), "mbpo:h1=3");
  auto message = [](const std::string& label) {
    try {
      canonical_strategy(label);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("warp").find("'warp' is unknown"), std::string::npos) << message("warp");
  EXPECT_NE(message("warp").find("macura"), std::string::npos);  // lists the registered names
  EXPECT_NE(message("adaptive:k=2").find("key 'k' is unknown"), std::string::npos) << message("adaptive:k=2");
  EXPECT_NE(message("adaptive:c=-1").find("c = '-1' is invalid"), std::string::npos) << message("adaptive:c=-1");
  EXPECT_NE(message("adaptive:c=abc").find("c = 'abc'"), std::string::npos);
  EXPECT_NE(message("fixed0").find("'fixed0'"), std::string::npos) << message("fixed0");
  EXPECT_NE(message("adaptive:norm=minmax").find("norm = 'minmax'"), std::string::npos);
  EXPECT_NE(message("adaptive:c").find("not key=value"), std::string::npos);
  EXPECT_NE(message("adaptive:c=1:c=2").find("given twice"), std::string::npos);
  EXPECT_NE(message("m2ac:h=99999999999999999999").find("h = '99999999999999999999'"), std::string::npos);
  EXPECT_NE(describe_rules().find("infoprop"), std::string::npos);
}

// A rule that reads the normalizer without declaring it.
class Sneaky final : public HorizonRule {
 public:
  std::string name() const override { return "sneaky"; }
  int64_t max_horizon() const override { return 3; }
  torch::Tensor should_stop(const RolloutStepStats& s, const VarianceNormalizer& norm, at::Generator&) override {
    return norm.model(s.model_var).amax(1).gt(1e9);
  }
};

TEST(RuleContract, AnUndeclaredNormalizerReadIsAnErrorAndDeclaredReadsRefresh) {
  ScaledVarianceWorld w;
  Rollout sneaky(RolloutOptions(), std::make_unique<Sneaky>(), std::make_unique<NoNormalization>());
  at::Generator g = make_generator(0);
  EXPECT_THROW(sneaky.run(starts({1}), {}, w.models(), g), std::logic_error);
  // A rule that reads only norm.model() (no value variance) still gets a refreshed normalizer.
  ReplayBuffer replay(ReplayOptions(3).capacity(100));
  for (int i = 0; i < 20; ++i) {
    replay.add((Eigen::VectorXf(3) << i, 1, 2).finished(), 0, 0, Eigen::VectorXf::Zero(3), false, false);
  }
  Rollout macura = rollout("macura");
  macura.on_env_step(1, replay, w.models(), g);
  const auto* norm = dynamic_cast<const ReplayNormalization*>(&macura.normalizer());
  ASSERT_NE(norm, nullptr);
  EXPECT_EQ(norm->refreshes(), 1);
  // A fixed horizon does not read it and spends nothing on it.
  Rollout fixed = rollout("fixed3");
  fixed.on_env_step(1, replay, w.models(), g);
  EXPECT_EQ(dynamic_cast<const ReplayNormalization*>(&fixed.normalizer())->refreshes(), 0);
}

// The closed-form STEVE mix of candidates with means m_i and variances v_i.
double steve_mix(double r, double gamma, const std::vector<double>& model_rewards, const std::vector<double>& m,
                 const std::vector<double>& v) {
  double num = 0, den = 0, prefix = 0;
  for (size_t i = 0; i < m.size(); ++i) {
    const double t = r + gamma * (prefix + std::pow(gamma, static_cast<double>(i)) * m[i]);
    const double w = 1.0 / std::max(std::pow(gamma, 2.0 * static_cast<double>(i + 1)) * v[i], 1e-8);
    num += w * t, den += w;
    if (i < model_rewards.size()) prefix += std::pow(gamma, static_cast<double>(i)) * model_rewards[i];
  }
  return num / den;
}

TEST(SteveRule, RecordsTheExpansionAndStoresNoTransitions) {
  // Without resampling particle k keeps x = sqrt((t + 1) L) z_k; the unset paired callback falls
  // back to value sample k of value_samples at slice k, sqrt(L) z_k: mean 0, variance L at every
  // candidate. Model reward of step t: the next counter, t + 1.
  ScaledVarianceWorld w;
  Rollout r(RolloutOptions().strategy("steve:h=4").particles(10).resample(false));
  EXPECT_EQ(r.label(), "steve:h=4");
  at::Generator g = make_generator(0);
  const RolloutResult res = r.run(starts({1.0f, 4.0f}), torch::tensor({true, false}), w.models(), g);
  EXPECT_EQ(res.size(), 0);
  ASSERT_TRUE(res.expansion.defined());
  EXPECT_EQ(res.expansion.depth[0].item<int64_t>(), 4);
  EXPECT_EQ(res.expansion.depth[1].item<int64_t>(), 0);  // inactive row
  ASSERT_EQ(res.expansion.value_mean.sizes(), (torch::IntArrayRef{5, 2}));
  for (int64_t i = 0; i <= 4; ++i) {
    EXPECT_NEAR(res.expansion.value_mean[i][0].item<float>(), 0.0f, 1e-5) << i;
    EXPECT_NEAR(res.expansion.value_var[i][0].item<float>(), 1.0f, 1e-5) << i;
    if (i < 4) {
      EXPECT_FLOAT_EQ(res.expansion.rewards[i][0].item<float>(), static_cast<float>(i + 1)) << i;
    }
  }
  // The targets: the closed-form mix for the live row; r alone for a terminal real transition.
  const double gamma = 0.9;
  const torch::Tensor y =
      expanded_targets(torch::tensor({0.5f, 2.0f}), torch::tensor({false, true}), res.expansion, gamma);
  EXPECT_NEAR(y[0].item<float>(), steve_mix(0.5, gamma, {1, 2, 3, 4}, {0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}), 1e-5);
  EXPECT_FLOAT_EQ(y[1].item<float>(), 2.0f);
}

TEST(SteveRule, ParticleValuesAreZeroedWhereTheParticleIsTerminal) {
  // Particles with x > 0 are terminal (the mean, x = 0, is not): the recorded value is the mean
  // and variance of (1 - terminal_k) v_k over the particles, here with a paired callback
  // v_k = 3 + k.
  ScaledVarianceWorld w;
  RolloutModels m = w.models();
  m.terminal = [](const torch::Tensor& s) { return s.select(1, 1).gt(1e-4); };
  m.paired_value_samples = [](const torch::Tensor& p) {
    return (torch::arange(p.size(0), torch::kFloat32) + 3).unsqueeze(1).expand({p.size(0), p.size(1)}).contiguous();
  };
  Rollout r(RolloutOptions().strategy("steve:h=2").particles(10).resample(false));
  at::Generator g = make_generator(0);
  const RolloutResult res = r.run(starts({1.0f}), {}, m, g);
  const torch::Tensor z = unit_pattern(10);
  torch::Tensor v = torch::arange(10, torch::kFloat32) + 3;
  EXPECT_NEAR(res.expansion.value_mean[0][0].item<float>(), v.mean().item<float>(), 1e-5);  // start: no particle terminal
  v = v * z.le(1e-4).to(torch::kFloat32);
  for (int64_t i = 1; i <= 2; ++i) {
    EXPECT_NEAR(res.expansion.value_mean[i][0].item<float>(), v.mean().item<float>(), 1e-5) << i;
    EXPECT_NEAR(res.expansion.value_var[i][0].item<float>(), v.var().item<float>(), 1e-4) << i;
  }
}

TEST(SteveRule, TheMixFavoursLowVarianceCandidatesAndTerminalStartsGiveTheReward) {
  // Two candidates: one certain (variance ~0) wins whatever the other says.
  ValueExpansion e;
  e.rewards = torch::tensor({{1.0f}});
  e.value_mean = torch::tensor({{10.0f}, {-50.0f}});
  e.value_var = torch::tensor({{1e3f}, {0.0f}});
  e.depth = torch::tensor({int64_t{1}});
  const torch::Tensor y = expanded_targets(torch::tensor({0.0f}), torch::tensor({false}), e, 0.5);
  EXPECT_NEAR(y[0].item<float>(), steve_mix(0, 0.5, {1}, {10, -50}, {1e3, 0}), 1e-4);
  EXPECT_NEAR(y[0].item<float>(), 0.5 * (1 + 0.5 * -50), 1e-3);
  EXPECT_THROW(expanded_targets(torch::tensor({0.0f, 1.0f}), torch::tensor({false, false}), e, 0.5),
               std::invalid_argument);
}

TEST(ValueSpaceNormalization, ComparesVsSpreadOverParticlesWithVsOwnVariance) {
  // V's mean is 0.5 x, so its variance over the particles at step t is 0.25 (t + 1) L; V's own
  // variance is L. adaptive:c stops at the first t + 1 > 4 c: horizon floor(4 c).
  ScaledVarianceWorld w;
  RolloutModels m = w.models();
  m.value_mean = [](const torch::Tensor& s) { return 0.5 * s.select(1, 1); };
  for (double c : {0.3, 1.1, 2.6}) {
    Rollout r = rollout("adaptive:c=" + std::to_string(c) + ":norm=value-space");
    at::Generator g = make_generator(0);
    const RolloutResult res = r.run(starts({1.0f, 9.0f}), {}, m, g);
    const auto expected = static_cast<int64_t>(std::floor(4 * c));
    EXPECT_EQ(res.horizon[0].item<int64_t>(), expected) << c;
    EXPECT_EQ(res.horizon[1].item<int64_t>(), expected) << c;
  }
  // Unset value_mean: the mean of K value samples, which here is 0 at every particle, so the
  // model side is 0 and the rollout runs to the cap.
  Rollout r = rollout("adaptive:norm=value-space", 7);
  at::Generator g = make_generator(0);
  EXPECT_EQ(r.run(starts({1.0f}), {}, w.models(), g).horizon[0].item<int64_t>(), 7);
}

TEST(ReplayRowNoise, EachSampledStateGetsItsOwnValueSamples) {
  // A value function that returns the call number: the shared-mask divisor sees one call (all
  // states equal, variance floored); the per-row one sees calls 0..n-1, variance (n^2 - 1) / 12.
  ReplayBuffer replay(ReplayOptions(2).capacity(64));
  for (int i = 0; i < 40; ++i) {
    replay.add((Eigen::VectorXf(2) << static_cast<float>(i), 1.0f).finished(), 0, 0, Eigen::VectorXf::Zero(2), false,
               false);
  }
  for (bool row_noise : {false, true}) {
    int calls = 0;
    auto value = [&calls](const torch::Tensor& s, int64_t k) {
      return torch::full({k, s.size(0)}, static_cast<float>(calls++));
    };
    ReplayNormalization norm(100, 16, row_noise);
    EXPECT_EQ(norm.name(), row_noise ? "replay-rownoise" : "replay");
    at::Generator g = make_generator(1);
    norm.on_env_step(1, replay, value, 5, g);
    EXPECT_EQ(calls, row_noise ? 16 : 1);
    EXPECT_NEAR(norm.value_variance(), row_noise ? (16.0 * 16.0 - 1) / 12 : 1e-8, 1e-6);
  }
  EXPECT_EQ(rollout("adaptive:norm=replay-rownoise").normalizer().name(), "replay-rownoise");
}

TEST(RunningNormalization, TracksExponentialMovingVariances) {
  // States x_i = i in dimension 0 and a constant in 1; E[V(s)] = x_0. West's recursion against
  // a direct weighted computation.
  const double decay = 0.9;
  RunningNormalization norm(decay);
  ReplayBuffer replay(ReplayOptions(2).capacity(8));  // wraps: the newest slot moves around
  auto value = [](const torch::Tensor& s, int64_t k) { return s.select(1, 0).unsqueeze(0).expand({k, s.size(0)}); };
  at::Generator g = make_generator(0);
  double mean = 0, var = 0;
  for (int i = 0; i < 30; ++i) {
    replay.add((Eigen::VectorXf(2) << static_cast<float>(i), 3.0f).finished(), 0, 0, Eigen::VectorXf::Zero(2), false,
               false);
    norm.on_env_step(i + 1, replay, value, 4, g);
    if (i == 0) {
      mean = i;
    } else {
      const double d = i - mean;
      mean += (1 - decay) * d;
      var = decay * (var + (1 - decay) * d * d);
    }
  }
  EXPECT_NEAR(norm.state_variance()[0].item<double>(), var, 1e-9 * var);
  EXPECT_NEAR(norm.value_variance(), var, 1e-9 * var);
  // The constant dimension is floored, not divided by zero.
  const torch::Tensor m = norm.model(torch::tensor({{static_cast<float>(var), 1e-8f}}));
  EXPECT_NEAR(m[0][0].item<float>(), 1.0f, 1e-5);
  EXPECT_NEAR(m[0][1].item<float>(), 1.0f, 1e-5);
  EXPECT_THROW(RunningNormalization(1.0), std::invalid_argument);
}

TEST(FrozenNormalization, RefreshesUntilItsStepThenKeepsTheDivisors) {
  // The running normalizer of the test above, frozen after env step 10: up to step 10 it is the
  // unfrozen one exactly; afterwards its divisors stay those of step 10 while the unfrozen one's
  // keep moving.
  ReplayBuffer replay(ReplayOptions(2).capacity(64));
  auto value = [](const torch::Tensor& s, int64_t k) { return s.select(1, 0).unsqueeze(0).expand({k, s.size(0)}); };
  RunningNormalization moving(0.9);
  FrozenNormalization frozen(std::make_unique<RunningNormalization>(0.9), 10);
  at::Generator g = make_generator(0);
  double at_ten = 0;
  for (int i = 0; i < 30; ++i) {
    replay.add((Eigen::VectorXf(2) << static_cast<float>(i * i), 3.0f).finished(), 0, 0, Eigen::VectorXf::Zero(2),
               false, false);
    moving.on_env_step(i + 1, replay, value, 4, g);
    frozen.on_env_step(i + 1, replay, value, 4, g);
    const double d = 1.0 / frozen.value(torch::ones({1}, torch::kFloat64)).item<double>();
    if (i + 1 <= 10) {
      EXPECT_EQ(d, moving.value_variance()) << "step " << i + 1;
      at_ten = d;
    } else {
      EXPECT_EQ(d, at_ten) << "step " << i + 1;
    }
  }
  EXPECT_GT(moving.value_variance(), 2 * at_ten);  // the unfrozen divisor did move on
  EXPECT_EQ(frozen.name(), "running");
  // The rule key: freeze wraps the label's normalizer; canonical labels keep it; a normalizer
  // that never refreshes cannot be frozen, and the error names the key and the value.
  Rollout r = rollout("adaptive:freeze=5000");
  const auto* f = dynamic_cast<const FrozenNormalization*>(&r.normalizer());
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->after(), 5000);
  EXPECT_EQ(f->inner().name(), "replay");
  EXPECT_EQ(canonical_strategy("adaptive:freeze=5000"), "adaptive:freeze=5000");
  EXPECT_EQ(canonical_strategy("adaptive:freeze=50:norm=running"), "adaptive:norm=running:freeze=50");
  EXPECT_EQ(dynamic_cast<const FrozenNormalization*>(&rollout("adaptive").normalizer()), nullptr);
  auto message = [](const std::string& label) {
    try {
      rollout(label);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("adaptive:norm=none:freeze=5").find("freeze = '5'"), std::string::npos)
      << message("adaptive:norm=none:freeze=5");
  EXPECT_NE(message("adaptive:norm=value-space:freeze=5").find("never refreshes"), std::string::npos);
  EXPECT_NE(message("adaptive:freeze=0").find("freeze = '0'"), std::string::npos) << message("adaptive:freeze=0");
  EXPECT_THROW(FrozenNormalization(std::make_unique<NoNormalization>(), 5), std::invalid_argument);
  // A freeze step before the first refresh call (the first learning step) is an error, not
  // divisors silently left at 1.
  FrozenNormalization early(std::make_unique<RunningNormalization>(0.9), 5);
  EXPECT_THROW(early.on_env_step(33, replay, value, 4, g), std::invalid_argument);
  EXPECT_THROW(FrozenNormalization(std::make_unique<RunningNormalization>(0.9), 0), std::invalid_argument);
}

}  // namespace
}  // namespace ar
