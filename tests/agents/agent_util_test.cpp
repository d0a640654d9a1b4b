// The shared Dyna pieces: the simulated-update modes of learn_from_rollout and the termination
// tests of imagined states that ModelLearner builds (known, none, learned).
#include "agents/agent_util.h"
#include "agents/model_learner.h"
#include "agents/registry.h"
#include "envs/registry.h"
#include "framework/loop.h"
#include "envs/cartpole.h"
#include "envs/termination.h"
#include "framework/horizon_rules.h"
#include "framework/seeding.h"
#include "models/models.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdio>
#include <optional>
#include <random>

namespace ar {
namespace {

// s' = s + 1 on every coordinate with zero variance, never terminal: fixed(H) from B active
// rows gives exactly B x H simulated transitions.
RolloutModels unit_shift_world() {
  RolloutModels m;
  m.policy = [](const torch::Tensor& s) { return torch::ones({s.size(0)}, torch::kLong); };
  m.encode_action = [](const torch::Tensor& a) { return one_hot_actions(a, 2); };
  m.sample_particles = [](int64_t, at::Generator&) -> ParticleStep {
    return [](const torch::Tensor& p, const torch::Tensor&, at::Generator&) { return p + 1; };
  };
  m.reward = [](const torch::Tensor& s, const torch::Tensor&, const torch::Tensor&) { return torch::ones({s.size(0)}); };
  m.value_samples = [](const torch::Tensor& s, int64_t k) { return torch::zeros({k, s.size(0)}); };
  m.terminal = [](const torch::Tensor& s) { return torch::zeros({s.size(0)}, torch::kBool); };
  return m;
}

// A real batch of `rows` transitions whose next states start the rollout.
TransitionBatch real_batch(int64_t rows) {
  const torch::Tensor s = torch::zeros({rows, 2});
  return TransitionBatch{s, torch::zeros({rows}, torch::kLong), torch::zeros({rows}), s,
                         torch::zeros({rows}, torch::kBool), torch::zeros({rows}, torch::kBool), 1.0};
}

// Runs learn_from_rollout (fixed3 from 4 rows: 12 simulated transitions, N_rollout 32) under
// `sim_update`; returns the batch handed to train, or nothing when train was not called.
std::optional<TransitionBatch> simulated_update(const std::string& sim_update, int64_t n_rollout = 32) {
  Rollout rollout(RolloutOptions().strategy("fixed3").particles(2).sim_update(sim_update));
  at::Generator g1 = make_generator(1), g2 = make_generator(2);
  std::optional<TransitionBatch> got;
  UpdateInfo info;
  learn_from_rollout(rollout, real_batch(4), unit_shift_world(), n_rollout, g1, g2,
                     [&](const TransitionBatch& b) { got = b; }, info);
  EXPECT_EQ(info.simulated, 12);
  // The diagnostic count is what train saw, 0 for a skipped update.
  EXPECT_EQ(info.sim_trained, got ? static_cast<double>(got->size()) : 0.0);
  // fixed3 samples no value variance: no divisor to report.
  EXPECT_TRUE(std::isnan(info.value_divisor) && std::isnan(info.mean_value_variance));
  return got;
}

TEST(DynaDiagnostics, NoRolloutTrainsNothingAndReportsNaN) {
  Rollout rollout(RolloutOptions().strategy("none"));
  at::Generator g1 = make_generator(1), g2 = make_generator(2);
  UpdateInfo info;
  learn_from_rollout(rollout, real_batch(4), unit_shift_world(), 32, g1, g2, [](const TransitionBatch&) { FAIL(); },
                     info);
  EXPECT_EQ(info.mean_horizon, 0.0);
  EXPECT_TRUE(std::isnan(info.sim_trained));
}

TEST(DynaDiagnostics, TheValueDivisorAndTheRawValueVarianceAreRecovered) {
  // Two value samples 0 and 1 at every state: unbiased var_V = 0.5 everywhere. Divisor 3: the
  // stop test sees 1/6, and the diagnostics recover 3 (to double precision: a float32 detour
  // would be off by ~1e-7) and 0.5. f has zero variance, so the adaptive test never fires and
  // every row runs to its cap of 3.
  RolloutModels world = unit_shift_world();
  world.value_samples = [](const torch::Tensor& s, int64_t k) {
    return torch::arange(k, torch::kFloat32).unsqueeze(1).expand({k, s.size(0)}).contiguous();
  };
  auto norm = std::make_unique<ReplayNormalization>(100, 2);
  norm->set(torch::ones({2}), 3.0);
  Rollout rollout(RolloutOptions().strategy("adaptive").particles(2), std::make_unique<AdaptiveHorizon>(3),
                  std::move(norm));
  at::Generator g1 = make_generator(1), g2 = make_generator(2);
  UpdateInfo info;
  int64_t trained = -1;
  learn_from_rollout(rollout, real_batch(4), world, 32, g1, g2, [&](const TransitionBatch& b) { trained = b.size(); },
                     info);
  EXPECT_EQ(info.mean_horizon, 3.0);
  EXPECT_EQ(trained, 12);
  EXPECT_EQ(info.sim_trained, 12.0);
  EXPECT_NEAR(info.mean_value_error, 0.5 / 3.0, 1e-7);  // float32 value samples
  EXPECT_DOUBLE_EQ(info.value_divisor, 3.0);
  EXPECT_NEAR(info.mean_value_variance, 0.5, 1e-7);
}

TEST(SimUpdate, FullTrainsOnWhateverWasPickedAtWeightOne) {
  const auto b = simulated_update("full");
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->size(), 12);
  EXPECT_EQ(b->weight, 1.0);
}

TEST(SimUpdate, MinSkipsTheUpdateBelowItsCountAndTrainsAtIt) {
  EXPECT_FALSE(simulated_update("min:n=13").has_value());
  const auto b = simulated_update("min:n=12");
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->size(), 12);
  EXPECT_EQ(b->weight, 1.0);
}

TEST(SimUpdate, WeightIsPickedOverNRollout) {
  const auto b = simulated_update("weight");
  ASSERT_TRUE(b.has_value());
  EXPECT_DOUBLE_EQ(b->weight, 12.0 / 32.0);
  // A full pick weighs 1.
  const auto full = simulated_update("weight", /*n_rollout=*/8);
  ASSERT_TRUE(full.has_value());
  EXPECT_EQ(full->size(), 8);
  EXPECT_EQ(full->weight, 1.0);
}

TEST(SimUpdate, ScaleTrainsOnEverythingPickedAtItsConstantWeight) {
  const auto b = simulated_update("scale:x=0.25");
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->size(), 12);
  EXPECT_EQ(b->weight, 0.25);
  const auto full = simulated_update("scale:x=0.25", /*n_rollout=*/8);
  ASSERT_TRUE(full.has_value());
  EXPECT_EQ(full->weight, 0.25);
}

TEST(SimUpdate, LabelsAreParsedAndBadOnesNamed) {
  EXPECT_EQ(parse_sim_update("full").label, "full");
  EXPECT_EQ(parse_sim_update("weight").mode, SimUpdate::Mode::kWeight);
  const SimUpdate m = parse_sim_update("min:n=8");
  EXPECT_EQ(m.mode, SimUpdate::Mode::kMin);
  EXPECT_EQ(m.min_count, 8);
  EXPECT_EQ(m.label, "min:n=8");
  const SimUpdate sc = parse_sim_update("scale:x=0.25");
  EXPECT_EQ(sc.mode, SimUpdate::Mode::kScale);
  EXPECT_EQ(sc.label, "scale:x=0.25");
  EXPECT_EQ(sc.weight(3, 32), 0.25);
  EXPECT_EQ(parse_sim_update("weight").weight(12, 32), 12.0 / 32.0);
  EXPECT_EQ(parse_sim_update("min:n=4").weight(12, 32), 1.0);
  for (const char* bad : {"min", "min:n=0", "min:n=2.5", "weight:n=3", "full:x=1", "sometimes", "", "scale",
                          "scale:x=0", "scale:x=1.5", "scale:x=-0.5", "scale:x=nan", "scale:n=2"}) {
    EXPECT_THROW(parse_sim_update(bad), std::invalid_argument) << bad;
  }
  try {
    parse_sim_update("sometimes");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected full, min:n=N, weight or scale:x=F"), std::string::npos) << e.what();
  }
  EXPECT_THROW(RolloutOptions().sim_update("min:n=-1").validate(), std::invalid_argument);
  EXPECT_THROW(RolloutOptions().termination("oracle").validate(), std::invalid_argument);
}

ModelLearner cartpole_learner(const std::string& termination, at::Generator& g) {
  return ModelLearner(ModelLearnerConfig{}, 4, 2, [](const torch::Tensor& a) { return one_hot_actions(a, 2); }, g,
                      termination);
}

TEST(ImaginedTermination, KnownIsTheEnvsAndNoneIsNever) {
  at::Generator g = make_generator(0);
  // Row 0 upright, row 1 past the angle limit, row 2 past the cart limit.
  const torch::Tensor s = torch::tensor({{0.0f, 0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.3f, 0.0f}, {2.5f, 0.0f, 0.0f, 0.0f}});
  const ModelLearner known = cartpole_learner("known", g);
  EXPECT_TRUE(torch::equal(known.imagined_termination(cartpole_terminal)(s), torch::tensor({false, true, true})));
  EXPECT_THROW(known.termination_probability(s), std::logic_error);
  const ModelLearner none = cartpole_learner("none", g);
  EXPECT_FALSE(none.imagined_termination(cartpole_terminal)(s).any().item<bool>());
  EXPECT_THROW(cartpole_learner("oracle", g), std::invalid_argument);
}

// Transitions of a uniformly random CartPole policy (about one terminal state in 22).
ReplayBuffer random_cartpole_transitions(int64_t n, uint64_t seed) {
  CartPole env;
  ReplayBuffer replay(ReplayOptions(4).capacity(n));
  std::mt19937_64 rng(seed);
  Eigen::VectorXf s = env.reset(seed);
  while (replay.size() < n) {
    const int64_t a = static_cast<int64_t>(rng() % 2);
    const StepResult r = env.step(Action::discrete(a));
    replay.add(s, a, r.reward, r.observation, r.terminated, r.truncated);
    s = r.done() ? env.reset() : r.observation;
  }
  return replay;
}

TEST(ImaginedTermination, LearnedClassifierFindsCartPolesFailureTestFromRealTransitions) {
  at::Generator g = make_generator(3), replay_gen = make_generator(4);
  ModelLearner learner = cartpole_learner("learned", g);
  const ReplayBuffer train = random_cartpole_transitions(4000, 1);
  for (int step = 0; step < 10000; ++step) learner.train(train.sample(32, replay_gen), train, g);
  const ReplayBuffer test = random_cartpole_transitions(4000, 2);
  const TransitionBatch all = test.gather(torch::arange(test.size(), torch::kLong));
  const torch::Tensor predicted = learner.imagined_termination(cartpole_terminal)(all.next_states);
  const torch::Tensor truth = all.terminated;
  const double positives = truth.sum().item<double>();
  ASSERT_GT(positives, 100);
  const double recall = (predicted & truth).sum().item<double>() / positives;
  const double false_positive_rate =
      (predicted & truth.logical_not()).sum().item<double>() / (static_cast<double>(truth.size(0)) - positives);
  std::printf("learned termination: recall %.4f, false positive rate %.4f\n", recall, false_positive_rate);
  // Held-out random-policy transitions: most failures found, few upright states called failed
  // (a false positive ends an imagined trajectory early, so that rate must be small).
  EXPECT_GT(recall, 0.9) << "false positive rate " << false_positive_rate;
  EXPECT_LT(false_positive_rate, 0.01) << "recall " << recall;
}

TEST(Evaluation, GreedyEpisodesLeaveEveryAgentsTrainingUnchanged) {
  // Each built-in agent's act_greedy draws nothing from its training streams: the training
  // episodes with evaluation after every episode equal those without, bit for bit.
  for (const auto& [agent_label, env_id] : std::vector<std::pair<std::string, std::string>>{
           {"vlearning", "CartPole-v1"}, {"dynaq", "CartPole-v1"}, {"ddpg", "Pendulum-v1"}}) {
    std::vector<EpisodeMetrics> runs[2];
    std::vector<EvaluationMetrics> evals;
    for (int with_eval = 0; with_eval < 2; ++with_eval) {
      std::unique_ptr<Env> env = make_env(env_id), eval_env = make_env(env_id);
      const RunRngs rngs(3);
      const AgentContext c{env->observation_space(), env->action_space(), termination_fn(env_id), rngs,
                           RolloutOptions().strategy("fixed2")};
      std::unique_ptr<Agent> agent = agent_registry().make(agent_label, c);
      ASSERT_TRUE(agent->has_greedy()) << agent_label;
      const LoopOptions o = LoopOptions()
                                .episodes(3)
                                .max_steps(120)
                                .env_seed(rngs.env_seed)
                                .eval_every(with_eval ? 1 : 0)
                                .eval_episodes(1)
                                .eval_env_seed(rngs.eval_env_seed);
      TrainResult r = train_and_evaluate(*env, *eval_env, *agent, o);
      runs[with_eval] = r.episodes;
      if (with_eval) evals = r.evaluations;
    }
    ASSERT_EQ(runs[0].size(), runs[1].size()) << agent_label;
    for (size_t e = 0; e < runs[0].size(); ++e) {
      EXPECT_EQ(runs[0][e].return_, runs[1][e].return_) << agent_label << " episode " << e;
      EXPECT_EQ(runs[0][e].length, runs[1][e].length) << agent_label << " episode " << e;
    }
    EXPECT_EQ(evals.size(), runs[1].size()) << agent_label;
    for (const auto& v : evals) EXPECT_TRUE(std::isfinite(v.return_) && v.length > 0) << agent_label;
  }
}

TEST(Diagnostics, ProbesAndNoveltyLeaveEveryAgentsTrainingUnchanged) {
  // The policy-change probes and the novelty score draw nothing from the training streams:
  // training with both on equals training with both off, bit for bit, and only the diagnostic
  // columns differ (finite with them on, NaN off).
  for (const auto& [agent_label, env_id] : std::vector<std::pair<std::string, std::string>>{
           {"vlearning", "CartPole-v1"}, {"dynaq", "CartPole-v1"}, {"ddpg:learning_starts=40:random_steps=40", "Pendulum-v1"}}) {
    std::vector<EpisodeMetrics> runs[2];
    for (int on = 0; on < 2; ++on) {
      std::unique_ptr<Env> env = make_env(env_id);
      const RunRngs rngs(3);
      const AgentContext c{env->observation_space(), env->action_space(), termination_fn(env_id), rngs,
                           RolloutOptions().strategy("fixed2").novelty_reference(on ? 128 : 0)};
      std::unique_ptr<Agent> agent = agent_registry().make(agent_label, c);
      ASSERT_TRUE(agent->has_greedy_probe()) << agent_label;
      const LoopOptions o = LoopOptions()
                                .episodes(env_id == "Pendulum-v1" ? 2 : 3)
                                .max_steps(env_id == "Pendulum-v1" ? 0 : 150)
                                .env_seed(rngs.env_seed)
                                .probe_states(on ? 32 : 0)
                                .probe_seed(rngs.probe_seed);
      runs[on] = train(*env, *agent, o);
    }
    ASSERT_EQ(runs[0].size(), runs[1].size()) << agent_label;
    const auto same = [](double u, double v) { return u == v || (std::isnan(u) && std::isnan(v)); };
    bool novelty_seen = false;
    for (size_t e = 0; e < runs[0].size(); ++e) {
      const EpisodeMetrics &off = runs[0][e], &on = runs[1][e];
      EXPECT_EQ(off.return_, on.return_) << agent_label << " episode " << e;
      EXPECT_EQ(off.length, on.length) << agent_label << " episode " << e;
      EXPECT_TRUE(same(off.mean_horizon, on.mean_horizon)) << agent_label << " episode " << e;
      EXPECT_TRUE(same(off.mean_value_error, on.mean_value_error)) << agent_label << " episode " << e;
      EXPECT_TRUE(std::isnan(off.policy_change) && std::isnan(off.mean_novelty) && std::isnan(off.mean_real_novelty));
      EXPECT_TRUE(on.policy_change >= 0 && on.policy_change <= 1) << agent_label << " episode " << e << ": " << on.policy_change;
      if (std::isfinite(on.mean_novelty)) {
        novelty_seen = true;
        EXPECT_GE(on.mean_novelty, 0.0);
        EXPECT_TRUE(std::isfinite(on.mean_real_novelty) && on.mean_real_novelty >= 0) << agent_label;
      }
    }
    EXPECT_TRUE(novelty_seen) << agent_label << ": no episode trained on simulated transitions";
  }
}

}  // namespace
}  // namespace ar
