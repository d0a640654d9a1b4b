#pragma once
/// \file
/// DDPG-style actor-critic for continuous actions: deterministic actor, critic Q(s, a) with MC
/// dropout, target networks with soft updates, Gaussian exploration noise, trained on real
/// transitions and on imagined ones from the shared rollout component (the rollout policy is
/// the actor; the value uncertainty is Q(s, actor(s)) over K MC-dropout samples).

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

/// DDPG hyperparameters (Lillicrap et al. 2016, with the widths and rates common for Pendulum).
struct DdpgConfig {
  /// f and r.
  ModelLearnerConfig model;
  /// Actor and critic hidden widths. Default: 64.
  int64_t actor_hidden = 64, critic_hidden = 64;
  /// Hidden layers of actor and critic. Default: 2.
  int64_t hidden_layers = 2;
  /// MC-dropout probability of the critic. Default: 0.05.
  double critic_dropout = 0.05;
  /// Adam learning rates. Default: 1e-3 each.
  double actor_lr = 1e-3, critic_lr = 1e-3;
  /// Soft target update rate. Default: 0.005.
  double tau = 0.005;
  /// Discount. Default: 0.99.
  double gamma = 0.99;
  /// Exploration noise sd as a fraction of the action half-range. Default: 0.1.
  double exploration_noise = 0.1;
  /// Uniformly random actions for this many env steps before the actor acts. Default: 1000.
  int64_t random_steps = 1000;
  /// N real transitions per step. Default: 64.
  int64_t batch = 64;
  /// N_rollout simulated transitions per step. Default: 64.
  int64_t rollout_samples = 64;
  /// Replay capacity. Default: 200000.
  int64_t capacity = 200000;
  /// Learning starts at max(learning_starts, batch) stored transitions. Default: 1000.
  int64_t learning_starts = 1000;
  /// The critic's uncertainty source: "dropout" (one MC-dropout critic, default) or
  /// "ensemble:e=5" (E critics, each with its own target network, trained on its own
  /// with-replacement resample of each minibatch; the actor ascends the critics' mean).
  std::string critic_uncertainty = "dropout";
  /// Strategy and K.
  RolloutOptions rollout;
  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// DDPG on a continuous-action env (box bounds from the action space).
class DdpgAgent final : public Agent {
 public:
  /// `rollout`, when given, replaces the one config.rollout describes.
  DdpgAgent(DdpgConfig config, const ObservationSpace& obs, const ActionSpace& actions, TerminationFn terminal,
            const RunRngs& rngs, std::unique_ptr<Rollout> rollout = nullptr);
  DdpgAgent(const DdpgAgent&) = delete;
  DdpgAgent& operator=(const DdpgAgent&) = delete;

  std::string name() const override { return "ddpg"; }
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

  /// The actor's action without noise: states [B, D] -> actions [B, A] inside the bounds.
  torch::Tensor policy(const torch::Tensor& states) const;
  /// Critic without dropout (the members' mean): states [B, D], actions [B, A] -> [B].
  torch::Tensor critic(const torch::Tensor& states, const torch::Tensor& actions) const;
  /// Targets r + gamma * (1 - terminal) * Q_target(s', actor_target(s')) of critic member
  /// `member`'s target network -> [N].
  torch::Tensor critic_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                               const torch::Tensor& terminal, size_t member = 0) const;
  /// One critic step toward critic_targets (dropout on), one actor step on -Q(s, actor(s)),
  /// both losses weighted by `weight` (TransitionBatch::weight), then a soft update of both
  /// targets. Returns the unweighted critic loss.
  double train_step(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& rewards,
                    const torch::Tensor& next_states, const torch::Tensor& terminal, double weight = 1.0);
  /// The same step with given critic targets y [N] (STEVE's), shared by the critic members.
  double train_step_on(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y);
  /// K samples of Q(s, actor(s)): states [B, D] -> [K, B] (MC-dropout mask k, or critic k mod E).
  torch::Tensor value_samples(const torch::Tensor& states, int64_t k);

  const Mlp& actor() const { return actor_; }
  const Mlp& actor_target() const { return actor_target_; }
  /// Critic member `member`'s online and target networks (one under MC dropout).
  const Mlp& critic_net(size_t member = 0) const { return critics_.at(member); }
  const Mlp& critic_target(size_t member = 0) const { return critic_targets_.at(member); }
  int64_t critic_members() const { return static_cast<int64_t>(critics_.size()); }
  const Rollout& rollout() const { return *rollout_; }
  Rollout& rollout() { return *rollout_; }

 private:
  torch::Tensor scale(const torch::Tensor& raw) const;  // tanh(raw) into [low, high]
  // Member j steps toward ys[j], then the actor step and the soft target updates.
  double train_critics(const torch::Tensor& states, const torch::Tensor& actions, const std::vector<torch::Tensor>& ys,
                       double weight);
  DdpgConfig config_;
  int64_t state_dim_, action_dim_;
  torch::Tensor low_, high_;
  RunRngs rngs_;
  std::unique_ptr<ModelLearner> model_;
  // Sum over members of net_j(x) / E for the critics (E = 1: the one critic's output itself).
  torch::Tensor critic_mean(const std::vector<Mlp>& nets, const torch::Tensor& x) const;
  ValueSourceSpec critic_spec_;
  Mlp actor_{nullptr}, actor_target_{nullptr};
  std::vector<Mlp> critics_, critic_targets_;
  std::unique_ptr<Adam> opt_actor_;
  std::vector<std::unique_ptr<Adam>> opt_critics_;
  ReplayBuffer replay_;
  std::unique_ptr<Rollout> rollout_;
  RolloutModels models_;
  int64_t env_steps_ = 0;
};

}  // namespace ar
