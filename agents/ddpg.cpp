#include "agents/ddpg.h"

#include "agents/agent_util.h"
#include "models/training.h"

#include <torch/torch.h>

#include <stdexcept>

namespace ar {

void DdpgConfig::validate() const {
  ConfigChecker c("DdpgConfig");
  c.positive("actor_hidden", actor_hidden).positive("critic_hidden", critic_hidden).positive("hidden_layers", hidden_layers);
  c.probability("critic_dropout", critic_dropout).positive_real("actor_lr", actor_lr).positive_real("critic_lr", critic_lr);
  c.decay("tau", tau).unit("gamma", gamma).unit("exploration_noise", exploration_noise);
  c.non_negative("random_steps", random_steps).positive("batch", batch).positive("rollout_samples", rollout_samples);
  c.at_least("capacity", capacity, batch, "batch").positive("learning_starts", learning_starts);
  model.validate();
  rollout.validate();
}

DdpgAgent::DdpgAgent(DdpgConfig config, const ObservationSpace& obs, const ActionSpace& actions, TerminationFn terminal,
                     const RunRngs& rngs, std::unique_ptr<Rollout> rollout)
    : config_((config.validate(), std::move(config))),
      state_dim_(obs.dim),
      action_dim_(actions.dim),
      rngs_(rngs),
      replay_(ReplayOptions(obs.dim).action_dim(std::max<int64_t>(actions.dim, 1)).capacity(config_.capacity)),
      rollout_(make_agent_rollout(config_.rollout, std::move(rollout))) {
  if (actions.is_discrete()) throw std::invalid_argument("DdpgAgent: the action space must be continuous");
  if (!terminal) throw std::invalid_argument("DdpgAgent: the termination function is not set");
  low_ = torch::from_blob(const_cast<double*>(actions.low.data()), {action_dim_}, torch::kDouble).to(torch::kFloat32);
  high_ = torch::from_blob(const_cast<double*>(actions.high.data()), {action_dim_}, torch::kDouble).to(torch::kFloat32);
  model_ = std::make_unique<ModelLearner>(
      config_.model, state_dim_, action_dim_, [](const torch::Tensor& a) { return a.to(torch::kFloat32); },
      rngs_.model_init);
  const MlpOptions ao =
      MlpOptions(state_dim_, action_dim_).hidden(config_.actor_hidden).hidden_layers(config_.hidden_layers).dropout(0.0);
  const MlpOptions co = MlpOptions(state_dim_ + action_dim_, 1)
                            .hidden(config_.critic_hidden)
                            .hidden_layers(config_.hidden_layers)
                            .dropout(config_.critic_dropout);
  actor_ = Mlp(ao, rngs_.model_init);
  actor_target_ = Mlp(ao, rngs_.model_init);
  critic_ = Mlp(co, rngs_.model_init);
  critic_target_ = Mlp(co, rngs_.model_init);
  hard_update(*actor_target_, *actor_);
  hard_update(*critic_target_, *critic_);
  opt_actor_ = make_adam(*actor_, config_.actor_lr);
  opt_critic_ = make_adam(*critic_, config_.critic_lr);

  models_ = model_->rollout_callbacks();
  models_.terminal = std::move(terminal);
  models_.policy = [this](const torch::Tensor& s) { return policy(s); };
  models_.value_samples = [this](const torch::Tensor& s, int64_t k) { return value_samples(s, k); };
  // STEVE's candidates bootstrap from what critic_targets bootstraps from: the target networks.
  models_.paired_value_samples = [this](const torch::Tensor& p) {
    torch::NoGradGuard no_grad;
    const torch::Tensor x = torch::cat({p, scale(actor_target_->forward(p))}, -1);
    return critic_target_->forward_masked(x, critic_target_->sample_masks(p.size(0), rngs_.dropout)).squeeze(-1);
  };
  models_.value_mean = [this](const torch::Tensor& s) { return critic(s, policy(s)); };
}

torch::Tensor DdpgAgent::scale(const torch::Tensor& raw) const {
  return (low_ + high_) / 2 + (high_ - low_) / 2 * torch::tanh(raw);
}

torch::Tensor DdpgAgent::policy(const torch::Tensor& states) const {
  torch::NoGradGuard no_grad;
  return scale(actor_->forward(states));
}

torch::Tensor DdpgAgent::critic(const torch::Tensor& states, const torch::Tensor& actions) const {
  torch::NoGradGuard no_grad;
  return critic_->forward(torch::cat({states, actions}, -1)).squeeze(-1);
}

torch::Tensor DdpgAgent::critic_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                                        const torch::Tensor& terminal) const {
  torch::NoGradGuard no_grad;
  const torch::Tensor a2 = scale(actor_target_->forward(next_states));
  const torch::Tensor q2 = critic_target_->forward(torch::cat({next_states, a2}, -1)).squeeze(-1);
  return rewards + config_.gamma * terminal.logical_not().to(torch::kFloat32) * q2;
}

double DdpgAgent::train_step(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& rewards,
                             const torch::Tensor& next_states, const torch::Tensor& terminal) {
  return train_step_on(states, actions, critic_targets(rewards, next_states, terminal));
}

double DdpgAgent::train_step_on(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y) {
  const torch::Tensor q = critic_->forward_sampled(torch::cat({states, actions}, -1), rngs_.dropout).squeeze(-1);
  const double critic_loss = optimize(*opt_critic_, torch::mse_loss(q, y));
  // The actor follows the critic's deterministic mean; the critic's gradients from this loss
  // are cleared by its own zero_grad before its next step.
  const torch::Tensor qa = critic_->forward(torch::cat({states, scale(actor_->forward(states))}, -1));
  optimize(*opt_actor_, -qa.mean());
  soft_update(*actor_target_, *actor_, config_.tau);
  soft_update(*critic_target_, *critic_, config_.tau);
  return critic_loss;
}

torch::Tensor DdpgAgent::value_samples(const torch::Tensor& states, int64_t k) {
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::cat({states, policy(states)}, -1);
  return critic_->forward_weight_samples(x, critic_->sample_masks(k, rngs_.dropout)).squeeze(-1);
}

Action DdpgAgent::act(const Eigen::VectorXf& observation) {
  torch::Tensor a;
  if (env_steps_ < config_.random_steps) {
    a = low_ + (high_ - low_) * torch::rand({action_dim_}, rngs_.exploration);
  } else {
    const torch::Tensor noise = torch::randn({action_dim_}, rngs_.exploration) * config_.exploration_noise;
    a = torch::max(torch::min(policy(observation_tensor(observation))[0] + noise * (high_ - low_) / 2, high_), low_);
  }
  const torch::Tensor ad = a.to(torch::kDouble).contiguous();
  return Action::continuous(Eigen::Map<const Eigen::VectorXd>(ad.data_ptr<double>(), action_dim_));
}

void DdpgAgent::observe(const Transition& t) {
  replay_.add(t.observation, Eigen::VectorXf(t.action.value.cast<float>()), t.reward, t.next_observation, t.terminated,
              t.truncated);
}

UpdateInfo DdpgAgent::update() {
  ++env_steps_;
  const auto train = [this](const TransitionBatch& t) {
    train_step(t.states, t.actions, t.rewards, t.next_states, t.terminated);
  };
  return dyna_update(env_steps_,
                     DynaParts{*model_, *rollout_, replay_, models_, rngs_, config_.batch, config_.rollout_samples,
                               config_.learning_starts},
                     train, train,
                     TargetHook{config_.gamma, [this](const TransitionBatch& t, const torch::Tensor& y) {
                                  train_step_on(t.states, t.actions, y);
                                }});
}

}  // namespace ar
