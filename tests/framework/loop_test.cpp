// The shared training loop with a scripted fake agent.
#include "envs/cartpole.h"
#include "framework/loop.h"
#include "models/training.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace ar
