// An agent and a horizon rule written outside the repository against the installed package
// (one umbrella header, two registrations), run by the compare_agents main:
//
//   expected_sarsa --agent expected-sarsa:lr=0.001 --strategies none,fixed2,value-threshold:t=2
//
// ctest installs the package, configures and builds this project against it, and runs it.
#include "agents/adaptive_rollout.h"
#include "experiments/compare_agents_main.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace {

// Expected SARSA with Dyna-style model rollouts: Q(s, .) with MC dropout, targets
// y = r + gamma (1 - terminal) sum_a pi(a | s') Q(s', a) under the epsilon-greedy pi.
class ExpectedSarsa final : public ar::Agent {
 public:
  ExpectedSarsa(const ar::AgentContext& c, double lr, double gamma, double eps_decay)
      : n_(c.actions.n), gamma_(gamma), eps_decay_(eps_decay), rngs_(c.rngs),
        replay_(ar::ReplayOptions(c.observation.dim)), rollout_(c.rollout) {
    if (!c.actions.is_discrete()) throw std::invalid_argument("expected-sarsa: the action space must be discrete");
    const int64_t d = c.observation.dim, n = n_;
    ar::ModelLearnerConfig mc;
    mc.hidden = c.model_hidden;
    mc.uncertainty = c.uncertainty;
    mc.refit_every = c.refit_dynamics_every;
    model_ = std::make_unique<ar::ModelLearner>(
        mc, d, n, [n](const torch::Tensor& a) { return ar::one_hot_actions(a, n); }, rngs_.model_init,
        rollout_.options().termination_);
    q_ = ar::Mlp(ar::MlpOptions(d, n).hidden(64).dropout(0.05), rngs_.model_init);
    opt_ = ar::make_adam(*q_, lr, "Q");
    callbacks_ = model_->rollout_callbacks();
    callbacks_.terminal = model_->imagined_termination(c.terminal);
    callbacks_.policy = [this](const torch::Tensor& s) { return q_->forward(s).argmax(1); };
    callbacks_.value_samples = [this](const torch::Tensor& s, int64_t k) {
      const torch::Tensor x = s.unsqueeze(0).expand({k, s.size(0), s.size(1)});
      return std::get<0>(q_->forward_masked(x, q_->sample_masks(k, rngs_.dropout)).max(2));
    };
    ar::check_target_hook(rollout_, /*agent_has_hook=*/false, "expected-sarsa");
  }
  ExpectedSarsa(const ExpectedSarsa&) = delete;  // the callbacks point at this object

  std::string name() const override { return "expected-sarsa"; }
  void begin_episode(int64_t episode) override {
    epsilon_ = std::max(0.01, std::pow(eps_decay_, static_cast<double>(episode)));
  }
  ar::Action act(const Eigen::VectorXf& obs) override {
    if (ar::uniform01(rngs_.exploration) < epsilon_) return ar::Action::discrete(ar::uniform_int(rngs_.exploration, n_));
    torch::NoGradGuard no_grad;
    const torch::Tensor q = q_->forward(ar::observation_tensor(obs));
    ar::check_finite(q, "Q values");
    return ar::Action::discrete(q.argmax(1).item<int64_t>());
  }
  void observe(const ar::Transition& t) override {
    replay_.add(t.observation, t.action.index, t.reward, t.next_observation, t.terminated, t.truncated);
  }
  ar::UpdateInfo update() override {
    const auto train = [this](const ar::TransitionBatch& t) { train_q(t); };
    return ar::dyna_update(++steps_,
                           ar::DynaParts{*model_, rollout_, replay_, callbacks_, rngs_, /*batch=*/32,
                                         /*rollout_samples=*/32, /*learning_starts=*/32},
                           train, train);
  }

 private:
  void train_q(const ar::TransitionBatch& t) {
    torch::Tensor y;
    {
      torch::NoGradGuard no_grad;
      const torch::Tensor q2 = q_->forward(t.next_states);  // [N, n]
      const torch::Tensor greedy = torch::one_hot(q2.argmax(1), n_).to(torch::kFloat32);
      const torch::Tensor pi = greedy * (1.0 - epsilon_) + epsilon_ / static_cast<double>(n_);
      y = t.rewards + gamma_ * t.terminated.logical_not().to(torch::kFloat32) * (pi * q2).sum(1);
    }
    const torch::Tensor q_sa = q_->forward_sampled(t.states, rngs_.dropout).gather(1, t.actions.unsqueeze(1)).squeeze(1);
    ar::optimize(*opt_, torch::mse_loss(q_sa, y), t.weight);
  }

  int64_t n_;
  double gamma_, eps_decay_;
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

// Stops a row once the normalized value variance exceeds t: trust the rollout only while V is
// sure of where it goes.
class ValueThreshold final : public ar::HorizonRule {
 public:
  ValueThreshold(double t, int64_t cap) : t_(t), cap_(cap) {}
  std::string name() const override { return "value-threshold"; }
  int64_t max_horizon() const override { return cap_; }
  bool needs_value_variance() const override { return true; }
  bool uses_normalizer() const override { return true; }
  torch::Tensor should_stop(const ar::RolloutStepStats& stats, const ar::VarianceNormalizer& norm,
                            at::Generator&) override {
    return norm.value(stats.value_var).gt(t_);
  }

 private:
  double t_;
  int64_t cap_;
};

[[maybe_unused]] const bool rule_registered = ar::horizon_rule_registry().add(
    {"value-threshold", "stop when norm(var_V) > t (out-of-tree example)",
     ar::add_rule_keys({{"t", "1", "threshold on the normalized value variance (> 0)"},
                        {"cap", "", "maximum horizon (default: --max-horizon)"}}),
     [](const ar::Params& p, const ar::RuleContext& c) -> std::unique_ptr<ar::HorizonRule> {
       return std::make_unique<ValueThreshold>(p.real("t", 1e-12, 1e12), ar::rule_cap(p, c));
     }});

[[maybe_unused]] const bool agent_registered = ar::agent_registry().add(
    {"expected-sarsa",
     "Expected SARSA with model rollouts (out-of-tree example); discrete actions",
     {{"lr", "0.001", "Adam learning rate of Q"},
      {"gamma", "0.99", "discount"},
      {"eps_decay", "0.95", "per-episode epsilon decay"}},
     [](const ar::Params& p, const ar::AgentContext& c) -> std::unique_ptr<ar::Agent> {
       return std::make_unique<ExpectedSarsa>(c, p.real("lr", 1e-12, 1), p.real("gamma", 0, 1),
                                              p.real("eps_decay", 1e-12, 1));
     }});

}  // namespace

int main(int argc, char** argv) { return ar::compare_agents_main(argc, argv); }
