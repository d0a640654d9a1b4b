#include "agents/ddpg.h"

#include "models/state.h"

#include "agents/agent_util.h"
#include "models/training.h"

#include <torch/torch.h>

#include <cmath>

#include <stdexcept>

namespace ar {

void DdpgConfig::validate() const {
  ConfigChecker c("DdpgConfig");
  c.positive("actor_hidden", actor_hidden).positive("critic_hidden", critic_hidden).positive("hidden_layers", hidden_layers);
  c.probability("critic_dropout", critic_dropout).learning_rate("actor_lr", actor_lr).learning_rate("critic_lr", critic_lr);
  c.decay("tau", tau).unit("gamma", gamma).unit("exploration_noise", exploration_noise);
  c.non_negative("random_steps", random_steps).positive("batch", batch).positive("rollout_samples", rollout_samples);
  c.at_least("capacity", capacity, batch, "batch").positive("learning_starts", learning_starts);
  value_source_spec(critic_uncertainty);
  model.validate();
  rollout.validate();
  check_sim_update(rollout, rollout_samples, "DdpgConfig");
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
  {
    const ValueSourceSpec q = value_source_spec(config_.critic_uncertainty);
    const int64_t ef = dynamics_members(config_.model.uncertainty);
    MemoryEstimate{obs.dim, actions.dim, config_.capacity, rollout_->options().particles_,
                   std::max(config_.batch, config_.rollout_samples),
                   {{config_.model.hidden, config_.model.hidden_layers, ef + 1},
                    {config_.critic_hidden, config_.hidden_layers, 2 * q.members},
                    {config_.actor_hidden, config_.hidden_layers, 2}}}
        .check("DdpgAgent");
  }
  low_ = torch::from_blob(const_cast<double*>(actions.low.data()), {action_dim_}, torch::kDouble).to(torch::kFloat32);
  high_ = torch::from_blob(const_cast<double*>(actions.high.data()), {action_dim_}, torch::kDouble).to(torch::kFloat32);
  model_ = std::make_unique<ModelLearner>(
      config_.model, state_dim_, action_dim_, [](const torch::Tensor& a) { return a.to(torch::kFloat32); },
      rngs_.model_init, rollout_->options().termination_);
  const MlpOptions ao =
      MlpOptions(state_dim_, action_dim_).hidden(config_.actor_hidden).hidden_layers(config_.hidden_layers).dropout(0.0);
  critic_spec_ = value_source_spec(config_.critic_uncertainty);
  const MlpOptions co = MlpOptions(state_dim_ + action_dim_, 1)
                            .hidden(config_.critic_hidden)
                            .hidden_layers(config_.hidden_layers)
                            .dropout(critic_spec_.dropout >= 0 ? critic_spec_.dropout : config_.critic_dropout);
  actor_ = Mlp(ao, rngs_.model_init);
  actor_target_ = Mlp(ao, rngs_.model_init);
  for (int64_t j = 0; j < critic_spec_.members; ++j) {
    critics_.emplace_back(co, rngs_.model_init);
    critic_targets_.emplace_back(co, rngs_.model_init);
  }
  hard_update(*actor_target_, *actor_);
  for (size_t j = 0; j < critics_.size(); ++j) hard_update(*critic_targets_[j], *critics_[j]);
  opt_actor_ = make_adam(*actor_, config_.actor_lr, "actor");
  for (size_t j = 0; j < critics_.size(); ++j) {
    opt_critics_.push_back(
        make_adam(*critics_[j], config_.critic_lr, critics_.size() == 1 ? "critic" : "critic " + std::to_string(j)));
  }

  models_ = model_->rollout_callbacks();
  models_.terminal = model_->imagined_termination(std::move(terminal));
  models_.policy = [this](const torch::Tensor& s) { return policy(s); };
  models_.value_samples = [this](const torch::Tensor& s, int64_t k) { return value_samples(s, k); };
  // STEVE's candidates bootstrap from what critic_targets bootstraps from: the target networks.
  models_.paired_value_samples = [this](const torch::Tensor& p) {
    torch::NoGradGuard no_grad;
    const torch::Tensor x = torch::cat({p, scale(actor_target_->forward(p))}, -1);
    const auto e = static_cast<int64_t>(critic_targets_.size());
    const int64_t k = p.size(0);
    if (e == 1) return critic_targets_[0]->forward_masked(x, critic_targets_[0]->sample_masks(k, rngs_.dropout)).squeeze(-1);
    return scatter_members(e, k, {p.size(1)}, [&](int64_t j, const torch::Tensor& idx) {
      const Mlp& net = critic_targets_[static_cast<size_t>(j)];
      const torch::Tensor xj = x.index_select(0, idx);
      const torch::Tensor q = net->options().dropout() > 0 ? net->forward_masked(xj, net->sample_masks(idx.size(0), rngs_.dropout))
                                                            : net->forward(xj);
      return q.squeeze(-1);
    });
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

torch::Tensor DdpgAgent::critic_mean(const std::vector<Mlp>& nets, const torch::Tensor& x) const {
  if (nets.size() == 1) return nets[0]->forward(x);
  torch::Tensor sum = nets[0]->forward(x);
  for (size_t j = 1; j < nets.size(); ++j) sum = sum + nets[j]->forward(x);
  return sum / static_cast<double>(nets.size());
}

torch::Tensor DdpgAgent::critic(const torch::Tensor& states, const torch::Tensor& actions) const {
  torch::NoGradGuard no_grad;
  return critic_mean(critics_, torch::cat({states, actions}, -1)).squeeze(-1);
}

torch::Tensor DdpgAgent::critic_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                                        const torch::Tensor& terminal, size_t member) const {
  torch::NoGradGuard no_grad;
  const torch::Tensor a2 = scale(actor_target_->forward(next_states));
  const torch::Tensor q2 = critic_targets_.at(member)->forward(torch::cat({next_states, a2}, -1)).squeeze(-1);
  return rewards + config_.gamma * terminal.logical_not().to(torch::kFloat32) * q2;
}

double DdpgAgent::train_step(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& rewards,
                             const torch::Tensor& next_states, const torch::Tensor& terminal, double weight) {
  std::vector<torch::Tensor> ys;
  for (size_t j = 0; j < critics_.size(); ++j) ys.push_back(critic_targets(rewards, next_states, terminal, j));
  return train_critics(states, actions, ys, weight);
}

double DdpgAgent::train_step_on(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y) {
  return train_critics(states, actions, std::vector<torch::Tensor>(critics_.size(), y), 1.0);
}

double DdpgAgent::train_critics(const torch::Tensor& states, const torch::Tensor& actions, const std::vector<torch::Tensor>& ys,
                                double weight) {
  const torch::Tensor x = torch::cat({states, actions}, -1);
  double critic_loss = 0.0;
  for (size_t j = 0; j < critics_.size(); ++j) {
    // An ensemble member's own with-replacement resample of the minibatch.
    const torch::Tensor rows = critics_.size() > 1 && critic_spec_.bootstrap
                                   ? torch::randint(x.size(0), {x.size(0)}, rngs_.dropout, torch::kLong)
                                   : torch::Tensor();
    const torch::Tensor xj = rows.defined() ? x.index_select(0, rows) : x;
    const torch::Tensor yj = rows.defined() ? ys[j].index_select(0, rows) : ys[j];
    const torch::Tensor target = yj.to(torch::kFloat32).unsqueeze(1);
    critic_loss += optimize(*opt_critics_[j], [&] { return critics_[j]->mse_backward(xj, target, rngs_.dropout); }, weight);
  }
  // The actor follows the critics' deterministic mean: loss -mean_i Q(s_i, scale(actor(s_i))),
  // its gradient by hand, through the critics' inputs only (their parameters get none).
  torch::NoGradGuard no_grad;
  const int64_t n = states.size(0);
  const torch::Tensor t = torch::tanh(actor_->forward(states));
  const torch::Tensor half = (high_ - low_) / 2;
  const torch::Tensor xa = torch::cat({states, (low_ + high_) / 2 + half * t}, -1);
  const double loss = -critic_mean(critics_, xa).mean().item<double>();
  const torch::Tensor dq = torch::full({n, 1}, -1.0 / static_cast<double>(n * static_cast<int64_t>(critics_.size())));
  torch::Tensor da = torch::zeros({n, action_dim_});
  for (Mlp& c : critics_) da.add_(c->backward_from(xa, dq, /*params=*/false, /*input_grad=*/true).narrow(1, state_dim_, action_dim_));
  const torch::Tensor draw = da * half * (1 - t * t);
  optimize(*opt_actor_, [&] {
    actor_->backward_from(states, draw, /*params=*/true, /*input_grad=*/false);
    return loss;
  }, weight);
  soft_update(*actor_target_, *actor_, config_.tau);
  for (size_t j = 0; j < critics_.size(); ++j) soft_update(*critic_targets_[j], *critics_[j], config_.tau);
  return critic_loss / static_cast<double>(critics_.size());
}

torch::Tensor DdpgAgent::value_samples(const torch::Tensor& states, int64_t k) {
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::cat({states, policy(states)}, -1);
  const auto e = static_cast<int64_t>(critics_.size());
  if (e == 1) return critics_[0]->forward_weight_samples(x, critics_[0]->sample_masks(k, rngs_.dropout)).squeeze(-1);
  return scatter_members(e, k, {states.size(0)}, [&](int64_t j, const torch::Tensor& idx) {
    const Mlp& net = critics_[static_cast<size_t>(j)];
    return net->options().dropout() > 0
               ? net->forward_weight_samples(x, net->sample_masks(idx.size(0), rngs_.dropout)).squeeze(-1)
               : net->forward(x).squeeze(-1).unsqueeze(0).expand({idx.size(0), states.size(0)});
  });
}

namespace {
// An action tensor [A] as the env's Action (double values).
Action continuous_action(const torch::Tensor& a) {
  const torch::Tensor ad = a.to(torch::kDouble).contiguous();
  return Action::continuous(Eigen::Map<const Eigen::VectorXd>(ad.data_ptr<double>(), ad.numel()));
}
}  // namespace

Action DdpgAgent::act_greedy(const Eigen::VectorXf& observation) {
  const torch::Tensor mean = policy(observation_tensor(observation));
  check_finite(mean, "actor actions");
  return continuous_action(torch::max(torch::min(mean[0], high_), low_));
}

Action DdpgAgent::act(const Eigen::VectorXf& observation) {
  torch::Tensor a;
  if (env_steps_ < config_.random_steps) {
    a = low_ + (high_ - low_) * torch::rand({action_dim_}, rngs_.exploration);
  } else {
    const torch::Tensor noise = torch::randn({action_dim_}, rngs_.exploration) * config_.exploration_noise;
    const torch::Tensor mean = policy(observation_tensor(observation));
    check_finite(mean, "actor actions");
    a = torch::max(torch::min(mean[0] + noise * (high_ - low_) / 2, high_), low_);
  }
  return continuous_action(a);
}

std::vector<Action> DdpgAgent::greedy_probe(const std::vector<Eigen::VectorXf>& states, uint64_t) {
  // The actor is deterministic: nothing to draw.
  const torch::Tensor mean = policy(observation_batch(states));
  check_finite(mean, "actor actions");
  std::vector<Action> out;
  for (int64_t i = 0; i < mean.size(0); ++i) out.push_back(continuous_action(torch::max(torch::min(mean[i], high_), low_)));
  return out;
}

void DdpgAgent::observe(const Transition& t) {
  replay_.add(t.observation, Eigen::VectorXf(t.action.value.cast<float>()), t.reward, t.next_observation, t.terminated,
              t.truncated);
}

UpdateInfo DdpgAgent::update() {
  ++env_steps_;
  const auto train = [this](const TransitionBatch& t) {
    train_step(t.states, t.actions, t.rewards, t.next_states, t.terminated, t.weight);
  };
  return dyna_update(env_steps_,
                     DynaParts{*model_, *rollout_, replay_, models_, rngs_, config_.batch, config_.rollout_samples,
                               config_.learning_starts},
                     train, train,
                     TargetHook{config_.gamma, [this](const TransitionBatch& t, const torch::Tensor& y) {
                                  train_step_on(t.states, t.actions, y);
                                }});
}

void DdpgAgent::serialize(StateArchive& archive) {
  archive.expect("agent", name());
  archive.expect("critics", std::to_string(critics_.size()));
  archive.object("rngs", rngs_);
  archive.object("model", *model_);
  archive.module("actor", *actor_);
  archive.module("actor_target", *actor_target_);
  archive.object("opt_actor", *opt_actor_);
  for (size_t j = 0; j < critics_.size(); ++j) {
    archive.module("critic" + std::to_string(j), *critics_[j]);
    archive.module("critic_target" + std::to_string(j), *critic_targets_[j]);
    archive.object("opt_critic" + std::to_string(j), *opt_critics_[j]);
  }
  archive.object("replay", replay_);
  archive.object("rollout", *rollout_);
  archive.value("env_steps", env_steps_);
}

}  // namespace ar
