// V-learning (Algorithm 3): targets, determinism, and a small learning check.
#include "agents/vlearning.h"
#include "envs/cartpole.h"
#include "envs/termination.h"
#include "framework/loop.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <limits>
#include <numeric>

namespace ar {
namespace {

VLearningConfig small_config(const std::string& strategy) {
  VLearningConfig c;
  c.rollout = rollout_options_from_label(strategy);
  return c;
}

std::unique_ptr<VLearningAgent> make_agent(const VLearningConfig& c, uint64_t seed, const Env& env) {
  return std::make_unique<VLearningAgent>(c, env.observation_space(), env.action_space(), cartpole_terminal,
                                          RunRngs(seed));
}

// Q(s, a) = r + gamma E[V(s')] (1 - terminal(s')) with V = 5 everywhere and an env whose every
// state is terminal: the zeroing follows terminal_aware_q and the rollout's termination test.
TEST(VLearning, TerminalAwareQAndRolloutTerminationSwitchTheZeroingAtTerminalStates) {
  CartPole env;
  const TerminationFn always = [](const torch::Tensor& s) { return torch::ones({s.size(0)}, torch::kBool); };
  const auto q_for = [&](bool aware, const std::string& termination) {
    VLearningConfig c = small_config("none");
    c.terminal_aware_q = aware;
    c.rollout.termination(termination);
    VLearningAgent agent(c, env.observation_space(), env.action_space(), always, RunRngs(0));
    torch::NoGradGuard g;
    const Mlp& net = agent.value()->net();
    net->weight(net->num_linear_layers() - 1).zero_();
    net->bias(net->num_linear_layers() - 1).fill_(5.0f);
    return agent.q_values(torch::zeros({3, 4}));
  };
  const float g5 = 0.99f * 5.0f;
  const torch::Tensor aware = q_for(true, "known"), unaware = q_for(false, "known");
  EXPECT_TRUE(torch::allclose(unaware - aware, torch::full({3, 2}, g5))) << unaware - aware;
  // Never terminal: nothing is zeroed however aware Q is.
  EXPECT_TRUE(torch::allclose(q_for(true, "none"), unaware));
}

TEST(VLearning, ValueTargetsDoNotBootstrapPastTerminalStates) {
  CartPole env;
  auto agent = make_agent(small_config("none"), 0, env);
  {
    // V(s) = 5 everywhere: zero output weights, bias 5 (exact whatever the dropout masks).
    torch::NoGradGuard g;
    const Mlp& net = agent->value()->net();
    net->weight(net->num_linear_layers() - 1).zero_();
    net->bias(net->num_linear_layers() - 1).fill_(5.0f);
  }
  const torch::Tensor y = agent->value_targets(torch::tensor({1.0f, 1.0f, 0.5f}), torch::zeros({3, 4}),
                                               torch::tensor({false, true, false}));
  const float g = static_cast<float>(agent->config().gamma);
  EXPECT_TRUE(torch::allclose(y, torch::tensor({1.0f + g * 5.0f, 1.0f, 0.5f + g * 5.0f})));
}

TEST(VLearning, QValuesAreRewardPlusDiscountedValueOfThePredictedNextState) {
  CartPole env;
  VLearningConfig c = small_config("none");
  c.dropout = 0.0;  // deterministic f and V: Q is exactly r + gamma V(f(s, a))
  auto agent = make_agent(c, 1, env);
  const torch::Tensor s = torch::tensor({{0.01f, 0.0f, 0.02f, 0.0f}, {0.0f, 0.1f, -0.03f, 0.2f}});
  const torch::Tensor q = agent->q_values(s);
  ASSERT_EQ(q.sizes(), torch::IntArrayRef({2, 2}));
  for (int64_t a = 0; a < 2; ++a) {
    const torch::Tensor enc = one_hot_actions(torch::full({2}, a, torch::kLong), 2);
    const torch::Tensor s2 = agent->dynamics().predict(s, enc);
    const torch::Tensor expected = agent->reward_model()->predict(s, enc, s2) + c.gamma * agent->value()->predict(s2);
    EXPECT_TRUE(torch::allclose(q.select(1, a), expected, 1e-5, 1e-6)) << "action " << a;
  }
  EXPECT_TRUE(torch::equal(agent->greedy(s), q.argmax(1)));
  // A predicted terminal next state contributes no value.
  const torch::Tensor far = torch::tensor({{2.45f, 0.0f, 0.0f, 0.0f}});
  const torch::Tensor qf = agent->q_values(far);
  const torch::Tensor enc = one_hot_actions(torch::zeros({1}, torch::kLong), 2);
  const torch::Tensor s2 = agent->dynamics().predict(far, enc);
  if (cartpole_terminal(s2).item<bool>()) {
    EXPECT_NEAR(qf[0][0].item<float>(), agent->reward_model()->predict(far, enc, s2).item<float>(), 1e-6);
  }
}

TEST(VLearning, EpsilonDecaysPerEpisode) {
  CartPole env;
  auto agent = make_agent(small_config("none"), 0, env);
  agent->begin_episode(0);
  EXPECT_DOUBLE_EQ(agent->epsilon(), 1.0);
  agent->begin_episode(10);
  EXPECT_NEAR(agent->epsilon(), std::pow(0.95, 10), 1e-12);
  agent->begin_episode(1000);
  EXPECT_DOUBLE_EQ(agent->epsilon(), 0.01);
}

TEST(VLearning, ASeededRunIsDeterministicForEveryStrategy) {
  for (const std::string strategy : {"none", "fixed2", "adaptive", "adaptive-unnorm", "steve"}) {
    std::vector<double> returns[2], horizons[2];
    torch::Tensor weights[2];
    for (int run = 0; run < 2; ++run) {
      CartPole env;
      auto agent = make_agent(small_config(strategy), 42, env);
      const auto metrics = train(env, *agent, LoopOptions().episodes(50).max_steps(100).env_seed(RunRngs(42).env_seed));
      for (const auto& m : metrics) {
        returns[run].push_back(m.return_);
        horizons[run].push_back(std::isnan(m.mean_horizon) ? -1.0 : m.mean_horizon);
      }
      weights[run] = agent->value()->net()->weight(1).clone();
    }
    EXPECT_EQ(returns[0], returns[1]) << strategy;
    EXPECT_EQ(horizons[0], horizons[1]) << strategy;
    EXPECT_TRUE(torch::equal(weights[0], weights[1])) << strategy;
  }
}

TEST(VLearning, AValueEnsembleRunIsDeterministicAndFeedsTheRollout) {
  std::vector<double> returns[2];
  for (int run = 0; run < 2; ++run) {
    CartPole env;
    VLearningConfig c = small_config("adaptive");
    c.value_uncertainty = "ensemble:e=3";
    auto agent = make_agent(c, 7, env);
    EXPECT_EQ(agent->value_source().label(), "ensemble:e=3");
    for (const auto& m : train(env, *agent, LoopOptions().episodes(8).max_steps(60).env_seed(7))) {
      returns[run].push_back(m.return_);
    }
    // The rollout's value samples are the members' predictions (member k mod 3).
    const torch::Tensor s = torch::randn({5, 4});
    const torch::Tensor v = agent->rollout_models().value_samples(s, 6);
    const auto members = agent->value_source().networks();
    for (int64_t k = 0; k < 6; ++k) EXPECT_TRUE(torch::equal(v[k], members[static_cast<size_t>(k % 3)]->predict(s)));
  }
  EXPECT_EQ(returns[0], returns[1]);
  VLearningConfig bad = small_config("none");
  bad.value_uncertainty = "ensemble:e=0";
  EXPECT_THROW(bad.validate(), std::invalid_argument);
}

TEST(VLearning, AConfigurationTooLargeForMemoryIsRefusedWithTheEstimate) {
  CartPole env;
  VLearningConfig c = small_config("adaptive");
  c.rollout.particles(1000000000);
  try {
    make_agent(c, 0, env);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("GiB (K = 1000000000"), std::string::npos) << e.what();
  }
  VLearningConfig wide = small_config("none");
  wide.value_hidden = 1 << 20;
  EXPECT_THROW(make_agent(wide, 0, env), std::invalid_argument);
  VLearningConfig lr = small_config("none");
  lr.lr = std::numeric_limits<double>::infinity();
  EXPECT_THROW(lr.validate(), std::invalid_argument);
  lr.lr = 1e3;
  EXPECT_THROW(lr.validate(), std::invalid_argument);
}

TEST(VLearning, RolloutStrategiesProduceTheirHorizons) {
  for (const std::string strategy : {"fixed3", "steve", "adaptive-unnorm"}) {
    CartPole env;
    auto agent = make_agent(small_config(strategy), 3, env);
    const auto metrics = train(env, *agent, LoopOptions().episodes(20).max_steps(80));
    double horizon = 0;
    int n = 0;
    for (const auto& m : metrics) {
      if (std::isfinite(m.mean_horizon)) horizon += m.mean_horizon, ++n;
    }
    ASSERT_GT(n, 0) << strategy;
    horizon /= n;
    if (strategy == "fixed3" || strategy == "steve") {
      // Exactly 3 unless a predicted terminal state ends a rollout first (steve: h = 3 by default).
      EXPECT_LE(horizon, 3.0);
      EXPECT_GT(horizon, 2.0);
    } else {
      EXPECT_GT(horizon, 0.0);
      EXPECT_LE(horizon, 20.0);
    }
  }
}

TEST(VLearningConfig, EachBadFieldIsNamed) {
  auto rejected = [](VLearningConfig c, const std::string& fragment) {
    try {
      c.validate();
      ADD_FAILURE() << fragment;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  VLearningConfig c;
  c.batch = 0;
  rejected(c, "batch = 0");
  c = {};
  c.gamma = 1.5;
  rejected(c, "gamma = 1.5");
  c = {};
  c.eps_decay = 0;
  rejected(c, "eps_decay = 0");
  c = {};
  c.dropout = 1;
  rejected(c, "dropout = 1");
  c = {};
  c.rollout.particles(1);
  rejected(c, "particles = 1");
}

}  // namespace
}  // namespace ar
