#include "agents/dynaq.h"

#include "models/state.h"

#include "agents/agent_util.h"
#include "models/training.h"

#include <torch/torch.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ar {

void DynaQConfig::validate() const {
  ConfigChecker c("DynaQConfig");
  c.positive("q_hidden", q_hidden).positive("q_hidden_layers", q_hidden_layers).probability("q_dropout", q_dropout);
  c.learning_rate("q_lr", q_lr).positive("batch", batch).positive("rollout_samples", rollout_samples);
  c.unit("gamma", gamma).unit("eps_start", eps_start).unit("eps_end", eps_end).decay("eps_decay", eps_decay);
  c.at_least("capacity", capacity, batch, "batch").positive("learning_starts", learning_starts);
  c.positive("target_update_every", target_update_every);
  value_source_spec(q_uncertainty);
  model.validate();
  rollout.validate();
  check_sim_update(rollout, rollout_samples, "DynaQConfig");
}

DynaQAgent::DynaQAgent(DynaQConfig config, const ObservationSpace& obs, const ActionSpace& actions,
                       TerminationFn terminal, const RunRngs& rngs, std::unique_ptr<Rollout> rollout)
    : config_((config.validate(), std::move(config))),
      state_dim_(obs.dim),
      n_actions_(actions.n),
      rngs_(rngs),
      replay_(ReplayOptions(obs.dim).capacity(config_.capacity)),
      rollout_(make_agent_rollout(config_.rollout, std::move(rollout))) {
  if (!actions.is_discrete()) throw std::invalid_argument("DynaQAgent: the action space must be discrete");
  if (!terminal) throw std::invalid_argument("DynaQAgent: the termination function is not set");
  const int64_t n = n_actions_;
  {
    const ValueSourceSpec q = value_source_spec(config_.q_uncertainty);
    const int64_t ef = dynamics_members(config_.model.uncertainty);
    MemoryEstimate{obs.dim, n, config_.capacity, rollout_->options().particles_,
                   std::max(config_.batch, config_.rollout_samples),
                   {{config_.model.hidden, config_.model.hidden_layers, ef + 1}, {config_.q_hidden, config_.q_hidden_layers, 2 * q.members}}}
        .check("DynaQAgent");
  }
  model_ = std::make_unique<ModelLearner>(
      config_.model, state_dim_, n, [n](const torch::Tensor& a) { return one_hot_actions(a, n); }, rngs_.model_init,
      rollout_->options().termination_);
  q_spec_ = value_source_spec(config_.q_uncertainty);
  const MlpOptions qo = MlpOptions(state_dim_, n_actions_)
                            .hidden(config_.q_hidden)
                            .hidden_layers(config_.q_hidden_layers)
                            .dropout(q_spec_.dropout >= 0 ? q_spec_.dropout : config_.q_dropout);
  for (int64_t j = 0; j < q_spec_.members; ++j) {
    qs_.emplace_back(qo, rngs_.model_init);
    q_targets_.emplace_back(qo, rngs_.model_init);
    hard_update(*q_targets_.back(), *qs_.back());
    opts_.push_back(make_adam(*qs_.back(), config_.q_lr, q_spec_.members == 1 ? "Q" : "Q " + std::to_string(j)));
  }

  models_ = model_->rollout_callbacks();
  models_.terminal = model_->imagined_termination(std::move(terminal));
  models_.policy = [this](const torch::Tensor& s) { return q_values(s).argmax(1); };
  models_.value_samples = [this](const torch::Tensor& s, int64_t k) { return value_samples(s, k); };
  // STEVE's candidates bootstrap from what q_targets bootstraps from: the target network.
  models_.paired_value_samples = [this](const torch::Tensor& p) {
    torch::NoGradGuard no_grad;
    const auto e = static_cast<int64_t>(q_targets_.size());
    const int64_t k = p.size(0);
    if (e == 1) return std::get<0>(q_targets_[0]->forward_masked(p, q_targets_[0]->sample_masks(k, rngs_.dropout)).max(2));
    return scatter_members(e, k, {p.size(1)}, [&](int64_t j, const torch::Tensor& idx) {
      const Mlp& net = q_targets_[static_cast<size_t>(j)];
      const torch::Tensor x = p.index_select(0, idx);
      const torch::Tensor q = net->options().dropout() > 0 ? net->forward_masked(x, net->sample_masks(idx.size(0), rngs_.dropout))
                                                            : net->forward(x);
      return std::get<0>(q.max(2));
    });
  };
  models_.value_mean = [this](const torch::Tensor& s) { return std::get<0>(q_values(s).max(1)); };
}

void DynaQAgent::begin_episode(int64_t episode) {
  epsilon_ = std::max(config_.eps_end, config_.eps_start * std::pow(config_.eps_decay, static_cast<double>(episode)));
}

torch::Tensor DynaQAgent::q_values(const torch::Tensor& states) const {
  torch::NoGradGuard no_grad;
  if (qs_.size() == 1) return qs_[0]->forward(states);
  torch::Tensor sum = qs_[0]->forward(states);
  for (size_t j = 1; j < qs_.size(); ++j) sum = sum + qs_[j]->forward(states);
  return sum / static_cast<double>(qs_.size());
}

torch::Tensor DynaQAgent::value_samples(const torch::Tensor& states, int64_t k) {
  torch::NoGradGuard no_grad;
  const auto e = static_cast<int64_t>(qs_.size());
  if (e == 1) return std::get<0>(qs_[0]->forward_weight_samples(states, qs_[0]->sample_masks(k, rngs_.dropout)).max(2));
  return scatter_members(e, k, {states.size(0)}, [&](int64_t j, const torch::Tensor& idx) {
    const Mlp& net = qs_[static_cast<size_t>(j)];
    return net->options().dropout() > 0
               ? std::get<0>(net->forward_weight_samples(states, net->sample_masks(idx.size(0), rngs_.dropout)).max(2))
               : std::get<0>(net->forward(states).max(1)).unsqueeze(0).expand({idx.size(0), states.size(0)});
  });
}

Action DynaQAgent::act(const Eigen::VectorXf& observation) {
  if (uniform01(rngs_.exploration) < epsilon_) return Action::discrete(uniform_int(rngs_.exploration, n_actions_));
  return act_greedy(observation);
}

Action DynaQAgent::act_greedy(const Eigen::VectorXf& observation) {
  const torch::Tensor q = q_values(observation_tensor(observation));
  check_finite(q, "Q values");
  return Action::discrete(q.argmax(1).item<int64_t>());
}

std::vector<Action> DynaQAgent::greedy_probe(const std::vector<Eigen::VectorXf>& states, uint64_t) {
  // Q's mean is deterministic: nothing to draw.
  const torch::Tensor q = q_values(observation_batch(states));
  check_finite(q, "Q values");
  const torch::Tensor best = q.argmax(1).contiguous();
  std::vector<Action> out;
  for (int64_t i = 0; i < best.size(0); ++i) out.push_back(Action::discrete(best.data_ptr<int64_t>()[i]));
  return out;
}

void DynaQAgent::observe(const Transition& t) {
  replay_.add(t.observation, t.action.index, t.reward, t.next_observation, t.terminated, t.truncated);
}

torch::Tensor DynaQAgent::q_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                                    const torch::Tensor& terminal, size_t member) const {
  torch::NoGradGuard no_grad;
  const torch::Tensor next = std::get<0>(q_targets_.at(member)->forward(next_states).max(1));
  return rewards + config_.gamma * terminal.logical_not().to(torch::kFloat32) * next;
}

torch::Tensor DynaQAgent::member_rows(int64_t n) {
  if (qs_.size() == 1 || !q_spec_.bootstrap) return {};
  return torch::randint(n, {n}, rngs_.dropout, torch::kLong);
}

double DynaQAgent::train_member(size_t j, const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y,
                                double weight) {
  const torch::Tensor rows = member_rows(states.size(0));
  const torch::Tensor s = rows.defined() ? states.index_select(0, rows) : states;
  const torch::Tensor a = rows.defined() ? actions.index_select(0, rows) : actions;
  const torch::Tensor t = rows.defined() ? y.index_select(0, rows) : y;
  // The loss on Q(s, a) of the taken actions, its gradient by hand (no autograd graph).
  return optimize(*opts_[j], [&] { return qs_[j]->selected_mse_backward(s, a, t, rngs_.dropout); }, weight);
}

double DynaQAgent::train_q(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& rewards,
                           const torch::Tensor& next_states, const torch::Tensor& terminal, double weight) {
  double loss = 0.0;
  for (size_t j = 0; j < qs_.size(); ++j) {
    loss += train_member(j, states, actions, q_targets(rewards, next_states, terminal, j), weight);
  }
  return loss / static_cast<double>(qs_.size());
}

double DynaQAgent::train_q_on(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& y) {
  double loss = 0.0;
  for (size_t j = 0; j < qs_.size(); ++j) loss += train_member(j, states, actions, y, 1.0);
  return loss / static_cast<double>(qs_.size());
}

UpdateInfo DynaQAgent::update() {
  ++env_steps_;
  if (env_steps_ % config_.target_update_every == 0) {
    for (size_t j = 0; j < qs_.size(); ++j) hard_update(*q_targets_[j], *qs_[j]);
  }
  const auto train = [this](const TransitionBatch& t) {
    train_q(t.states, t.actions, t.rewards, t.next_states, t.terminated, t.weight);
  };
  return dyna_update(env_steps_,
                     DynaParts{*model_, *rollout_, replay_, models_, rngs_, config_.batch, config_.rollout_samples,
                               config_.learning_starts},
                     train, train,
                     TargetHook{config_.gamma, [this](const TransitionBatch& t, const torch::Tensor& y) {
                                  train_q_on(t.states, t.actions, y);
                                }});
}

void DynaQAgent::serialize(StateArchive& archive) {
  archive.expect("agent", name());
  archive.expect("members", std::to_string(qs_.size()));
  archive.object("rngs", rngs_);
  archive.object("model", *model_);
  for (size_t j = 0; j < qs_.size(); ++j) {
    archive.module("q" + std::to_string(j), *qs_[j]);
    archive.module("q_target" + std::to_string(j), *q_targets_[j]);
    archive.object("opt" + std::to_string(j), *opts_[j]);
  }
  archive.object("replay", replay_);
  archive.object("rollout", *rollout_);
  archive.value("epsilon", epsilon_);
  archive.value("env_steps", env_steps_);
}

}  // namespace ar
