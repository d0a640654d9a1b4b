// Ground-truth calibration (framework/calibration.h): the statistics on known values, then the
// whole measurement on an analytic world whose true errors, variances and horizons are closed
// forms.
#include "framework/calibration.h"

#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/seeding.h"
#include "models/models.h"
#include "tests/framework/fake_worlds.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

namespace ar {
namespace {

TEST(Spearman, MatchesHandComputedValuesWithTiesAndIsUndefinedWhenItMustBe) {
  // Ranks of y with a tie: (1, 2, 3.5, 5, 3.5); rho = 8 / sqrt(10 * 9.5) (scipy.stats.spearmanr:
  // 0.8207826816681233).
  EXPECT_NEAR(spearman({1, 2, 3, 4, 5}, {5, 6, 7, 8, 7}), 8.0 / std::sqrt(95.0), 1e-15);
  EXPECT_DOUBLE_EQ(spearman({1, 2, 3, 4}, {1, 10, 100, 1000}), 1.0);  // any monotone relation
  EXPECT_DOUBLE_EQ(spearman({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0);
  EXPECT_TRUE(std::isnan(spearman({1, 2, 3}, {5, 5, 5})));
  EXPECT_TRUE(std::isnan(spearman({1, 2}, {1, 2})));
  EXPECT_TRUE(std::isnan(spearman({1, 2, 3}, {1, 2})));
}

TEST(Spearman, TheBootstrapIntervalBracketsTheEstimateAndIsReproducible) {
  std::vector<double> x, y;
  at::Generator data = make_generator(1);
  for (int i = 0; i < 200; ++i) {
    x.push_back(static_cast<double>(i));
    y.push_back(static_cast<double>(i) + 80.0 * uniform01(data));  // a noisy monotone relation
  }
  at::Generator g1 = make_generator(4), g2 = make_generator(4);
  const RankCorrelation a = spearman_interval(x, y, 500, g1), b = spearman_interval(x, y, 500, g2);
  EXPECT_EQ(a.low, b.low);
  EXPECT_EQ(a.high, b.high);
  EXPECT_LT(a.low, a.rho);
  EXPECT_GT(a.high, a.rho);
  // n = 200: the interval of rho ~ 0.9 is a few hundredths wide, not degenerate and not huge.
  EXPECT_GT(a.high - a.low, 0.01);
  EXPECT_LT(a.high - a.low, 0.15);
  // A perfect relation gives [1, 1] whatever is resampled.
  const RankCorrelation p = spearman_interval(x, x, 100, g1);
  EXPECT_EQ(p.low, 1.0);
  EXPECT_EQ(p.high, 1.0);
}

TEST(ReliabilityBins, AreEqualCountBinsOfThePredictionWithTheirMeans) {
  const std::vector<double> pred = {10, 1, 9, 2, 8, 3, 7, 4, 6, 5, 11}, obs = {20, 2, 18, 4, 16, 6, 14, 8, 12, 10, 22};
  const std::vector<ReliabilityBin> b = reliability_bins(pred, obs, 5);
  ASSERT_EQ(b.size(), 5u);
  EXPECT_DOUBLE_EQ(b[0].predicted, 1.5);
  EXPECT_DOUBLE_EQ(b[0].observed, 3.0);
  EXPECT_EQ(b[0].count, 2);
  EXPECT_DOUBLE_EQ(b[4].predicted, 10.0);  // the last bin takes the rest: 9, 10, 11
  EXPECT_EQ(b[4].count, 3);
  EXPECT_EQ(reliability_bins({1, 2}, {1, 2}, 10).size(), 2u);
}

// State (x, level). The true env: x' = x + 1, level kept, reward 1, never terminal, limit 30.
class DriftEnv final : public Env {
 public:
  DriftEnv() {
    obs_.dim = 2;
    obs_.low = Eigen::VectorXd::Constant(2, -1e9);
    obs_.high = Eigen::VectorXd::Constant(2, 1e9);
    actions_ = ActionSpace::discrete(2);
  }
  std::string id() const override { return "Drift"; }
  const ObservationSpace& observation_space() const override { return obs_; }
  const ActionSpace& action_space() const override { return actions_; }
  int64_t state_dim() const override { return 2; }
  int64_t max_episode_steps() const override { return kLimit; }
  std::vector<std::string> state_names() const override { return {"x", "level"}; }
  Eigen::VectorXd state() const override { return s_; }
  static constexpr int64_t kLimit = 30;

 protected:
  Eigen::VectorXf do_reset() override { return do_reset_to_state(Eigen::Vector2d(0, 1)); }
  Eigen::VectorXf do_reset_to_state(const Eigen::VectorXd& s) override {
    s_ = s;
    return s_.cast<float>();
  }
  StepResult do_step(const Action&) override {
    s_[0] += 1;
    StepResult r;
    r.observation = s_.cast<float>();
    r.reward = 1.0;
    return r;
  }

 private:
  ObservationSpace obs_;
  ActionSpace actions_;
  Eigen::VectorXd s_ = Eigen::Vector2d(0, 1);
};

// The models: particle k steps x by 1 + level * (b + sigma z_k) (z: mean 0, variance 1 exactly), so
// without resampling the particle mean after h steps is off by h level b and its variance is
// (h level sigma)^2; the level is exact. V: mean m, variance w exactly.
constexpr double kB = 0.2, kSigma = 0.1, kM = 5.0, kW = 0.1, kGamma = 0.9;
constexpr int64_t kK = 4;

RolloutModels drift_models() {
  RolloutModels m;
  m.policy = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kLong); };
  m.encode_action = [](const torch::Tensor& a) { return one_hot_actions(a, 2); };
  m.sample_particles = [](int64_t k, at::Generator&) -> ParticleStep {
    const torch::Tensor z = fakes::unit_pattern(k).unsqueeze(1);  // [K, 1]
    return [z](const torch::Tensor& p, const torch::Tensor&, at::Generator&) {
      torch::Tensor out = p.clone();
      out.select(2, 0).add_(1 + p.select(2, 1) * (kB + kSigma * z));
      return out;
    };
  };
  m.reward = [](const torch::Tensor& s, const torch::Tensor&, const torch::Tensor&) { return torch::ones({s.size(0)}); };
  m.value_samples = [](const torch::Tensor& s, int64_t k) {
    return kM + std::sqrt(kW) * fakes::unit_pattern(k).unsqueeze(1).expand({k, s.size(0)});
  };
  m.terminal = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kBool); };
  return m;
}

// A replay of B transitions (x0, level_b) -> (x0 + 1, level_b): the start states are the next states.
ReplayBuffer drift_replay(const std::vector<float>& levels) {
  ReplayBuffer replay(ReplayOptions(2).capacity(100));
  for (size_t i = 0; i < levels.size(); ++i) {
    replay.add(Eigen::Vector2f(static_cast<float>(i), levels[i]), 0, 1.0, Eigen::Vector2f(static_cast<float>(i) + 1, levels[i]),
               false, false);
  }
  return replay;
}

TEST(Calibrate, MeasuresTheClosedFormErrorsVariancesAndHorizonsOfAnAnalyticWorld) {
  const std::vector<float> levels = {0.5f, 1.0f, 1.5f, 2.0f, 3.0f};
  const RolloutModels models = drift_models();
  const ReplayBuffer replay = drift_replay(levels);
  const Rollout agent_rollout(RolloutOptions().particles(kK));
  const ModelAccess access{&models, &agent_rollout, &replay, kGamma};
  const int64_t h_max = 6;
  // H > the env's limit of 30 would be stepped through too; 6 keeps the closed forms small.
  const CalibrationOptions o = CalibrationOptions().normalizer("none").horizon(h_max).resample(false).bootstrap(50).threshold(1.0);
  at::Generator gen = make_generator(2);
  const CalibrationResult r = calibrate(access, [] { return std::make_unique<DriftEnv>(); }, o, gen);

  ASSERT_EQ(r.rows.size(), levels.size());
  ASSERT_EQ(r.steps.size(), static_cast<size_t>(h_max));
  EXPECT_EQ(r.particles, kK);
  // Raw variances (normalizer none), the maximum over (x, level) is x's: e_h = (h l b)^2,
  // u_h = (h l sigma)^2, w = kW.
  for (int64_t h = 1; h <= h_max; ++h) {
    const CalibrationStep& s = r.steps[static_cast<size_t>(h - 1)];
    EXPECT_EQ(s.step, h);
    EXPECT_EQ(s.rows, 5);
    double e_mean = 0, u_mean = 0;
    int64_t stops = 0, oracle = 0;
    for (const float l : levels) {
      const double e = std::pow(h * l * kB, 2), u = std::pow(h * l * kSigma, 2);
      e_mean += e / 5, u_mean += u / 5;
      // The first step whose test fires: u_h > w first at h, i.e. u_{h-1} <= w.
      stops += u > kW && std::pow((h - 1) * l * kSigma, 2) <= kW;
      oracle += e > kW && std::pow((h - 1) * l * kB, 2) <= kW;
    }
    EXPECT_NEAR(s.true_error_mean, e_mean, 1e-4 * e_mean) << h;
    EXPECT_NEAR(s.model_var_mean, u_mean, 1e-4 * u_mean) << h;
    EXPECT_NEAR(s.value_var_mean, kW, 1e-6) << h;
    EXPECT_NEAR(s.ratio_median, (kB * kB) / (kSigma * kSigma), 1e-3) << h;
    // z^2 per dimension: x's (b / sigma)^2 = 4, the level's 0 (no error, no variance).
    EXPECT_NEAR(s.z2_mean, 0.5 * (kB * kB) / (kSigma * kSigma), 1e-3) << h;
    // e and u are both increasing in the level: a perfect rank correlation.
    EXPECT_NEAR(s.spearman.rho, 1.0, 1e-12) << h;
    EXPECT_EQ(s.stops, stops) << h;
    EXPECT_EQ(s.stops_justified, stops) << h;  // e = 4 u: every stop of the test is justified
    EXPECT_EQ(s.oracle_stops, oracle) << h;
  }
  // Per row: the test keeps the steps before the first h with (h l sigma)^2 > w, the oracle those
  // before the first with (h l b)^2 > w (rows are in the random start order: match by level).
  for (const CalibrationRow& row : r.rows) EXPECT_EQ(row.evaluated, h_max);
  std::vector<int64_t> rule, oracle_h, expected_rule, expected_oracle;
  for (const CalibrationRow& row : r.rows) rule.push_back(row.rule_horizon), oracle_h.push_back(row.oracle_horizon);
  for (const float l : levels) {
    int64_t hr = h_max, ho = h_max;
    for (int64_t h = h_max; h >= 1; --h) {
      if (std::pow(h * l * kSigma, 2) > kW) hr = h - 1;
      if (std::pow(h * l * kB, 2) > kW) ho = h - 1;
    }
    expected_rule.push_back(hr), expected_oracle.push_back(ho);
  }
  std::sort(rule.begin(), rule.end());
  std::sort(oracle_h.begin(), oracle_h.end());
  std::sort(expected_rule.begin(), expected_rule.end());
  std::sort(expected_oracle.begin(), expected_oracle.end());
  EXPECT_EQ(rule, expected_rule);
  EXPECT_EQ(oracle_h, expected_oracle);
  EXPECT_NE(expected_rule, expected_oracle) << "the test and the oracle must differ for this test to discriminate";

  // V: mean kM, variance kW; the greedy policy's true return is 500 rewards of 1 (the cap): the
  // env's limit of 30 steps is stepped through, as V bootstraps through it.
  const double g = (1 - std::pow(kGamma, 500)) / (1 - kGamma);
  for (const CalibrationRow& row : r.rows) {
    EXPECT_NEAR(row.value_mean, kM, 1e-5);
    EXPECT_NEAR(row.value_var, kW, 1e-6);
    EXPECT_NEAR(row.true_return, g, 1e-9);
    EXPECT_EQ(row.return_steps, 500);
    EXPECT_FALSE(row.return_terminated);
  }
  EXPECT_NEAR(r.value_ratio_median, (kM - g) * (kM - g) / kW, 1e-3);
  EXPECT_TRUE(std::isnan(r.value_spearman.rho)) << "every row's var_V is the same: no ranking";
  // The pairs are the per-row evidence of the step means.
  EXPECT_EQ(r.pairs.size(), levels.size() * static_cast<size_t>(h_max));
}

TEST(Calibrate, TheReturnCapEndsTheTrueReturnsAndTheSameSeedGivesTheSameResult) {
  const RolloutModels models = drift_models();
  const ReplayBuffer replay = drift_replay({1, 2, 3, 4});
  const Rollout agent_rollout(RolloutOptions().particles(kK));
  const ModelAccess access{&models, &agent_rollout, &replay, kGamma};
  const auto make = [] { return std::make_unique<DriftEnv>(); };
  at::Generator g1 = make_generator(9), g2 = make_generator(9);
  // With resampling (as the agents roll out) the result is random, but reproducible.
  // H = 35 runs through the env's limit of 30 steps (as the returns do).
  const CalibrationOptions o = CalibrationOptions().horizon(35).return_steps(7).bootstrap(20);
  const CalibrationResult a = calibrate(access, make, o, g1), b = calibrate(access, make, o, g2);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (size_t i = 0; i < a.steps.size(); ++i) {
    EXPECT_EQ(a.steps[i].true_error_mean, b.steps[i].true_error_mean);
    EXPECT_EQ(a.steps[i].spearman.low, b.steps[i].spearman.low);
  }
  EXPECT_EQ(calibration_pairs_csv(a, "seed", "1"), calibration_pairs_csv(b, "seed", "1"));
  EXPECT_EQ(a.steps.size(), 35u);
  for (const CalibrationRow& row : a.rows) {
    EXPECT_EQ(row.evaluated, 35);
    EXPECT_EQ(row.return_steps, 7);
    EXPECT_NEAR(row.true_return, (1 - std::pow(kGamma, 7)) / (1 - kGamma), 1e-9);
  }
}

TEST(Calibrate, BadOptionsAndAgentsWithoutModelsAreRefused) {
  EXPECT_THROW(CalibrationOptions().starts(2).validate(), std::invalid_argument);
  EXPECT_THROW(CalibrationOptions().horizon(0).validate(), std::invalid_argument);
  EXPECT_THROW(CalibrationOptions().particles(1).validate(), std::invalid_argument);
  EXPECT_THROW(CalibrationOptions().threshold(0).validate(), std::invalid_argument);
  EXPECT_THROW(CalibrationOptions().normalizer("value-space").validate(), std::invalid_argument);
  EXPECT_THROW(CalibrationOptions().return_steps(0).validate(), std::invalid_argument);
  EXPECT_THROW(CalibrationOptions().bins(0).validate(), std::invalid_argument);
  try {
    CalibrationOptions().normalizer("running").validate();
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("normalizer = running"), std::string::npos) << e.what();
  }
  at::Generator g = make_generator(0);
  EXPECT_THROW(calibrate(ModelAccess{}, [] { return std::make_unique<DriftEnv>(); }, CalibrationOptions(), g), std::logic_error);
  // Two start states are too few for a rank correlation.
  const RolloutModels models = drift_models();
  const ReplayBuffer replay = drift_replay({1, 2});
  const Rollout rollout(RolloutOptions().particles(kK));
  EXPECT_THROW(calibrate(ModelAccess{&models, &rollout, &replay, kGamma}, [] { return std::make_unique<DriftEnv>(); },
                         CalibrationOptions(), g),
               std::invalid_argument);
}

}  // namespace
}  // namespace ar
