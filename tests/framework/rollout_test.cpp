// The rollout component: analytic dummy models with closed-form answers first, then the real
// MC-dropout models.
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

// State (counter, x, level). f: counter + 1 exactly (every particle agrees), x_k =
// sqrt(counter + 1) * z_k so the particle variance of x at step t is exactly t + 1, level
// copied. V samples at s: sqrt(level) * z_k, variance exactly `level`. Policy: action 1.
// Reward: the next counter. `calls` records the level column of every dynamics input.
struct LinearVarianceWorld {
  int64_t k;
  std::vector<torch::Tensor> calls;

  RolloutModels models() {
    RolloutModels m;
    m.policy = [](const torch::Tensor& s) { return torch::ones({s.size(0)}, torch::kLong); };
    m.encode_action = [](const torch::Tensor& a) { return one_hot_actions(a, 2); };
    m.sample_particles = [this](int64_t kk, at::Generator&) -> ParticleStep {
      const torch::Tensor pattern = unit_pattern(kk).unsqueeze(1);  // [K, 1]
      return [this, pattern](const torch::Tensor& p, const torch::Tensor& a, at::Generator&) {
        EXPECT_EQ(p.size(1), a.size(0));
        calls.push_back(p.select(2, 2)[0].clone());
        torch::Tensor out = p.clone();
        const torch::Tensor counter = p.select(2, 0) + 1;  // [K, n]
        out.select(2, 0).copy_(counter);
        out.select(2, 1).copy_(counter.sqrt() * pattern);  // [K, n] * [K, 1]
        return out;
      };
    };
    m.reward = [](const torch::Tensor&, const torch::Tensor&, const torch::Tensor& s2) { return s2.select(1, 0); };
    m.value_samples = [](const torch::Tensor& s, int64_t kk) {
      return s.select(1, 2).sqrt().unsqueeze(0) * unit_pattern(kk).unsqueeze(1);  // [K, n]
    };
    m.terminal = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kBool); };
    return m;
  }
};

torch::Tensor starts(const std::vector<float>& levels) { return fakes::level_starts(levels); }

RolloutOptions adaptive(std::string norm, int64_t k, int64_t cap = 20) {
  return RolloutOptions().strategy(norm == "none" ? "adaptive-unnorm" : "adaptive").particles(k).max_horizon(cap);
}

// s' = s + (2a - 1) on every coordinate with zero variance: fixed(H) gives s0 + t after t steps.
RolloutModels shift_world(int64_t action) {
  RolloutModels m;
  m.policy = [action](const torch::Tensor& s) { return torch::full({s.size(0)}, action, torch::kLong); };
  m.encode_action = [](const torch::Tensor& a) { return one_hot_actions(a, 2); };
  m.sample_particles = [](int64_t k, at::Generator& g) -> ParticleStep {
    torch::rand({k, 1}, g);  // draws like a mask would
    return [](const torch::Tensor& p, const torch::Tensor& a, at::Generator&) {
      return p + (a.select(1, 1) - a.select(1, 0)).view({1, -1, 1});
    };
  };
  m.reward = [](const torch::Tensor& s, const torch::Tensor&, const torch::Tensor& s2) { return (s2 - s).sum(1); };
  m.value_samples = [](const torch::Tensor& s, int64_t k) { return torch::zeros({k, s.size(0)}); };
  m.terminal = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kBool); };
  return m;
}

TEST(FixedRollout, GivesExactlyHStepsAndTheClosedFormStatesOverAGridOfKAndH) {
  at::Generator g = make_generator(0);
  const torch::Tensor s0 = torch::tensor({{0.5f, -1.0f}, {2.0f, 3.0f}, {-4.0f, 0.25f}});
  for (int64_t k : {2, 5, 10}) {
    for (int64_t h : {1, 2, 3, 5, 10}) {
      Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(h)).particles(k));
      const RolloutResult r = rollout.run(s0, {}, shift_world(1), g);
      ASSERT_EQ(r.size(), 3 * h) << "K " << k << " H " << h;
      EXPECT_TRUE(torch::equal(r.horizon, torch::full({3}, h, torch::kLong)));
      for (int64_t m = 0; m < r.size(); ++m) {
        const int64_t b = r.start_index[m].item<int64_t>(), t = r.step[m].item<int64_t>();
        EXPECT_TRUE(torch::equal(r.states[m], s0[b] + t));
        EXPECT_TRUE(torch::equal(r.next_states[m], s0[b] + t + 1));
        EXPECT_FLOAT_EQ(r.rewards[m].item<float>(), 2.0f);
        EXPECT_EQ(r.actions[m].item<int64_t>(), 1);
      }
      EXPECT_FALSE(r.terminal.any().item<bool>());
      // Fixed H needs no value variance: nothing recorded.
      EXPECT_TRUE(torch::isnan(r.value_error).all().item<bool>());
    }
  }
}

TEST(FixedRollout, ActionsSteerTheClosedForm) {
  at::Generator g = make_generator(0);
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(4)));
  const RolloutResult r = rollout.run(torch::zeros({1, 2}), {}, shift_world(0), g);
  EXPECT_TRUE(torch::equal(r.next_states.select(1, 0), torch::tensor({-1.f, -2.f, -3.f, -4.f})));
}

TEST(NoRollout, ReturnsNoTransitions) {
  at::Generator g = make_generator(0);
  Rollout rollout(RolloutOptions().strategy("none"));
  const RolloutResult r = rollout.run(torch::zeros({4, 2}), {}, shift_world(1), g);
  EXPECT_EQ(r.size(), 0);
  EXPECT_EQ(r.states.sizes(), torch::IntArrayRef({0, 2}));
  EXPECT_TRUE(torch::equal(r.horizon, torch::zeros({4}, torch::kLong)));
}

TEST(AdaptiveRollout, StopsExactlyWhenTheLinearlyGrowingModelVarianceExceedsTheValueVariance) {
  // Model variance at step t is t + 1; the test fires at the first t with t + 1 > level, and
  // that transition is not kept: horizon = number of t with t + 1 <= level.
  at::Generator g = make_generator(0);
  for (int64_t k : {2, 5, 10}) {
    for (float level : {0.5f, 1.5f, 2.5f, 7.5f}) {
      LinearVarianceWorld w{k, {}};
      Rollout rollout(adaptive("none", k));
      const RolloutResult r = rollout.run(starts({level}), {}, w.models(), g);
      const int64_t expected = static_cast<int64_t>(std::floor(level));
      EXPECT_EQ(r.horizon[0].item<int64_t>(), expected) << "K " << k << " level " << level;
      EXPECT_EQ(r.size(), expected);
      // The rollout evaluated the step that fired, then stopped: expected + 1 dynamics calls.
      EXPECT_EQ(static_cast<int64_t>(w.calls.size()), expected + 1);
    }
  }
}

TEST(AdaptiveRollout, StopsPerStartStateAndNeverStepsAFinishedRow) {
  at::Generator g = make_generator(0);
  LinearVarianceWorld w{10, {}};
  Rollout rollout(adaptive("none", 10, /*cap=*/20));
  const std::vector<float> levels = {2.5f, 0.5f, 30.5f, 4.5f};
  const RolloutResult r = rollout.run(starts(levels), {}, w.models(), g);
  EXPECT_TRUE(torch::equal(r.horizon, torch::tensor({2, 0, 20, 4}, torch::kLong)));
  ASSERT_EQ(r.model_error.sizes(), torch::IntArrayRef({20, 4}));
  for (int64_t t = 0; t < 20; ++t) {
    for (int64_t b = 0; b < 4; ++b) {
      // A row is evaluated up to and including the step that stops it.
      const bool evaluated = t <= r.horizon[b].item<int64_t>() && (b == 2 || t <= std::floor(levels[b]));
      if (evaluated) {
        EXPECT_NEAR(r.model_error[t][b].item<float>(), t + 1.0f, 1e-4) << t << "," << b;
        EXPECT_NEAR(r.value_error[t][b].item<float>(), levels[b], 1e-4) << t << "," << b;
      } else {
        EXPECT_TRUE(std::isnan(r.model_error[t][b].item<float>())) << t << "," << b;
      }
    }
  }
  // Compaction: at step t the dynamics saw exactly the rows still running.
  ASSERT_EQ(w.calls.size(), 20u);
  for (size_t t = 0; t < w.calls.size(); ++t) {
    int64_t running = 0;
    for (float l : levels) running += (l == 30.5f) || (static_cast<float>(t) <= std::floor(l));
    EXPECT_EQ(w.calls[t].size(0), running) << "step " << t;
  }
  // Kept transitions carry their start row and step.
  EXPECT_EQ(r.size(), 26);
  EXPECT_TRUE(torch::equal(r.start_index.eq(1).sum(), torch::tensor(0, torch::kLong)));
}

TEST(AdaptiveRollout, ReplayNormalizationRescalesBothSidesOfTheTest) {
  // Divide model variance by 4 in the noisy dimension and value variance by 2: the test fires
  // when (t + 1) / 4 > level / 2, i.e. at t + 1 > 2 level. Levels keep both rules off a tie,
  // where float rounding of the two variances would decide.
  at::Generator g = make_generator(0);
  LinearVarianceWorld w{10, {}};
  auto norm = std::make_unique<ReplayNormalization>(100, 16);
  norm->set(torch::tensor({1.0f, 4.0f, 1.0f}), 2.0);
  Rollout replay_norm(adaptive("replay", 10), std::make_unique<AdaptiveHorizon>(20), std::move(norm));
  Rollout raw(adaptive("none", 10));
  const torch::Tensor s = starts({2.6f, 1.6f});
  EXPECT_TRUE(torch::equal(replay_norm.run(s, {}, w.models(), g).horizon, torch::tensor({5, 3}, torch::kLong)));
  EXPECT_TRUE(torch::equal(raw.run(s, {}, w.models(), g).horizon, torch::tensor({2, 1}, torch::kLong)));
  // The recorded errors are the normalized ones.
  const RolloutResult r = replay_norm.run(s, {}, w.models(), g);
  EXPECT_NEAR(r.model_error[1][0].item<float>(), 2.0f / 4.0f, 1e-5);
  EXPECT_NEAR(r.value_error[0][0].item<float>(), 2.6f / 2.0f, 1e-5);
}

TEST(AdaptiveRollout, IsCappedAtTheMaximumHorizon) {
  at::Generator g = make_generator(0);
  LinearVarianceWorld w{4, {}};
  Rollout rollout(adaptive("none", 4, /*cap=*/7));
  const RolloutResult r = rollout.run(starts({1000.f}), {}, w.models(), g);
  EXPECT_EQ(r.horizon[0].item<int64_t>(), 7);
  EXPECT_EQ(r.model_error.size(0), 7);
}

TEST(Rollout, APredictedTerminalStateEndsTheTrajectoryAndIsKeptAndMarked) {
  at::Generator g = make_generator(0);
  RolloutModels m = shift_world(1);
  m.terminal = [](const torch::Tensor& s) { return s.select(1, 0).ge(3.0f); };
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(10)));
  const RolloutResult r = rollout.run(torch::tensor({{0.f, 0.f}, {1.5f, 0.f}}), {}, m, g);
  // Row 0: 0 -> 1 -> 2 -> 3 (terminal at the third step). Row 1: 1.5 -> 2.5 -> 3.5 (second).
  EXPECT_TRUE(torch::equal(r.horizon, torch::tensor({3, 2}, torch::kLong)));
  for (int64_t i = 0; i < r.size(); ++i) {
    const bool last = r.next_states[i][0].item<float>() >= 3.0f;
    EXPECT_EQ(r.terminal[i].item<bool>(), last);
  }
  EXPECT_EQ(r.terminal.sum().item<int64_t>(), 2);
}

TEST(Rollout, InactiveStartRowsAreNeverStepped) {
  at::Generator g = make_generator(0);
  LinearVarianceWorld w{4, {}};
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(3)).particles(4));
  const RolloutResult r = rollout.run(starts({1.f, 2.f, 3.f}), torch::tensor({true, false, true}), w.models(), g);
  EXPECT_TRUE(torch::equal(r.horizon, torch::tensor({3, 0, 3}, torch::kLong)));
  for (const torch::Tensor& c : w.calls) EXPECT_FALSE(c.eq(2.f).any().item<bool>());
}

// The real models: f with MC dropout, r, and V samples.
struct RealWorld {
  DynamicsModel f{nullptr};
  RewardModel r{nullptr};
  ValueModel v{nullptr};
  at::Generator vgen = make_generator(77);
  explicit RealWorld(uint64_t seed) {
    at::Generator g = make_generator(seed);
    f = DynamicsModel(DynamicsModelOptions(4, 2).dropout(0.3).hidden(16), g);
    r = RewardModel(RewardModelOptions(4, 2), g);
    v = ValueModel(ValueModelOptions(4).hidden(32).dropout(0.1), g);
  }
  RolloutModels models(const DropoutMasks* fixed_masks = nullptr) {
    RolloutModels m = model_callbacks(f, r, 2);
    m.policy = [](const torch::Tensor& s) { return s.select(1, 2).gt(0).to(torch::kLong); };
    m.value_samples = [this](const torch::Tensor& s, int64_t k) { return v->samples(s, k, vgen); };
    m.terminal = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kBool); };
    if (fixed_masks != nullptr) {
      m.sample_particles = fixed_mask_particles(f, *fixed_masks);
    }
    return m;
  }
};

TEST(Rollout, BatchedRolloutEqualsBSeparateRolloutsWithTheSameMasks) {
  RealWorld w(1);
  at::Generator g = make_generator(3);
  const DropoutMasks masks = w.f->sample_masks(10, g);
  const torch::Tensor s0 = torch::randn({6, 4}, g) * 0.05;
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(5)).particles(10).resample(false));
  const RolloutResult batched = rollout.run(s0, {}, w.models(&masks), g);
  ASSERT_EQ(batched.size(), 30);
  for (int64_t b = 0; b < 6; ++b) {
    const RolloutResult one = rollout.run(s0.narrow(0, b, 1), {}, w.models(&masks), g);
    const torch::Tensor rows = batched.start_index.eq(b).nonzero().squeeze(1);
    ASSERT_EQ(rows.size(0), one.size());
    EXPECT_TRUE(torch::allclose(batched.next_states.index_select(0, rows), one.next_states, 1e-5, 1e-6)) << b;
    EXPECT_TRUE(torch::allclose(batched.rewards.index_select(0, rows), one.rewards, 1e-5, 1e-6)) << b;
    EXPECT_TRUE(torch::equal(batched.actions.index_select(0, rows), one.actions)) << b;
  }
}

TEST(Rollout, ARowsTrajectoryDoesNotDependOnTheOtherRows) {
  // With resampling on, row 0 sees the same noise whatever rows 1..3 do (here: stop at once).
  RealWorld w(2);
  at::Generator g0 = make_generator(5);
  const torch::Tensor s0 = torch::randn({4, 4}, g0) * 0.05;
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(6)).particles(10));
  at::Generator ga = make_generator(9), gb = make_generator(9);
  const RolloutResult all = rollout.run(s0, {}, w.models(), ga);
  const RolloutResult first_only = rollout.run(s0, torch::tensor({true, false, false, false}), w.models(), gb);
  const torch::Tensor rows = all.start_index.eq(0).nonzero().squeeze(1);
  EXPECT_TRUE(torch::allclose(all.next_states.index_select(0, rows), first_only.next_states, 1e-5, 1e-6));
}

TEST(Rollout, SameGeneratorSeedGivesIdenticalResults) {
  RealWorld w1(4), w2(4);
  const torch::Tensor s0 = torch::full({5, 4}, 0.02f);
  Rollout rollout(adaptive("none", 10));
  at::Generator g1 = make_generator(11), g2 = make_generator(11);
  const RolloutResult a = rollout.run(s0, {}, w1.models(), g1);
  const RolloutResult b = rollout.run(s0, {}, w2.models(), g2);
  EXPECT_TRUE(torch::equal(a.horizon, b.horizon));
  EXPECT_TRUE(torch::equal(a.next_states, b.next_states));
  EXPECT_TRUE(torch::equal(a.model_error.nan_to_num(-1), b.model_error.nan_to_num(-1)));
}

TEST(Rollout, AnObserverSeesEveryStepOfTheActiveRowsAndChangesNothing) {
  // Levels 1.5 and 3.5: the test fires at t = 1 and t = 3 (variance t + 1 > level).
  const int64_t k = 5;
  LinearVarianceWorld w1{k, {}}, w2{k, {}};
  Rollout rollout(adaptive("none", k));
  at::Generator g1 = make_generator(3), g2 = make_generator(3);
  const RolloutResult plain = rollout.run(starts({1.5f, 3.5f}), {}, w1.models(), g1);
  std::vector<RolloutStepView> seen;
  const RolloutResult observed = rollout.run(starts({1.5f, 3.5f}), {}, w2.models(), g2,
                                             [&](const RolloutStepView& v) { seen.push_back(v); });
  EXPECT_TRUE(torch::equal(plain.next_states, observed.next_states));
  EXPECT_TRUE(torch::equal(plain.horizon, observed.horizon));
  EXPECT_TRUE(torch::equal(g1.get_state(), g2.get_state())) << "the observer drew from the generator";
  ASSERT_EQ(seen.size(), 4u);  // t = 0, 1 for both rows; t = 2, 3 for row 1 only
  const std::vector<std::vector<int64_t>> rows = {{0, 1}, {0, 1}, {1}, {1}};
  for (size_t t = 0; t < seen.size(); ++t) {
    const RolloutStepView& v = seen[t];
    EXPECT_EQ(v.step, static_cast<int64_t>(t));
    EXPECT_TRUE(torch::equal(v.rows, torch::tensor(rows[t], torch::kLong))) << t;
    const auto n = static_cast<int64_t>(rows[t].size());
    EXPECT_EQ(v.particles.sizes(), (std::vector<int64_t>{k, n, 3}));
    EXPECT_EQ(v.mean.sizes(), (std::vector<int64_t>{n, 3}));
    // The closed form: x's variance over the particles is t + 1, the value variance the level.
    EXPECT_NEAR(v.var[0][1].item<float>(), static_cast<float>(t + 1), 1e-4) << t;
    EXPECT_NEAR(v.value_var[n - 1].item<float>(), 3.5f, 1e-4) << t;
    EXPECT_EQ(v.stop[0].item<bool>(), (rows[t][0] == 0 && t == 1) || (rows[t][0] == 1 && t == 3)) << t;
  }
}

TEST(Rollout, ParticlesSpreadWithDropoutAndStayTogetherWithout) {
  RealWorld w(6);
  at::Generator g = make_generator(1);
  const torch::Tensor s0 = torch::zeros({3, 4});
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(4)).record_errors(true));
  const RolloutResult spread = rollout.run(s0, {}, w.models(), g);
  EXPECT_GT(spread.model_error.min().item<float>(), 0.0f);
  at::Generator gi = make_generator(1);
  DynamicsModel det(DynamicsModelOptions(4, 2).dropout(0.0), gi);
  RolloutModels m = w.models();
  const RolloutModels det_models = model_callbacks(det, w.r, 2);
  m.sample_particles = det_models.sample_particles;
  const RolloutResult together = rollout.run(s0, {}, m, g);
  EXPECT_LT(together.model_error.max().item<float>(), 1e-10f);
}

TEST(ReplayNormalization, RefreshesFromReplayStatisticsEveryMSteps) {
  ReplayBuffer replay(ReplayOptions(2).capacity(100));
  for (int i = 0; i < 50; ++i) {
    replay.add((Eigen::VectorXf(2) << i, 2.0f * i).finished(), 0, 0, Eigen::VectorXf::Zero(2), false, false);
  }
  // E[V(s)] = s_0 exactly (zero-variance samples), so the value divisor is the variance of the
  // sampled first coordinates.
  auto value = [](const torch::Tensor& s, int64_t k) { return s.select(1, 0).unsqueeze(0).expand({k, s.size(0)}); };
  ReplayNormalization norm(/*every=*/10, /*sample_size=*/64);
  at::Generator g = make_generator(3);
  at::Generator twin = g.clone();
  norm.on_env_step(1, replay, value, 5, g);
  EXPECT_EQ(norm.refreshes(), 1);
  EXPECT_TRUE(torch::allclose(norm.state_variance(), replay.state_variance()));
  const torch::Tensor sampled = replay.sample_states(64, twin).select(1, 0);
  EXPECT_NEAR(norm.value_variance(), torch::var(sampled, false).item<double>(), 1e-3);
  for (int64_t step = 2; step <= 10; ++step) norm.on_env_step(step, replay, value, 5, g);
  EXPECT_EQ(norm.refreshes(), 1);
  norm.on_env_step(11, replay, value, 5, g);
  EXPECT_EQ(norm.refreshes(), 2);
  // Hand-made divisors.
  norm.set(torch::tensor({2.0f, 0.0f}), 0.5);
  EXPECT_TRUE(torch::allclose(norm.model(torch::tensor({{4.0f, 1e-8f}})), torch::tensor({{2.0f, 1.0f}})));
  EXPECT_TRUE(torch::allclose(norm.value(torch::tensor({1.0f})), torch::tensor({2.0f})));
}

TEST(RolloutOptions, LabelsRoundTripAndBadValuesAreNamed) {
  for (const std::string label : {"none", "fixed1", "fixed10", "adaptive", "adaptive-unnorm"}) {
    EXPECT_EQ(rollout_options_from_label(label).label(), label);
  }
  for (const std::string bad : {"fixed", "fixed0", "fixedx", "adaptive-raw", ""}) {
    try {
      rollout_options_from_label(bad);
      FAIL() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("'" + bad + "'"), std::string::npos) << e.what();
    }
  }
  auto rejected = [](const RolloutOptions& o, const std::string& fragment) {
    try {
      o.validate();
      ADD_FAILURE() << fragment;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  rejected(RolloutOptions().particles(1), "particles = 1");
  rejected(RolloutOptions().strategy("fixed0"), "h = '0'");
  rejected(RolloutOptions().max_horizon(0), "max_horizon = 0");
  rejected(RolloutOptions().strategy("adaptive:norm=minmax"), "norm = 'minmax'");
  rejected(RolloutOptions().normalize_every(0), "normalize_every = 0");
  rejected(RolloutOptions().normalize_samples(1), "normalize_samples = 1");
}

TEST(Rollout, BadInputsAreRejected) {
  at::Generator g = make_generator(0);
  Rollout rollout(RolloutOptions().strategy("fixed" + std::to_string(2)));
  EXPECT_THROW(rollout.run(torch::zeros({3}), {}, shift_world(1), g), std::invalid_argument);
  EXPECT_THROW(rollout.run(torch::zeros({3, 2}), torch::ones({2}, torch::kBool), shift_world(1), g),
               std::invalid_argument);
  RolloutModels m = shift_world(1);
  m.reward = nullptr;
  try {
    rollout.run(torch::zeros({3, 2}), {}, m, g);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'reward'"), std::string::npos);
  }
}

}  // namespace
}  // namespace ar
