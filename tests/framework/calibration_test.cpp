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
#include <limits>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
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

// State (x, level). The true env: x' = x + 1, level kept, reward 1, limit 30; terminal once x >= end.
class DriftEnv final : public Env {
 public:
  explicit DriftEnv(double end = std::numeric_limits<double>::infinity()) : end_(end) {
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
    r.terminated = s_[0] >= end_;
    return r;
  }

 private:
  double end_;
  ObservationSpace obs_;
  ActionSpace actions_;
  Eigen::VectorXd s_ = Eigen::Vector2d(0, 1);
};

// The models: particle k steps x by 1 + level * (b + sigma z_k) (z: mean 0, variance 1 exactly), so
// without resampling the particle mean after h steps is off by h level b and its variance is
// (h level sigma)^2; the level is exact. V: mean m, variance w exactly.
constexpr double kB = 0.2, kSigma = 0.1, kM = 5.0, kW = 0.1, kGamma = 0.9;
constexpr int64_t kK = 4;

// b, sigma as above; the model predicts a terminal state once the mean x reaches `end`.
RolloutModels drift_models(double b = kB, double sigma = kSigma, double end = std::numeric_limits<double>::infinity()) {
  RolloutModels m;
  m.policy = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kLong); };
  m.encode_action = [](const torch::Tensor& a) { return one_hot_actions(a, 2); };
  m.sample_particles = [b, sigma](int64_t k, at::Generator&) -> ParticleStep {
    const torch::Tensor z = fakes::unit_pattern(k).unsqueeze(1);  // [K, 1]
    return [z, b, sigma](const torch::Tensor& p, const torch::Tensor&, at::Generator&) {
      torch::Tensor out = p.clone();
      out.select(2, 0).add_(1 + p.select(2, 1) * (b + sigma * z));
      return out;
    };
  };
  m.reward = [](const torch::Tensor& s, const torch::Tensor&, const torch::Tensor&) { return torch::ones({s.size(0)}); };
  m.value_samples = [](const torch::Tensor& s, int64_t k) {
    return kM + std::sqrt(kW) * fakes::unit_pattern(k).unsqueeze(1).expand({k, s.size(0)});
  };
  m.terminal = [end](const torch::Tensor& s) { return s.select(1, 0) >= end; };
  return m;
}

// A replay of transitions (x_i - 1, level_i) -> (x_i, level_i): the start states are the next
// states (x_i, level_i); x_i = i + 1 unless given.
ReplayBuffer drift_replay(const std::vector<float>& levels, std::vector<float> x = {}) {
  ReplayBuffer replay(ReplayOptions(2).capacity(100));
  for (size_t i = 0; i < levels.size(); ++i) {
    const float xi = x.empty() ? static_cast<float>(i) + 1 : x[i];
    replay.add(Eigen::Vector2f(xi - 1, levels[i]), 0, 1.0, Eigen::Vector2f(xi, levels[i]), false, false);
  }
  return replay;
}

// The result's row whose start state has level `level` (each level once in these tests).
const CalibrationRow& row_at_level(const CalibrationResult& r, float level) {
  for (const CalibrationRow& row : r.rows) {
    if (row.start.size() == 2 && row.start[1] == level) return row;
  }
  throw std::runtime_error("no row with level " + std::to_string(level));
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
  // Per row, keyed by its start state: the test keeps the steps before the first h with
  // (h l sigma)^2 > w, the oracle those before the first with (h l b)^2 > w.
  std::set<int64_t> rule_values, oracle_values;
  for (const float l : levels) {
    int64_t hr = h_max, ho = h_max;
    for (int64_t h = h_max; h >= 1; --h) {
      if (std::pow(h * l * kSigma, 2) > kW) hr = h - 1;
      if (std::pow(h * l * kB, 2) > kW) ho = h - 1;
    }
    const CalibrationRow& row = row_at_level(r, l);
    EXPECT_EQ(row.evaluated, h_max) << l;
    EXPECT_EQ(row.rule_horizon, hr) << "level " << l;
    EXPECT_EQ(row.oracle_horizon, ho) << "level " << l;
    rule_values.insert(hr), oracle_values.insert(ho);
  }
  EXPECT_NE(rule_values, oracle_values) << "the test and the oracle must differ for this test to discriminate";
  // The test's horizon is the paper's rule's: an adaptive rollout (raw variances, the same
  // models, no resampling) from the same start states keeps exactly as many transitions.
  torch::Tensor starts = torch::empty({static_cast<int64_t>(r.rows.size()), 2});
  for (size_t i = 0; i < r.rows.size(); ++i) {
    starts[static_cast<int64_t>(i)][0] = r.rows[i].start[0];
    starts[static_cast<int64_t>(i)][1] = r.rows[i].start[1];
  }
  Rollout adaptive(RolloutOptions().strategy("adaptive-unnorm").particles(kK).max_horizon(h_max).resample(false));
  at::Generator g2 = make_generator(5);
  const RolloutResult sim = adaptive.run(starts, {}, models, g2);
  for (size_t i = 0; i < r.rows.size(); ++i) {
    EXPECT_EQ(sim.horizon[static_cast<int64_t>(i)].item<int64_t>(), r.rows[i].rule_horizon) << "row " << i;
  }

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

TEST(Calibrate, ARowEndsWhereTheTrueEnvOrTheModelReachesATerminalStateAndUnjustifiedStopsCount) {
  // b = 0.1 < sigma = 0.2: the variance overstates the error by 4, so stops can be unjustified.
  // True env terminal at x >= 6, the model's at mean x >= 6.7 (mean x after h steps: x0 + h (1 + l b)).
  //   A (x0 1, level 5): model terminal first, at h 4 (true at 5); test fires at h 1 (justified).
  //   B (x0 3, level 0.5): true terminal first, at h 3 (model at 4); neither test fires.
  //   C (x0 2, level 1): true terminal first, at h 4 (model at 5); the test fires at h 2, where
  //   e = 0.04 <= w = 0.1 (unjustified); the oracle at h 4.
  const RolloutModels models = drift_models(0.1, 0.2, 6.7);
  const ReplayBuffer replay = drift_replay({5.0f, 0.5f, 1.0f}, {1, 3, 2});
  const Rollout agent_rollout(RolloutOptions().particles(kK));
  const ModelAccess access{&models, &agent_rollout, &replay, kGamma};
  at::Generator gen = make_generator(3);
  const CalibrationResult r = calibrate(access, [] { return std::make_unique<DriftEnv>(6.0); },
                                        CalibrationOptions().normalizer("none").horizon(6).resample(false).bootstrap(0), gen);
  ASSERT_EQ(r.steps.size(), 4u);
  EXPECT_EQ(r.steps[0].rows, 3);
  EXPECT_EQ(r.steps[2].rows, 3);
  EXPECT_EQ(r.steps[3].rows, 2);  // B ended at step 3
  const CalibrationRow &a = row_at_level(r, 5.0f), &b = row_at_level(r, 0.5f), &c = row_at_level(r, 1.0f);
  EXPECT_EQ(a.evaluated, 4);
  EXPECT_EQ(b.evaluated, 3);
  EXPECT_EQ(c.evaluated, 4);
  EXPECT_EQ(a.rule_horizon, 0);
  EXPECT_EQ(a.oracle_horizon, 0);
  EXPECT_EQ(b.rule_horizon, 3);
  EXPECT_EQ(b.oracle_horizon, 3);
  EXPECT_EQ(c.rule_horizon, 1);
  EXPECT_EQ(c.oracle_horizon, 3);
  EXPECT_EQ(r.steps[0].stops, 1);
  EXPECT_EQ(r.steps[0].stops_justified, 1);
  EXPECT_EQ(r.steps[1].stops, 1);
  EXPECT_EQ(r.steps[1].stops_justified, 0);
  EXPECT_EQ(r.steps[3].oracle_stops, 1);
  // The true returns end at the true terminal state: 6 - x0 rewards of 1.
  for (const auto& [row, steps] : {std::pair{&a, 5}, std::pair{&b, 3}, std::pair{&c, 4}}) {
    EXPECT_EQ(row->return_steps, steps);
    EXPECT_TRUE(row->return_terminated);
    EXPECT_NEAR(row->true_return, (1 - std::pow(kGamma, steps)) / (1 - kGamma), 1e-9);
  }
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
