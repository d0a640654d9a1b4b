// The agent built in docs/writing-an-agent.md: a small Dyna-style Q-learner written against
// the public API only (ar::Agent, ar::ReplayBuffer, ar::ModelLearner, ar::Rollout, ar::train).
// ctest builds and runs it, so the tutorial cannot rot.
//
//   tutorial_agent --strategy fixed2 --episodes 20
#include "agents/agent_util.h"
#include "agents/model_learner.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/agent.h"
#include "framework/loop.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "models/mlp.h"
#include "models/training.h"

#include <CLI/CLI.hpp>
#include <torch/torch.h>

#include <cstdio>

namespace {

// [1] The agent: everything it learns and every generator it draws from is a member.
class TutorialAgent final : public ar::Agent {
 public:
  TutorialAgent(const ar::Env& env, ar::RolloutOptions rollout, uint64_t seed)
      : n_(env.action_space().n),
        rngs_(seed),
        replay_(ar::ReplayOptions(env.observation_space().dim)),
        rollout_(std::move(rollout)) {
    const int64_t d = env.observation_space().dim, n = n_;
    // [2] The learned model of the env: f and r, trained on real data by ModelLearner.
    model_ = std::make_unique<ar::ModelLearner>(
        ar::ModelLearnerConfig{}, d, n, [n](const torch::Tensor& a) { return ar::one_hot_actions(a, n); },
        rngs_.model_init);
    // [3] The agent's own network: Q(s, .) with MC dropout.
    q_ = ar::Mlp(ar::MlpOptions(d, n).hidden(64).dropout(0.05), rngs_.model_init);
    opt_ = ar::make_adam(*q_, 1e-3, "Q");
    // [4] Plug into the shared rollout: the model callbacks, plus this agent's policy and value
    //     uncertainty (K MC-dropout samples of max_a Q), plus the env's termination function.
    callbacks_ = model_->rollout_callbacks();
    callbacks_.terminal = ar::termination_fn(env.id());
    callbacks_.policy = [this](const torch::Tensor& s) { return q_->forward(s).argmax(1); };
    callbacks_.value_samples = [this](const torch::Tensor& s, int64_t k) {
      const torch::Tensor x = s.unsqueeze(0).expand({k, s.size(0), s.size(1)});
      return std::get<0>(q_->forward_masked(x, q_->sample_masks(k, rngs_.dropout)).max(2));
    };
    // This agent gives dyna_update no TargetHook, so target-expanding rules (steve) are refused.
    ar::check_target_hook(rollout_, /*agent_has_hook=*/false, "tutorial");
  }
  TutorialAgent(const TutorialAgent&) = delete;  // the callbacks point at this object

  std::string name() const override { return "tutorial"; }
  void begin_episode(int64_t episode) override { epsilon_ = std::max(0.05, 0.9 * std::pow(0.9, episode)); }

  // [5] Acting: epsilon-greedy, randomness from the exploration stream.
  ar::Action act(const Eigen::VectorXf& obs) override {
    if (ar::uniform01(rngs_.exploration) < epsilon_) return ar::Action::discrete(ar::uniform_int(rngs_.exploration, n_));
    torch::NoGradGuard no_grad;
    return ar::Action::discrete(q_->forward(ar::observation_tensor(obs)).argmax(1).item<int64_t>());
  }

  void observe(const ar::Transition& t) override {
    replay_.add(t.observation, t.action.index, t.reward, t.next_observation, t.terminated, t.truncated);
  }

  // [6] Learning: the shared Dyna step (models and Q on real data, then Q on imagined data
  //     from the rollout); the agent supplies only how Q learns from a batch.
  ar::UpdateInfo update() override {
    const auto train = [this](const ar::TransitionBatch& t) {
      train_q(t.states, t.actions, t.rewards, t.next_states, t.terminated, t.weight);
    };
    return ar::dyna_update(++steps_,
                           ar::DynaParts{*model_, rollout_, replay_, callbacks_, rngs_, /*batch=*/32,
                                         /*rollout_samples=*/32, /*learning_starts=*/32},
                           train, train);
  }

 private:
  void train_q(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& r, const torch::Tensor& s2,
               const torch::Tensor& terminal, double weight) {
    torch::Tensor y;
    {
      torch::NoGradGuard no_grad;
      y = r + 0.99 * terminal.logical_not().to(torch::kFloat32) * std::get<0>(q_->forward(s2).max(1));
    }
    const torch::Tensor q_sa = q_->forward_sampled(s, rngs_.dropout).gather(1, a.unsqueeze(1)).squeeze(1);
    // A simulated batch's weight (1 unless the rollout's sim_update is "weight").
    ar::optimize(*opt_, torch::mse_loss(q_sa, y), weight);
  }

  int64_t n_;
  ar::RunRngs rngs_;
  ar::ReplayBuffer replay_;
  ar::Rollout rollout_;
  std::unique_ptr<ar::ModelLearner> model_;
  ar::Mlp q_{nullptr};
  std::unique_ptr<ar::Adam> opt_;
  ar::RolloutModels callbacks_;
  double epsilon_ = 1.0;
  int64_t steps_ = 0;
};

}  // namespace

// [7] Running it: the shared loop, any env, any strategy.
int main(int argc, char** argv) {
  CLI::App app{"The tutorial agent of docs/writing-an-agent.md."};
  std::string strategy = "fixed2", env_id = "CartPole-v1";
  int64_t episodes = 20, seed = 0;
  app.add_option("--strategy", strategy, "a rollout strategy label (docs/rollout-rules.md)")->capture_default_str();
  app.add_option("--env", env_id, "a discrete-action env")->capture_default_str();
  app.add_option("--episodes", episodes, "episodes")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  app.add_option("--seed", seed, "seed")->capture_default_str()->check(CLI::Range(int64_t{0}, int64_t{1} << 53));
  app.set_config("--config", "", "read flags from a TOML file (command-line flags override it)");
  app.allow_config_extras(CLI::config_extras_mode::error);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help exits 0; every bad flag exits 2, like the project's mains.
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    ar::configure_threads(1);
    std::unique_ptr<ar::Env> env = ar::make_env(env_id);
    TutorialAgent agent(*env, ar::rollout_options_from_label(strategy), static_cast<uint64_t>(seed));
    for (const ar::EpisodeMetrics& m :
         ar::train(*env, agent, ar::LoopOptions().episodes(episodes).env_seed(static_cast<uint64_t>(seed)))) {
      std::printf("episode %lld return %.0f horizon %.2f\n", static_cast<long long>(m.episode), m.return_,
                  m.mean_horizon);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tutorial_agent: %s\n", e.what());
    return 2;
  }
  return 0;
}
