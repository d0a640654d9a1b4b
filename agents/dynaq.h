#pragma once
/// \file
/// Dyna-Q: a DQN-style Q-network with MC dropout (replay, target network, epsilon-greedy),
/// trained on real transitions and on imagined ones from the shared rollout component. The
/// rollout policy is greedy in Q; the value-uncertainty callback is max_a Q(s, a) over K
/// MC-dropout samples.

#include "agents/model_learner.h"
#include "envs/env.h"
#include "envs/termination.h"
#include "framework/agent.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/seeding.h"
#include "models/mlp.h"

#include "models/training.h"

#include <memory>

namespace ar {

/// Dyna-Q hyperparameters.
struct DynaQConfig {
  /// f and r (the paper's small models).
  ModelLearnerConfig model;
  /// Q-network hidden width. Default: 64 (CartPole/Acrobot need more than V's input width).
  int64_t q_hidden = 64;
  /// Q-network hidden layers. Default: 2.
  int64_t q_hidden_layers = 2;
  /// MC-dropout probability of Q. Default: 0.05 (the paper's dropout for V).
  double q_dropout = 0.05;
  /// Adam learning rate of Q. Default: 1e-3.
  double q_lr = 1e-3;
  /// N real transitions per step. Default: 32.
  int64_t batch = 32;
  /// N_rollout simulated transitions per step. Default: 32.
  int64_t rollout_samples = 32;
  /// Discount. Default: 0.99.
  double gamma = 0.99;
  /// eps = max(eps_end, eps_start * eps_decay^episode). Defaults 1.0, 0.01, 0.95.
  double eps_start = 1.0, eps_end = 0.01, eps_decay = 0.95;
  /// Replay capacity. Default: 200000.
  int64_t capacity = 200000;
  /// Learning starts at max(learning_starts, batch) stored transitions. Default: 32.
  int64_t learning_starts = 32;
  /// Env steps between hard copies of Q into the target network. Default: 200.
  int64_t target_update_every = 200;
  /// Q's uncertainty source: "dropout" (one MC-dropout Q, default) or "ensemble:e=5" (E Q
  /// networks, each with its own target network; member j trains on its own with-replacement
  /// resample of each minibatch toward its own target, as in bootstrapped DQN; the policy is
  /// greedy on the members' mean).
  std::string q_uncertainty = "dropout";
  /// Strategy and K (particles, MC samples).
  RolloutOptions rollout;
  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// Dyna-Q on a discrete-action env.
class DynaQAgent final : public Agent {
 public:
  /// `rollout`, when given, replaces the one config.rollout describes.
  DynaQAgent(DynaQConfig config, const ObservationSpace& obs, const ActionSpace& actions, TerminationFn terminal,
             const RunRngs& rngs, std::unique_ptr<Rollout> rollout = nullptr);
  DynaQAgent(const DynaQAgent&) = delete;
  DynaQAgent& operator=(const DynaQAgent&) = delete;

  std::string name() const override { return "dynaq"; }
  void begin_episode(int64_t episode) override;
  Action act(const Eigen::VectorXf& observation) override;
  bool has_greedy() const override { return true; }
  /// No exploration; draws (if any) from RunRngs::evaluation only.
  Action act_greedy(const Eigen::VectorXf& observation) override;
  bool has_greedy_probe() const override { return true; }
  std::vector<Action> greedy_probe(const std::vector<Eigen::VectorXf>& states, uint64_t seed) override;
  void observe(const Transition& transition) override;
  UpdateInfo update() override;
  bool can_checkpoint() const override { return true; }
  ModelAccess model_access() const override { return {&models_, rollout_.get(), &replay_, config_.gamma}; }
  void serialize(StateArchive& archive) override;

  /// Q(s, .) of the online network without dropout (the members' mean for an ensemble):
  /// states [B, D] -> [B, n_actions].
  torch::Tensor q_values(const torch::Tensor& states) const;
  /// Targets r + gamma * (1 - terminal) * max_a Q_target(s', a) of member `member`'s target
  /// network: rewards [N], next states [N, D], terminal [N] bool -> [N]. The target network runs
  /// without dropout.
  torch::Tensor q_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                          const torch::Tensor& terminal, size_t member = 0) const;
  /// One Adam step of every member's Q(s, a) toward its q_targets, the loss weighted by
  /// `weight` (TransitionBatch::weight). actions [N] int64. Returns the mean unweighted loss.
  double train_q(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& rewards,
                 const torch::Tensor& next_states, const torch::Tensor& terminal, double weight = 1.0);
  /// The same toward given targets y [N] (STEVE's), shared by the members.
  double train_q_on(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y);
  /// K samples of max_a Q(s, a): states [B, D] -> [K, B] (the rollout's value uncertainty):
  /// MC-dropout mask k, or member k mod E.
  torch::Tensor value_samples(const torch::Tensor& states, int64_t k);
  /// Q's members (one under MC dropout).
  int64_t members() const { return static_cast<int64_t>(qs_.size()); }

  double epsilon() const { return epsilon_; }
  /// Member `member`'s online and target Q networks (member 0: the only one under MC dropout).
  const Mlp& q(size_t member = 0) const { return qs_.at(member); }
  const Mlp& q_target(size_t member = 0) const { return q_targets_.at(member); }
  const Rollout& rollout() const { return *rollout_; }
  Rollout& rollout() { return *rollout_; }
  const RolloutModels& rollout_models() const { return models_; }

 private:
  DynaQConfig config_;
  int64_t state_dim_, n_actions_;
  RunRngs rngs_;
  std::unique_ptr<ModelLearner> model_;
  // Member j's one step toward targets y [N] (on its bootstrap resample), loss weighted by `weight`.
  double train_member(size_t j, const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y,
                      double weight);
  // A with-replacement resample of N rows for an ensemble member, undefined when none applies.
  torch::Tensor member_rows(int64_t n);

  ValueSourceSpec q_spec_;
  std::vector<Mlp> qs_, q_targets_;
  std::vector<std::unique_ptr<Adam>> opts_;
  ReplayBuffer replay_;
  std::unique_ptr<Rollout> rollout_;
  RolloutModels models_;
  double epsilon_ = 1.0;
  int64_t env_steps_ = 0;
};

}  // namespace ar
