// Checkpoints of whole runs (framework/loop.h, Agent::serialize): a run stopped after a
// checkpoint and resumed in fresh objects gives the uninterrupted run's episodes and
// evaluations exactly, for every built-in agent and the stateful rules, normalizers, ensembles
// and learned termination; a checkpoint of another run is refused before anything changes.
#include "agents/registry.h"
#include "agents/vlearning.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/experiment.h"
#include "framework/loop.h"
#include "framework/seeding.h"
#include "models/state.h"
#include "tests/support/temp_dir.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace ar {
namespace {

namespace fs = std::filesystem;

struct Case {
  std::string agent, env, strategy, uncertainty = "dropout", value = "dropout", termination = "known";
};

std::ostream& operator<<(std::ostream& os, const Case& c) {
  return os << c.agent << " " << c.env << " " << c.strategy << " f=" << c.uncertainty << " v=" << c.value << " term="
            << c.termination;
}

constexpr int64_t kEpisodes = 6;

// Fresh env, agent and evaluation env for seed 3: what a new process builds.
struct World {
  std::unique_ptr<Env> env, eval_env;
  RunRngs rngs;
  std::unique_ptr<Agent> agent;
  explicit World(const Case& c, uint64_t seed = 3)
      : env(make_env(c.env)), eval_env(make_env(c.env)), rngs(seed), max_steps(c.env == "Pendulum-v1" ? 0 : 400) {
    // The diagnostics on: their values too must survive a resume (policy_change needs the
    // probe actions before the resumed episode, recomputed from the loaded agent).
    RolloutOptions rollout =
        RolloutOptions().strategy(c.strategy).particles(4).termination(c.termination).novelty_reference(64);
    const AgentContext ctx{env->observation_space(), env->action_space(), termination_fn(c.env), rngs, rollout,
                           c.uncertainty, 8, c.value};
    agent = agent_registry().make(c.agent, ctx);
  }
  // CartPole's early episodes are short; Pendulum's are 200 steps each: no step cap there.
  int64_t max_steps;
  LoopOptions options(const std::string& checkpoint, int64_t every) const {
    return LoopOptions()
        .episodes(kEpisodes)
        .max_steps(max_steps)
        .env_seed(rngs.env_seed)
        .eval_every(2)
        .eval_episodes(1)
        .eval_env_seed(rngs.eval_env_seed)
        .checkpoint_every(every)
        .checkpoint_path(checkpoint)
        .probe_states(16)
        .probe_seed(rngs.probe_seed);
  }
};

void expect_same(const TrainResult& a, const TrainResult& b) {
  ASSERT_EQ(a.episodes.size(), b.episodes.size());
  for (size_t i = 0; i < a.episodes.size(); ++i) {
    const EpisodeMetrics &x = a.episodes[i], &y = b.episodes[i];
    EXPECT_EQ(x.episode, y.episode);
    EXPECT_EQ(x.return_, y.return_) << "episode " << i;
    EXPECT_EQ(x.length, y.length) << "episode " << i;
    // Bit for bit (NaN where neither measured).
    EXPECT_TRUE(x.mean_horizon == y.mean_horizon || (std::isnan(x.mean_horizon) && std::isnan(y.mean_horizon))) << i;
    EXPECT_TRUE(x.mean_model_error == y.mean_model_error || (std::isnan(x.mean_model_error) && std::isnan(y.mean_model_error))) << i;
    EXPECT_TRUE(x.mean_value_error == y.mean_value_error || (std::isnan(x.mean_value_error) && std::isnan(y.mean_value_error))) << i;
    const auto same = [](double u, double v) { return u == v || (std::isnan(u) && std::isnan(v)); };
    EXPECT_TRUE(same(x.mean_sim_trained, y.mean_sim_trained)) << i;
    EXPECT_TRUE(same(x.mean_value_divisor, y.mean_value_divisor)) << i;
    EXPECT_TRUE(same(x.mean_value_variance, y.mean_value_variance)) << i;
    EXPECT_TRUE(same(x.policy_change, y.policy_change)) << i;
    EXPECT_TRUE(same(x.mean_novelty, y.mean_novelty)) << i;
    EXPECT_TRUE(same(x.mean_real_novelty, y.mean_real_novelty)) << i;
    EXPECT_EQ(x.terminated, y.terminated);
    EXPECT_EQ(x.truncated, y.truncated);
  }
  ASSERT_EQ(a.evaluations.size(), b.evaluations.size());
  for (size_t i = 0; i < a.evaluations.size(); ++i) {
    EXPECT_EQ(a.evaluations[i].after_episode, b.evaluations[i].after_episode);
    EXPECT_EQ(a.evaluations[i].return_, b.evaluations[i].return_) << "evaluation " << i;
    EXPECT_EQ(a.evaluations[i].length, b.evaluations[i].length) << "evaluation " << i;
  }
}

// One directory for the process, removed at its exit.
std::string checkpoint_file(const std::string& name) {
  static const test_support::TempDir dir("ar_checkpoint_test");
  const fs::path p = dir.path() / (name + ".pt");
  fs::remove(p);
  return p.string();
}

class CheckpointTest : public ::testing::TestWithParam<Case> {};

TEST_P(CheckpointTest, AResumedRunIsTheUninterruptedRun) {
  const Case& c = GetParam();
  World whole(c);
  const TrainResult expected = train_and_evaluate(*whole.env, *whole.eval_env, *whole.agent, whole.options("", 0));
  ASSERT_GE(expected.episodes.size(), 3u) << c;

  // Checkpoints after episodes 2 and 4; the "kill" comes during episode 5 (the loop is told to
  // stop after it, and its result is dropped as a killed process's would be).
  std::ostringstream name;
  name << c;
  const std::string path = checkpoint_file("run_" + std::to_string(std::hash<std::string>{}(name.str())));
  TrainResult cut;
  {
    World first(c);
    int64_t seen = 0;
    cut = train_and_evaluate(*first.env, *first.eval_env, *first.agent, first.options(path, 2),
                             [&](const EpisodeMetrics&) { return ++seen < 5; });
  }
  ASSERT_EQ(cut.episodes.size(), 5u) << c;
  ASSERT_TRUE(fs::exists(path)) << c;
  World resumed(c);
  std::vector<int64_t> reported;
  const TrainResult got = train_and_evaluate(*resumed.env, *resumed.eval_env, *resumed.agent, resumed.options(path, 2),
                                             [&](const EpisodeMetrics& m) {
                                               reported.push_back(m.episode);
                                               return true;
                                             });
  expect_same(expected, got);
  // It did resume: only episodes 4 and 5 ran again, and the first four are the stopped run's
  // own records (wall times included, which no rerun reproduces).
  EXPECT_EQ(reported, (std::vector<int64_t>{4, 5})) << c;
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(got.episodes[i].wall_seconds, cut.episodes[i].wall_seconds) << c << " episode " << i;
  EXPECT_FALSE(fs::exists(path)) << "a complete run removes its checkpoint";
}

INSTANTIATE_TEST_SUITE_P(
    Agents, CheckpointTest,
    ::testing::Values(Case{"vlearning", "CartPole-v1", "adaptive"}, Case{"vlearning", "CartPole-v1", "fixed2", "ensemble:e=2", "ensemble:e=2"},
                      Case{"vlearning", "CartPole-v1", "macura:norm=running", "dropout", "dropout", "learned"},
                      Case{"vlearning", "CartPole-v1", "mbpo:x0=0:x1=100:h0=1:h1=3"},
                      // A frozen divisor: its count of refreshes passed through is checkpointed too.
                      Case{"vlearning", "CartPole-v1", "adaptive:freeze=100"},
                      Case{"dynaq", "CartPole-v1", "fixed2"}, Case{"dynaq", "CartPole-v1", "adaptive", "dropout", "ensemble:e=2"},
                      // Learning from step 100, so the checkpoints after 400 and 800 steps hold trained networks.
                      Case{"ddpg:random_steps=100:learning_starts=100", "Pendulum-v1", "fixed2"},
                      Case{"ddpg:random_steps=100:learning_starts=100", "Pendulum-v1", "none", "ensemble:e=2", "ensemble:e=2"}));

TEST(Checkpoint, ACheckpointOfAnotherRunIsRefusedAndChangesNothing) {
  const std::string path = checkpoint_file("other_run");
  {
    World first(Case{"vlearning", "CartPole-v1", "fixed2"});
    int64_t seen = 0;
    train(*first.env, *first.agent, first.options(path, 2).eval_every(0), [&](const EpisodeMetrics&) { return ++seen < 3; });
  }
  ASSERT_TRUE(fs::exists(path));
  // Same agent, env and seed, another rule: the mismatch lies deep in the agent's state, after
  // the networks and the replay have been verified.
  const Case other_rule{"vlearning", "CartPole-v1", "adaptive"};
  World clean(other_rule);
  const std::vector<EpisodeMetrics> expected = train(*clean.env, *clean.agent, clean.options("", 0).eval_every(0));
  World other(other_rule);
  try {
    train(*other.env, *other.agent, other.options(path, 2).eval_every(0));
    FAIL() << "a checkpoint of another rule was resumed from";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("agent.rollout.label"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  // The refused file changed neither the agent nor the env: the run goes on as a fresh one.
  const std::vector<EpisodeMetrics> got = train(*other.env, *other.agent, other.options("", 0).eval_every(0));
  expect_same(TrainResult{expected, {}}, TrainResult{got, {}});
}

TEST(Checkpoint, ACheckpointOfAnotherSeedIsRefused) {
  const Case c{"vlearning", "CartPole-v1", "fixed2"};
  const std::string path = checkpoint_file("other_seed");
  {
    World first(c, 3);
    int64_t seen = 0;
    train(*first.env, *first.agent, first.options(path, 2).eval_every(0), [&](const EpisodeMetrics&) { return ++seen < 3; });
  }
  World other(c, 4);
  try {
    train(*other.env, *other.agent, other.options(path, 2).eval_every(0));
    FAIL() << "a checkpoint of another seed was resumed from";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("env_seed"), std::string::npos) << e.what();
  }
}

TEST(Checkpoint, AnAgentSavedAloneOrInARunCheckpointLoadsIntoAFreshAgent) {
  const Case c{"vlearning", "CartPole-v1", "adaptive"};
  World trained(c);
  const std::string run_path = checkpoint_file("agent_in_run");
  int64_t seen = 0;
  // Stopped after episode 4: the run checkpoint holds the agent after 4 episodes, as does `alone`.
  train(*trained.env, *trained.agent, trained.options(run_path, 4).eval_every(0), [&](const EpisodeMetrics&) { return ++seen < 4; });
  const std::string alone = checkpoint_file("agent_alone");
  save_agent(*trained.agent, alone);
  const auto q = [](Agent& agent) {
    at::Generator g = make_generator(5);
    return dynamic_cast<VLearningAgent&>(agent).q_values(torch::linspace(-0.1, 0.1, 8).reshape({2, 4}), g);
  };
  const torch::Tensor expected = q(*trained.agent);
  World fresh_only(c);
  ASSERT_FALSE(torch::equal(q(*fresh_only.agent), expected)) << "training changed nothing: the test would prove nothing";
  for (const std::string& path : {alone, run_path}) {
    World fresh(c);
    load_agent(*fresh.agent, path);
    EXPECT_TRUE(torch::equal(q(*fresh.agent), expected)) << path;
    const auto& a = dynamic_cast<VLearningAgent&>(*fresh.agent);
    EXPECT_EQ(a.replay().size(), dynamic_cast<VLearningAgent&>(*trained.agent).replay().size()) << path;
  }
  World other(Case{"dynaq", "CartPole-v1", "adaptive"});
  EXPECT_THROW(load_agent(*other.agent, alone), std::runtime_error);
}

TEST(Checkpoint, SnapshotsHoldTheAgentAfterTheirEpisodesAndSurviveAResume) {
  const Case c{"vlearning", "CartPole-v1", "adaptive"};
  const fs::path dir = fs::path(checkpoint_file("snapshots")).parent_path() / "snapshots";
  fs::remove_all(dir);
  const auto q = [](Agent& agent) {
    at::Generator g = make_generator(5);
    return dynamic_cast<VLearningAgent&>(agent).q_values(torch::linspace(-0.1, 0.1, 8).reshape({2, 4}), g);
  };
  // The reference: the agent's Q values after episodes 2 and 5 of an uninterrupted run.
  World whole(c);
  std::vector<torch::Tensor> expected;
  int64_t seen = 0;
  train(*whole.env, *whole.agent, whole.options("", 0).eval_every(0), [&](const EpisodeMetrics&) {
    ++seen;
    if (seen == 2 || seen == 5) expected.push_back(q(*whole.agent));
    return true;
  });
  ASSERT_EQ(expected.size(), 2u);
  ASSERT_FALSE(torch::equal(expected[0], expected[1])) << "episodes 3-5 changed nothing: the test would prove nothing";

  // Snapshots after 2 and 5, the run stopped after episode 3 (its checkpoint after 2) and resumed.
  const std::string ckpt = checkpoint_file("snapshot_run");
  {
    World first(c);
    int64_t n = 0;
    train(*first.env, *first.agent, first.options(ckpt, 2).eval_every(0).snapshots({2, 5}, dir.string()),
          [&](const EpisodeMetrics&) { return ++n < 3; });
  }
  EXPECT_TRUE(fs::exists(snapshot_path(dir.string(), 2)));
  EXPECT_FALSE(fs::exists(snapshot_path(dir.string(), 5)));
  World second(c);
  train(*second.env, *second.agent, second.options(ckpt, 2).eval_every(0).snapshots({2, 5}, dir.string()));
  for (const auto& [episode, q_expected] : {std::pair{2, expected[0]}, std::pair{5, expected[1]}}) {
    World fresh(c);
    load_agent(*fresh.agent, snapshot_path(dir.string(), episode));
    EXPECT_TRUE(torch::equal(q(*fresh.agent), q_expected)) << "snapshot after episode " << episode;
  }

  EXPECT_THROW(LoopOptions().episodes(4).snapshots({0}, "d").validate(), std::invalid_argument);
  EXPECT_THROW(LoopOptions().episodes(4).snapshots({5}, "d").validate(), std::invalid_argument);
  EXPECT_THROW(LoopOptions().episodes(4).snapshots({2, 2}, "d").validate(), std::invalid_argument);
  EXPECT_THROW(LoopOptions().episodes(4).snapshots({2}, "").validate(), std::invalid_argument);
}

TEST(Checkpoint, AnAgentThatCannotCheckpointIsRefusedBeforeAnyStep) {
  struct Plain final : Agent {
    std::string name() const override { return "plain"; }
    Action act(const Eigen::VectorXf&) override { return Action::discrete(0); }
    void observe(const Transition&) override { ++observed; }
    UpdateInfo update() override { return {}; }
    int observed = 0;
  } agent;
  std::unique_ptr<Env> env = make_env("CartPole-v1");
  EXPECT_THROW(train(*env, agent, LoopOptions().episodes(2).checkpoint_every(1).checkpoint_path(checkpoint_file("plain"))),
               std::invalid_argument);
  EXPECT_EQ(agent.observed, 0);
  EXPECT_THROW(LoopOptions().checkpoint_every(1).validate(), std::invalid_argument);  // no path

  // One that says it can but has a part that cannot (a user's uncertainty source) fails before
  // its first step too, not at its first checkpoint.
  struct Partly final : Agent {
    std::string name() const override { return "partly"; }
    Action act(const Eigen::VectorXf&) override { return Action::discrete(0); }
    void observe(const Transition&) override { ++observed; }
    UpdateInfo update() override { return {}; }
    bool can_checkpoint() const override { return true; }
    void serialize(StateArchive&) override { throw std::logic_error("source 'mine' cannot checkpoint"); }
    int observed = 0;
  } partly;
  EXPECT_THROW(train(*env, partly, LoopOptions().episodes(2).checkpoint_every(1).checkpoint_path(checkpoint_file("partly"))),
               std::logic_error);
  EXPECT_EQ(partly.observed, 0);
}

TEST(Checkpoint, AStepBudgetCompletesTheRunAndRemovesItsCheckpointUnlessTheCallerKeepsIt) {
  const Case c{"dynaq", "CartPole-v1", "none"};
  for (const bool remove : {true, false}) {
    const std::string path = checkpoint_file(remove ? "budget_removed" : "budget_kept");
    World w(c);
    const auto eps = train(*w.env, *w.agent, w.options(path, 1).eval_every(0).max_steps(40).remove_checkpoint(remove));
    ASSERT_LT(eps.size(), static_cast<size_t>(kEpisodes)) << "the budget must end the run early for this test";
    EXPECT_EQ(fs::exists(path), !remove);
  }
}

TEST(Checkpoint, NoCheckpointIsWrittenAfterTheLastEpisode) {
  const Case c{"dynaq", "CartPole-v1", "none"};
  const std::string path = checkpoint_file("last");
  World w(c);
  train(*w.env, *w.agent, w.options(path, kEpisodes).eval_every(0));
  EXPECT_FALSE(fs::exists(path));
}

}  // namespace
}  // namespace ar
