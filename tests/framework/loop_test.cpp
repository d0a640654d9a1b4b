// The shared training loop with a scripted fake agent.
#include "envs/cartpole.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/loop.h"
#include "models/training.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace ar {
namespace {

// Always pushes right; reports a fixed horizon on every second update.
class ScriptedAgent final : public Agent {
 public:
  std::string name() const override { return "scripted"; }
  void begin_episode(int64_t e) override { episodes.push_back(e); }
  Action act(const Eigen::VectorXf&) override { return Action::discrete(1); }
  void observe(const Transition& t) override {
    ++observed;
    last = t;
  }
  UpdateInfo update() override {
    UpdateInfo u;
    u.learned = true;
    if (++updates % 2 == 0) u.mean_horizon = 4.0;
    return u;
  }
  std::vector<int64_t> episodes;
  int64_t observed = 0, updates = 0;
  Transition last;
};

// Diverges at its `at`-th update.
class DivergingAgent final : public Agent {
 public:
  explicit DivergingAgent(int64_t at) : at_(at) {}
  std::string name() const override { return "diverging"; }
  void begin_episode(int64_t) override {}
  Action act(const Eigen::VectorXf&) override { return Action::discrete(1); }
  void observe(const Transition&) override {}
  UpdateInfo update() override {
    if (++updates_ == at_) throw DivergenceError("Q loss", "Q loss is nan at optimizer step 7");
    return UpdateInfo{};
  }

 private:
  int64_t at_, updates_ = 0;
};

TEST(Loop, ADivergenceNamesTheQuantityEpisodeAndEnvStep) {
  CartPole env;
  DivergingAgent agent(25);  // always pushing right, an episode lasts about 10 steps
  try {
    train(env, agent, LoopOptions().episodes(10).env_seed(0));
    FAIL() << "no DivergenceError";
  } catch (const DivergenceError& e) {
    EXPECT_EQ(e.quantity(), "Q loss");
    const std::string what = e.what();
    EXPECT_NE(what.find("Q loss is nan"), std::string::npos) << what;
    EXPECT_NE(what.find("env step 25)"), std::string::npos) << what;
    EXPECT_NE(what.find("(episode "), std::string::npos) << what;
  }
}

TEST(Loop, RunsEveryEpisodeAndRecordsItsMetrics) {
  CartPole env;
  ScriptedAgent agent;
  const auto metrics = train(env, agent, LoopOptions().episodes(3).env_seed(5));
  ASSERT_EQ(metrics.size(), 3u);
  EXPECT_EQ(agent.episodes, (std::vector<int64_t>{0, 1, 2}));
  int64_t steps = 0;
  for (const EpisodeMetrics& m : metrics) {
    // Always pushing right topples the pole within a few dozen steps, reward 1 per step.
    EXPECT_TRUE(m.terminated);
    EXPECT_GT(m.length, 5);
    EXPECT_LT(m.length, 100);
    EXPECT_DOUBLE_EQ(m.return_, static_cast<double>(m.length));
    EXPECT_DOUBLE_EQ(m.mean_horizon, 4.0);
    EXPECT_TRUE(std::isnan(m.mean_model_error));
    EXPECT_GE(m.wall_seconds, 0.0);
    steps += m.length;
  }
  EXPECT_EQ(agent.observed, steps);
  EXPECT_EQ(agent.updates, steps);
  EXPECT_TRUE(agent.last.terminated);
}

TEST(Loop, TheSameEnvSeedGivesTheSameEpisodes) {
  CartPole e1, e2;
  ScriptedAgent a1, a2;
  const auto m1 = train(e1, a1, LoopOptions().episodes(4).env_seed(9));
  const auto m2 = train(e2, a2, LoopOptions().episodes(4).env_seed(9));
  for (size_t i = 0; i < m1.size(); ++i) EXPECT_EQ(m1[i].length, m2[i].length);
}

TEST(Loop, StopsAtMaxStepsAndWhenTheCallbackSaysSo) {
  CartPole env;
  ScriptedAgent agent;
  const auto capped = train(env, agent, LoopOptions().episodes(100).max_steps(25));
  int64_t steps = 0;
  for (const auto& m : capped) steps += m.length;
  EXPECT_EQ(steps, 25);
  ScriptedAgent again;
  int calls = 0;
  const auto early = train(env, again, LoopOptions().episodes(10), [&](const EpisodeMetrics&) { return ++calls < 2; });
  EXPECT_EQ(early.size(), 2u);
  EXPECT_THROW(train(env, again, LoopOptions().episodes(0)), std::invalid_argument);
}

// Pushes right when training, left when greedy; counts both.
class GreedyScriptedAgent final : public Agent {
 public:
  std::string name() const override { return "greedy-scripted"; }
  Action act(const Eigen::VectorXf&) override { return ++acted, Action::discrete(1); }
  void observe(const Transition&) override { ++observed; }
  UpdateInfo update() override { return ++updates, UpdateInfo{}; }
  bool has_greedy() const override { return true; }
  Action act_greedy(const Eigen::VectorXf&) override { return ++greedy, Action::discrete(0); }
  int64_t acted = 0, observed = 0, updates = 0, greedy = 0;
};

TEST(Loop, EvaluationRunsGreedyEpisodesOnItsOwnEnvAfterEveryNthEpisode) {
  CartPole env, eval_env, env_plain;
  GreedyScriptedAgent agent, plain;
  const LoopOptions o = LoopOptions().episodes(5).env_seed(3).eval_every(2).eval_episodes(3).eval_env_seed(11);
  const TrainResult r = train_and_evaluate(env, eval_env, agent, o);
  const auto without = train(env_plain, plain, LoopOptions().episodes(5).env_seed(3));
  ASSERT_EQ(r.episodes.size(), 5u);
  for (size_t e = 0; e < 5; ++e) {
    EXPECT_EQ(r.episodes[e].return_, without[e].return_);
    EXPECT_EQ(r.episodes[e].length, without[e].length);
  }
  // After training episodes 2 and 4, 3 greedy episodes each; nothing observed or learned there.
  ASSERT_EQ(r.evaluations.size(), 6u);
  int64_t greedy_steps = 0;
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(r.evaluations[i].after_episode, i < 3 ? 2 : 4);
    EXPECT_EQ(r.evaluations[i].index, static_cast<int64_t>(i % 3));
    EXPECT_EQ(r.evaluations[i].return_, static_cast<double>(r.evaluations[i].length));
    EXPECT_TRUE(r.evaluations[i].terminated);
    greedy_steps += r.evaluations[i].length;
  }
  EXPECT_EQ(agent.greedy, greedy_steps);
  EXPECT_EQ(agent.observed, plain.observed);
  EXPECT_EQ(agent.updates, plain.updates);
  // The evaluation env's first reset is seeded (eval_env_seed), the training env untouched by it.
  CartPole probe;
  GreedyScriptedAgent again;
  const TrainResult r2 = train_and_evaluate(env_plain, probe, again, o);
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(r2.evaluations[i].length, r.evaluations[i].length);
}

TEST(Loop, EvaluationNeedsAGreedyPolicyAndASecondEnv) {
  CartPole env, eval_env;
  ScriptedAgent scripted;
  GreedyScriptedAgent greedy;
  const LoopOptions o = LoopOptions().episodes(2).eval_every(1);
  EXPECT_THROW(train(env, greedy, o), std::invalid_argument);
  EXPECT_THROW(train_and_evaluate(env, eval_env, scripted, o), std::invalid_argument);
  EXPECT_EQ(scripted.observed, 0) << "refused before any step";
  EXPECT_THROW(train_and_evaluate(env, env, greedy, o), std::invalid_argument);
  EXPECT_THROW(train_and_evaluate(env, eval_env, greedy, LoopOptions().eval_every(-1)), std::invalid_argument);
  EXPECT_THROW(train_and_evaluate(env, eval_env, greedy, LoopOptions().eval_every(1).eval_episodes(0)), std::invalid_argument);
  EXPECT_THROW(scripted.act_greedy(Eigen::VectorXf::Zero(4)), std::logic_error);
  // Without evaluation an agent needs no greedy policy.
  EXPECT_EQ(train_and_evaluate(env, eval_env, scripted, LoopOptions().episodes(2)).evaluations.size(), 0u);
}

TEST(ProbeStates, AreAFunctionOfEnvCountAndSeedWithoutTerminalStates) {
  std::unique_ptr<Env> a = make_env("CartPole-v1"), b = make_env("CartPole-v1");
  a->reset(123);  // whatever the env did before does not matter
  const std::vector<Eigen::VectorXf> pa = probe_states(*a, 300, 7), pb = probe_states(*b, 300, 7);
  ASSERT_EQ(pa.size(), 300u);
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_EQ(pa[i], pb[i]) << i;
  const TerminationFn terminal = termination_fn("CartPole-v1");
  int64_t resets = 0;
  for (size_t i = 0; i < pa.size(); ++i) {
    const torch::Tensor s = torch::from_blob(const_cast<float*>(pa[i].data()), {1, 4}, torch::kFloat32);
    EXPECT_FALSE(terminal(s).item<bool>()) << "probe " << i << " is a terminal state";
    resets += pa[i].cwiseAbs().maxCoeff() <= 0.05f ? 1 : 0;  // a reset draws every value in +-0.05
  }
  EXPECT_GT(resets, 5) << "300 random-action steps span several CartPole episodes";
  EXPECT_NE(probe_states(*b, 300, 8)[0], pa[0]);
  EXPECT_THROW(probe_states(*b, 0, 7), std::invalid_argument);
}

TEST(PolicyChange, IsTheFractionOfChangedActionsOrTheMeanRangeScaledDistance) {
  const ActionSpace discrete = ActionSpace::discrete(3);
  EXPECT_DOUBLE_EQ(policy_change({Action::discrete(0), Action::discrete(1), Action::discrete(2)},
                                 {Action::discrete(0), Action::discrete(2), Action::discrete(2)}, discrete),
                   1.0 / 3.0);
  const ActionSpace box = ActionSpace::continuous(Eigen::Vector2d(-2, 0), Eigen::Vector2d(2, 1));
  // |1 - 0| / 4 and |0.5 - 0| / 1 for the first state, 0 and 0 for the second: mean 0.1875.
  EXPECT_DOUBLE_EQ(policy_change({Action::continuous(Eigen::Vector2d(0, 0)), Action::continuous(Eigen::Vector2d(1, 1))},
                                 {Action::continuous(Eigen::Vector2d(1, 0.5)), Action::continuous(Eigen::Vector2d(1, 1))},
                                 box),
                   0.1875);
  EXPECT_THROW(policy_change({Action::discrete(0)}, {}, discrete), std::invalid_argument);
  EXPECT_THROW(policy_change({Action::discrete(0)}, {Action::continuous(Eigen::Vector2d(0, 0))}, discrete),
               std::invalid_argument);
  EXPECT_THROW(LoopOptions().probe_states(-1).validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ar
