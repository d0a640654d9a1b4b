// Dyna-Q and DDPG learning checks (ctest label "slow"): fixed seeds, small fixed budgets, each
// compared with a random policy measured on the same env.
#include "agents/ddpg.h"
#include "agents/dynaq.h"
#include "envs/cartpole.h"
#include "envs/classic.h"
#include "envs/termination.h"
#include "framework/loop.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <string>

namespace ar {
namespace {

double last_mean(const std::vector<EpisodeMetrics>& m, size_t n) {
  double s = 0;
  for (size_t i = m.size() - n; i < m.size(); ++i) s += m[i].return_;
  return s / static_cast<double>(n);
}

// Mean return of uniformly random actions over `episodes` episodes.
double random_policy_return(Env& env, int episodes) {
  at::Generator g = make_generator(123);
  double total = 0;
  env.reset(uint64_t{0});
  for (int ep = 0; ep < episodes; ++ep) {
    StepResult r;
    do {
      const ActionSpace& a = env.action_space();
      r = env.step(a.is_discrete() ? Action::discrete(uniform_int(g, a.n))
                                   : Action::continuous(Eigen::VectorXd::Constant(1, a.low[0] + (a.high[0] - a.low[0]) *
                                                                                             uniform01(g))));
      total += r.reward;
    } while (!r.done());
    env.reset();
  }
  return total / episodes;
}

TEST(DynaQSlow, ClearlyBeatsARandomPolicyOnCartPoleWithin60Episodes) {
  // One seed is a coin toss at this budget: the last-10 mean of seeds 0-7 ranged from 19 to 263
  // (median ~150; compare_agents --strategies none --seeds 8 --episodes 60). The mean over five
  // seeds has a standard error of ~40, so 2x random (~44) fails a working agent rarely and a
  // broken one (~22) always.
  CartPole renv;
  const double random = random_policy_return(renv, 100);
  double sum = 0;
  std::string per_seed;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    CartPole env;
    DynaQAgent agent(DynaQConfig{}, env.observation_space(), env.action_space(), cartpole_terminal, RunRngs(seed));
    const auto metrics = train(env, agent, LoopOptions().episodes(60).env_seed(RunRngs(seed).env_seed));
    sum += last_mean(metrics, 10);
    per_seed += " " + std::to_string(last_mean(metrics, 10));
  }
  EXPECT_GT(sum / 5, 2 * random) << "random " << random << ", per seed" << per_seed;
}

TEST(DdpgSlow, ClearlyBeatsARandomPolicyOnPendulumWithin40Episodes) {
  Pendulum env;
  const DdpgConfig config;  // a named default: GCC 12 misreads a DdpgConfig{} temporary as uninitialized
  DdpgAgent agent(config, env.observation_space(), env.action_space(), never_terminal, RunRngs(0));
  const auto metrics = train(env, agent, LoopOptions().episodes(40).env_seed(RunRngs(0).env_seed));
  Pendulum renv;
  const double random = random_policy_return(renv, 20);
  // Returns are negative: a random policy scores about -1200, a working DDPG about -200.
  EXPECT_LT(random, -900.0);
  EXPECT_GT(last_mean(metrics, 10), random / 2) << "random " << random;
}

}  // namespace
}  // namespace ar
