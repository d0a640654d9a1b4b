// DDPG: targets, soft updates, action bounds, value samples, determinism.
#include "agents/ddpg.h"
#include "envs/classic.h"
#include "envs/termination.h"
#include "framework/loop.h"
#include "models/training.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace ar {
namespace {

std::unique_ptr<DdpgAgent> make_ddpg(const std::string& strategy, uint64_t seed, const Env& env, DdpgConfig c = DdpgConfig()) {
  c.rollout = rollout_options_from_label(strategy);
  return std::make_unique<DdpgAgent>(c, env.observation_space(), env.action_space(), never_terminal, RunRngs(seed));
}

void make_constant(const Mlp& net, float value) {
  torch::NoGradGuard g;
  const size_t last = net->num_linear_layers() - 1;
  net->weight(last).zero_();
  net->bias(last).fill_(value);
}

TEST(Ddpg, CriticTargetsUseTheTargetNetworksAndDoNotBootstrapPastTerminalStates) {
  Pendulum env;
  auto agent = make_ddpg("none", 0, env);
  make_constant(agent->critic_target(), 4.0f);
  make_constant(agent->critic_net(), -100.0f);  // the online critic must not be used
  const torch::Tensor y = agent->critic_targets(torch::tensor({-1.0f, -2.0f}), torch::zeros({2, 3}),
                                                torch::tensor({false, true}));
  EXPECT_TRUE(torch::allclose(y, torch::tensor({-1.0f + 0.99f * 4.0f, -2.0f})));
}

TEST(Ddpg, SoftUpdateMovesTargetsByTau) {
  at::Generator g = make_generator(1);
  Mlp a(MlpOptions(3, 1).hidden(4).dropout(0.0), g), b(MlpOptions(3, 1).hidden(4).dropout(0.0), g);
  const torch::Tensor ta = a->weight(0).clone(), tb = b->weight(0).clone();
  soft_update(*a, *b, 0.25);
  EXPECT_TRUE(torch::allclose(a->weight(0), 0.75 * ta + 0.25 * tb));
  EXPECT_THROW(soft_update(*a, *b, 0.0), std::invalid_argument);
  Mlp c(MlpOptions(3, 1).hidden(5).dropout(0.0), g);
  EXPECT_THROW(soft_update(*a, *c, 0.5), std::invalid_argument);
}

TEST(Ddpg, TrainStepSoftUpdatesTheTargetsByTau) {
  Pendulum env;
  DdpgConfig c;
  c.tau = 0.1;
  auto agent = make_ddpg("none", 2, env, c);
  const torch::Tensor before = agent->critic_target()->weight(0).clone();
  agent->train_step(torch::randn({8, 3}), torch::zeros({8, 1}), torch::zeros({8}), torch::randn({8, 3}),
                    torch::zeros({8}, torch::kBool));
  const torch::Tensor online = agent->critic_net()->weight(0);
  EXPECT_TRUE(torch::allclose(agent->critic_target()->weight(0), 0.9 * before + 0.1 * online, 1e-5, 1e-6));
}

TEST(Ddpg, TheActorStepFollowsTheCriticsGradientAtItsActions) {
  // The actor's step uses the hand-written gradient of -mean_i mean_j Q_j(s_i, scale(actor(s_i)))
  // under the critics the step used (those after their own step), at the actor's parameters
  // before the step. optimize() zeroes the gradients before adding them, so after the step the
  // actor's grads are exactly that gradient: compared with autograd's, for one critic and an
  // ensemble of two. Adam's first step moves each parameter by -lr * g / (|g| + eps), so the
  // step's sign is also checked against -g.
  for (const std::string& critics : {std::string("dropout"), std::string("ensemble:e=2")}) {
    Pendulum env;
    DdpgConfig c;
    c.critic_uncertainty = critics;
    auto agent = make_ddpg("none", 4, env, c);
    at::Generator g = make_generator(5);
    Mlp before(agent->actor()->options(), g);
    hard_update(*before, *agent->actor());
    const torch::Tensor states = torch::randn({16, 3}, g);
    agent->train_step(states, torch::zeros({16, 1}), torch::randn({16}, g), torch::randn({16, 3}, g),
                      torch::zeros({16}, torch::kBool));
    const torch::Tensor x = torch::cat({states, 2 * torch::tanh(before->forward(states))}, -1);  // box [-2, 2]
    torch::Tensor q = agent->critic_net(0)->forward(x);
    for (int64_t m = 1; m < agent->critic_members(); ++m) q = q + agent->critic_net(static_cast<size_t>(m))->forward(x);
    (-(q / static_cast<double>(agent->critic_members())).mean()).backward();
    int64_t checked = 0;
    for (size_t i = 0; i < before->num_linear_layers(); ++i) {
      for (const auto& [p, r] : {std::pair{before->weight(i), agent->actor()->weight(i)}, std::pair{before->bias(i), agent->actor()->bias(i)}}) {
        EXPECT_TRUE(torch::allclose(r.grad(), p.grad(), 1e-4, 1e-7)) << critics << " layer " << i;
        const torch::Tensor step = (r - p).detach(), clear = p.grad().abs() > 1e-5;  // away from 0
        EXPECT_TRUE(torch::equal(step.sign().masked_select(clear), (-p.grad()).sign().masked_select(clear))) << critics << " layer " << i;
        checked += clear.sum().item<int64_t>();
      }
    }
    EXPECT_GT(checked, 100) << critics;
  }
}

TEST(Ddpg, ActionsStayInsideTheBoxAndValueSamplesHaveShapeKB) {
  Pendulum env;
  auto agent = make_ddpg("none", 3, env);
  make_constant(agent->actor(), 50.0f);  // saturates tanh
  EXPECT_TRUE(torch::allclose(agent->policy(torch::randn({4, 3})), torch::full({4, 1}, 2.0f)));
  env.reset(uint64_t{0});
  for (int i = 0; i < 1100; ++i) {
    const Action a = agent->act(Eigen::VectorXf::Zero(3));
    ASSERT_EQ(a.value.size(), 1);
    EXPECT_LE(std::abs(a.value[0]), 2.0);
    agent->update();  // counts env steps; the replay is empty so nothing learns
  }
  EXPECT_EQ(agent->value_samples(torch::randn({6, 3}), 10).sizes(), torch::IntArrayRef({10, 6}));
}

TEST(Ddpg, ACriticEnsembleSamplesMemberKModEAndTheActorSeesTheMean) {
  Pendulum env;
  DdpgConfig c;
  c.critic_uncertainty = "ensemble:e=3";
  auto agent = make_ddpg("none", 2, env, c);
  ASSERT_EQ(agent->critic_members(), 3);
  for (size_t j = 0; j < 3; ++j) {
    make_constant(agent->critic_net(j), static_cast<float>(j) * 2);
    make_constant(agent->critic_target(j), 10.0f + static_cast<float>(j));
  }
  const torch::Tensor s = torch::randn({4, 3});
  const torch::Tensor v = agent->value_samples(s, 6);
  for (int64_t k = 0; k < 6; ++k) EXPECT_TRUE(torch::allclose(v[k], torch::full({4}, 2.0f * (k % 3)))) << k;
  EXPECT_TRUE(torch::allclose(agent->critic(s, agent->policy(s)), torch::full({4}, 2.0f)));
  const torch::Tensor y = agent->critic_targets(torch::zeros({1}), torch::zeros({1, 3}), torch::tensor({false}), 1);
  EXPECT_NEAR(y[0].item<float>(), 0.99f * 11.0f, 1e-4);
  DdpgConfig bad;
  bad.critic_uncertainty = "ensemble:e=1";
  EXPECT_THROW(bad.validate(), std::invalid_argument);
}

TEST(Ddpg, RunsEveryStrategyOnPendulumDeterministically) {
  for (const std::string strategy : {"none", "fixed2", "adaptive", "steve:h=2", "adaptive|ensemble:e=2"}) {
    std::vector<double> returns[2];
    torch::Tensor weights[2];
    for (int run = 0; run < 2; ++run) {
      Pendulum env;
      DdpgConfig c;
      // "rule|critic source": the critic ensemble under the paper's rule.
      const size_t bar = strategy.find('|');
      if (bar != std::string::npos) c.critic_uncertainty = strategy.substr(bar + 1);
      c.random_steps = 20;
      c.learning_starts = 20;
      c.batch = 16;
      auto agent = make_ddpg(strategy.substr(0, bar), 4, env, c);
      for (const auto& m : train(env, *agent, LoopOptions().episodes(1).max_steps(60).env_seed(4)))
        returns[run].push_back(m.return_);
      weights[run] = agent->critic_net()->weight(1).clone();
    }
    EXPECT_EQ(returns[0], returns[1]) << strategy;
    EXPECT_TRUE(torch::equal(weights[0], weights[1])) << strategy;
  }
}

TEST(DdpgConfig, BadFieldsAreNamed) {
  DdpgConfig c;
  c.tau = 0.0;
  try {
    c.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("DdpgConfig: tau = 0"), std::string::npos) << e.what();
  }
  Pendulum env;
  const DdpgConfig config;
  EXPECT_THROW(DdpgAgent(config, env.observation_space(), ActionSpace::discrete(2), never_terminal, RunRngs(0)),
               std::invalid_argument);
}

}  // namespace
}  // namespace ar
