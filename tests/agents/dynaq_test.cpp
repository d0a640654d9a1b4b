// Dyna-Q: targets on hand-made batches, target network, value samples, determinism.
#include "agents/dynaq.h"
#include "envs/cartpole.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/loop.h"
#include "models/training.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace ar {
namespace {

std::unique_ptr<DynaQAgent> make_dynaq(const std::string& strategy, uint64_t seed, const Env& env,
                                       const TerminationFn& terminal = cartpole_terminal,
                                       const std::string& q_uncertainty = "dropout") {
  DynaQConfig c;
  c.rollout = rollout_options_from_label(strategy);
  c.q_uncertainty = q_uncertainty;
  return std::make_unique<DynaQAgent>(c, env.observation_space(), env.action_space(), terminal, RunRngs(seed));
}

// Sets the last layer of a Q-network so that Q(s, a) = bias[a] for every s.
void make_constant(const Mlp& net, std::vector<float> values) {
  torch::NoGradGuard g;
  const size_t last = net->num_linear_layers() - 1;
  net->weight(last).zero_();
  net->bias(last).copy_(torch::tensor(values));
}

TEST(DynaQ, TargetsUseTheTargetNetworksMaxAndDoNotBootstrapPastTerminalStates) {
  CartPole env;
  auto agent = make_dynaq("none", 0, env);
  make_constant(agent->q_target(), {2.0f, 7.0f});
  make_constant(agent->q(), {100.0f, 100.0f});  // the online network must not be used
  const torch::Tensor y = agent->q_targets(torch::tensor({1.0f, 1.0f, -1.0f}), torch::zeros({3, 4}),
                                           torch::tensor({false, true, false}));
  EXPECT_TRUE(torch::allclose(y, torch::tensor({1.0f + 0.99f * 7.0f, 1.0f, -1.0f + 0.99f * 7.0f})));
}

TEST(DynaQ, OneTrainingStepMovesQOfTheTakenActionTowardTheTarget) {
  CartPole env;
  auto agent = make_dynaq("none", 1, env);
  make_constant(agent->q_target(), {0.0f, 0.0f});
  const torch::Tensor s = torch::zeros({8, 4});
  const torch::Tensor a = torch::tensor({1, 1, 1, 1, 1, 1, 1, 1}, torch::kLong);
  const torch::Tensor before = agent->q_values(s);
  for (int i = 0; i < 50; ++i) agent->train_q(s, a, torch::full({8}, 5.0f), s, torch::ones({8}, torch::kBool));
  const torch::Tensor after = agent->q_values(s);
  // Terminal targets are exactly r = 5: Q(s, 1) approaches 5.
  EXPECT_LT(std::abs(after[0][1].item<float>() - 5.0f), std::abs(before[0][1].item<float>() - 5.0f));
}

TEST(DynaQ, ValueSamplesAreMaxOverActionsPerMcSample) {
  CartPole env;
  auto agent = make_dynaq("none", 2, env);
  make_constant(agent->q(), {3.0f, -1.0f});
  const torch::Tensor v = agent->value_samples(torch::randn({5, 4}), 10);
  ASSERT_EQ(v.sizes(), torch::IntArrayRef({10, 5}));
  EXPECT_TRUE(torch::allclose(v, torch::full({10, 5}, 3.0f)));
}

TEST(DynaQ, AQEnsembleSamplesMemberKModEAndActsOnTheMembersMean) {
  CartPole env;
  DynaQConfig c;
  c.q_uncertainty = "ensemble:e=3";
  DynaQAgent agent(c, env.observation_space(), env.action_space(), cartpole_terminal, RunRngs(3));
  ASSERT_EQ(agent.members(), 3);
  for (size_t j = 0; j < 3; ++j) {
    make_constant(agent.q(j), {static_cast<float>(j), 10.0f - static_cast<float>(j)});
    make_constant(agent.q_target(j), {20.0f + static_cast<float>(j), 0.0f});
  }
  const torch::Tensor s = torch::randn({4, 4});
  const torch::Tensor v = agent.value_samples(s, 6);
  for (int64_t k = 0; k < 6; ++k) EXPECT_TRUE(torch::allclose(v[k], torch::full({4}, 10.0f - (k % 3)))) << k;
  EXPECT_TRUE(torch::allclose(agent.q_values(s), torch::tensor({1.0f, 9.0f}).expand({4, 2})));
  // STEVE's paired samples come from member k mod E's target network.
  const torch::Tensor pv = agent.rollout_models().paired_value_samples(torch::randn({6, 4, 4}));
  for (int64_t k = 0; k < 6; ++k) EXPECT_TRUE(torch::allclose(pv[k], torch::full({4}, 20.0f + (k % 3)))) << k;
  // Each member's target is its own target network's.
  const torch::Tensor y = agent.q_targets(torch::zeros({1}), torch::zeros({1, 4}), torch::tensor({false}), 2);
  EXPECT_NEAR(y[0].item<float>(), 0.99f * 22.0f, 1e-4);
}

TEST(DynaQ, EveryEnsembleMemberLearnsTowardItsTarget) {
  CartPole env;
  DynaQConfig c;
  c.q_uncertainty = "ensemble:e=2";
  DynaQAgent agent(c, env.observation_space(), env.action_space(), cartpole_terminal, RunRngs(4));
  const torch::Tensor s = torch::randn({16, 4});
  const torch::Tensor a = torch::ones({16}, torch::kLong);
  std::vector<float> before;
  for (size_t j = 0; j < 2; ++j) before.push_back(std::abs(agent.q(j)->forward(s)[0][1].item<float>() - 5.0f));
  for (int i = 0; i < 100; ++i) agent.train_q(s, a, torch::full({16}, 5.0f), s, torch::ones({16}, torch::kBool));
  for (size_t j = 0; j < 2; ++j) {
    EXPECT_LT(std::abs(agent.q(j)->forward(s)[0][1].item<float>() - 5.0f), 0.5f * before[j]) << j;
  }
  EXPECT_FALSE(torch::equal(agent.q(0)->weight(0), agent.q(1)->weight(0)));
}

TEST(DynaQ, HardUpdateCopiesTheOnlineNetwork) {
  CartPole env;
  auto agent = make_dynaq("none", 3, env);
  EXPECT_TRUE(torch::equal(agent->q()->weight(0), agent->q_target()->weight(0))) << "copied at construction";
  agent->train_q(torch::randn({4, 4}), torch::zeros({4}, torch::kLong), torch::ones({4}), torch::randn({4, 4}),
                 torch::zeros({4}, torch::kBool));
  EXPECT_FALSE(torch::equal(agent->q()->weight(0), agent->q_target()->weight(0)));
  Mlp target = agent->q_target();  // a handle to the same network
  hard_update(*target, *agent->q());
  EXPECT_TRUE(torch::equal(agent->q()->weight(0), agent->q_target()->weight(0)));
}

TEST(DynaQ, RunsEveryStrategyOnCartPoleAcrobotAndMountainCarDeterministically) {
  for (const std::string id : {"CartPole-v1", "Acrobot-v1", "MountainCar-v0"}) {
    for (const std::string strategy : {"none", "fixed2", "adaptive", "steve:h=2", "adaptive|ensemble:e=2"}) {
      std::vector<double> returns[2];
      torch::Tensor weights[2];
      for (int run = 0; run < 2; ++run) {
        std::unique_ptr<Env> env = make_env(id);
        // "rule|q source": the Q ensemble under the paper's rule.
        const size_t bar = strategy.find('|');
        auto agent = make_dynaq(strategy.substr(0, bar), 5, *env, termination_fn(id),
                                bar == std::string::npos ? "dropout" : strategy.substr(bar + 1));
        for (const auto& m : train(*env, *agent, LoopOptions().episodes(3).max_steps(60).env_seed(5)))
          returns[run].push_back(m.return_);
        weights[run] = agent->q()->weight(1).clone();
      }
      EXPECT_EQ(returns[0], returns[1]) << id << " " << strategy;
      EXPECT_TRUE(torch::equal(weights[0], weights[1])) << id << " " << strategy;
    }
  }
}

TEST(DynaQConfig, EachBadFieldIsNamed) {
  DynaQConfig c;
  c.target_update_every = 0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("DynaQConfig: target_update_every = 0"), std::string::npos) << e.what();
  }
  c = DynaQConfig();
  c.q_dropout = 1.0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = DynaQConfig();
  c.model.hidden = 0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ar
