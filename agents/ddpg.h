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
  void observe(const Transition& transition) override;
  UpdateInfo update() override;

  /// The actor's action without noise: states [B, D] -> actions [B, A] inside the bounds.
  torch::Tensor policy(const torch::Tensor& states) const;
  /// Critic without dropout: states [B, D], actions [B, A] -> [B].
  torch::Tensor critic(const torch::Tensor& states, const torch::Tensor& actions) const;
  /// Targets r + gamma * (1 - terminal) * Q_target(s', actor_target(s')) -> [N].
  torch::Tensor critic_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                               const torch::Tensor& terminal) const;
  /// One critic step toward critic_targets (dropout on), one actor step on -Q(s, actor(s)),
  /// then a soft update of both targets. Returns the critic loss.
  double train_step(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& rewards,
                    const torch::Tensor& next_states, const torch::Tensor& terminal);
  /// The same step with given critic targets y [N] (STEVE's).
  double train_step_on(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y);
  /// K MC-dropout samples of Q(s, actor(s)): states [B, D] -> [K, B].
  torch::Tensor value_samples(const torch::Tensor& states, int64_t k);

  const Mlp& actor() const { return actor_; }
  const Mlp& actor_target() const { return actor_target_; }
  const Mlp& critic_net() const { return critic_; }
  const Mlp& critic_target() const { return critic_target_; }
  const Rollout& rollout() const { return *rollout_; }
  Rollout& rollout() { return *rollout_; }

 private:
  torch::Tensor scale(const torch::Tensor& raw) const;  // tanh(raw) into [low, high]
  DdpgConfig config_;
  int64_t state_dim_, action_dim_;
  torch::Tensor low_, high_;
  RunRngs rngs_;
  std::unique_ptr<ModelLearner> model_;
  Mlp actor_{nullptr}, actor_target_{nullptr}, critic_{nullptr}, critic_target_{nullptr};
  std::unique_ptr<Adam> opt_actor_, opt_critic_;
  ReplayBuffer replay_;
  std::unique_ptr<Rollout> rollout_;
  RolloutModels models_;
  int64_t env_steps_ = 0;
};

}  // namespace ar
