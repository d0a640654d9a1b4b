// V-learning learning checks (ctest label "slow"): seconds, not milliseconds.
#include "agents/vlearning.h"
#include "envs/cartpole.h"
#include "envs/termination.h"
#include "framework/loop.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace ar {
namespace {

// Learning check, labelled slow: no-rollout V-learning on CartPole-v1 within a fixed budget of
// 60 episodes clearly beats the random policy (which averages ~22 steps per episode).
TEST(VLearningSlow, NoRolloutBeatsARandomPolicyOnCartPole) {
  CartPole env;
  VLearningConfig config;  // rollout strategy "none" by default
  VLearningAgent agent(config, env.observation_space(), env.action_space(), cartpole_terminal, RunRngs(0));
  const auto metrics = train(env, agent, LoopOptions().episodes(60).env_seed(RunRngs(0).env_seed));
  double last = 0;
  for (size_t i = metrics.size() - 10; i < metrics.size(); ++i) last += metrics[i].return_;
  last /= 10;
  // Random baseline measured with the same env and seed.
  CartPole renv;
  at::Generator g = make_generator(123);
  double random_mean = 0;
  renv.reset(uint64_t{0});
  for (int ep = 0; ep < 100; ++ep) {
    StepResult r;
    do {
      r = renv.step(Action::discrete(uniform_int(g, 2)));
      random_mean += r.reward;
    } while (!r.done());
    renv.reset();
  }
  random_mean /= 100;
  EXPECT_GT(last, 3 * random_mean) << "last-10 mean " << last << " vs random " << random_mean;
}

}  // namespace
}  // namespace ar
