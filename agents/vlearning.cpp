#include "agents/vlearning.h"

#include "models/state.h"

#include "agents/agent_util.h"
#include "models/kernels/elementwise.h"
#include "models/training.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ar {

void VLearningConfig::validate() const {
  ConfigChecker c("VLearningConfig");
  c.positive("model_hidden", model_hidden).positive("value_hidden", value_hidden).positive("hidden_layers", hidden_layers);
  c.probability("dropout", dropout).learning_rate("lr", lr).positive("batch", batch);
  c.positive("rollout_samples", rollout_samples).unit("gamma", gamma).unit("eps_start", eps_start);
  c.unit("eps_end", eps_end).decay("eps_decay", eps_decay).at_least("capacity", capacity, batch, "batch");
  c.positive("learning_starts", learning_starts).non_negative("refit_dynamics_every", refit_dynamics_every);
  canonical_uncertainty(uncertainty);
  canonical_value_uncertainty(value_uncertainty);
  rollout.validate();
  check_sim_update(rollout, rollout_samples, "VLearningConfig");
}

VLearningAgent::VLearningAgent(VLearningConfig config, const ObservationSpace& obs, const ActionSpace& actions,
                               TerminationFn terminal, const RunRngs& rngs, std::unique_ptr<Rollout> rollout)
    : config_((config.validate(), std::move(config))),
      state_dim_(obs.dim),
      n_actions_(actions.n),
      terminal_(std::move(terminal)),
      rngs_(rngs),
      replay_(ReplayOptions(obs.dim).capacity(config_.capacity)),
      rollout_(make_agent_rollout(config_.rollout, std::move(rollout))) {
  if (!actions.is_discrete()) {
    throw std::invalid_argument("VLearningAgent: the action space must be discrete (Algorithm 3 maximises over actions)");
  }
  if (!terminal_) throw std::invalid_argument("VLearningAgent: the termination function is not set");
  const VLearningConfig& c = config_;
  const int64_t k = rollout_->options().particles_;
  const int64_t ef = dynamics_members(c.uncertainty), ev = value_members(c.value_uncertainty);
  MemoryEstimate{obs.dim, actions.n, c.capacity, k, std::max(c.batch, c.rollout_samples) * actions.n,
                 {{c.model_hidden, c.hidden_layers, ef + 1}, {c.value_hidden, c.hidden_layers, ev}}}
      .check("VLearningAgent");
  ModelLearnerConfig mc;
  mc.hidden = c.model_hidden;
  mc.hidden_layers = c.hidden_layers;
  mc.dropout = c.dropout;
  mc.lr = c.lr;
  mc.refit_every = c.refit_dynamics_every;
  mc.uncertainty = c.uncertainty;
  const int64_t n = n_actions_;
  model_ = std::make_unique<ModelLearner>(
      mc, state_dim_, n_actions_, [n](const torch::Tensor& a) { return one_hot_actions(a, n); }, rngs_.model_init,
      rollout_->options().termination_);
  terminal_ = model_->imagined_termination(std::move(terminal_));
  value_ = make_value_uncertainty(
      c.value_uncertainty,
      ValueModelOptions(state_dim_).hidden(c.value_hidden).hidden_layers(c.hidden_layers).dropout(c.dropout).lr(c.lr),
      rngs_.model_init);

  models_ = model_->rollout_callbacks();
  models_.terminal = terminal_;
  models_.policy = [this](const torch::Tensor& s) { return greedy(s); };
  models_.value_samples = [this](const torch::Tensor& s, int64_t k) { return value_->samples(s, k, rngs_.dropout); };
  models_.paired_value_samples = [this](const torch::Tensor& p) { return value_->paired_samples(p, rngs_.dropout); };
  models_.value_mean = [this](const torch::Tensor& s) { return value_->predict(s); };
}

void VLearningAgent::begin_episode(int64_t episode) {
  epsilon_ = std::max(config_.eps_end, config_.eps_start * std::pow(config_.eps_decay, static_cast<double>(episode)));
}

torch::Tensor VLearningAgent::q_values(const torch::Tensor& states) { return q_values(states, rngs_.dropout); }

torch::Tensor VLearningAgent::q_values(const torch::Tensor& states, at::Generator& gen) {
  torch::NoGradGuard no_grad;
  if (states.dim() != 2 || states.size(1) != state_dim_) {
    std::ostringstream os;
    os << "VLearningAgent::q_values: states " << states.sizes() << " are invalid; expected [B, " << state_dim_ << "]";
    throw std::invalid_argument(os.str());
  }
  const int64_t b = states.size(0), n = n_actions_, k = rollout_->options().particles_, d = state_dim_;
  // Every (state, action) pair as one row: s [B * n, D] (each state n times) and a [B * n, n]
  // (one-hot rows 0..n-1, B times). Plain copies in host loops: the torch ops (expand, reshape,
  // eye, repeat) cost more dispatch than these few hundred floats.
  const bool host = states.scalar_type() == torch::kFloat32 && states.device().is_cpu();
  const torch::Tensor sc = host ? states.contiguous() : states;
  torch::Tensor s, a;
  if (host) {
    s = torch::empty({b * n, d});
    a = torch::zeros({b * n, n});
    const float* in = sc.data_ptr<float>();
    float* sp = s.data_ptr<float>();
    float* ap = a.data_ptr<float>();
    for (int64_t i = 0; i < b; ++i) {
      for (int64_t j = 0; j < n; ++j) {
        std::copy(in + i * d, in + (i + 1) * d, sp + (i * n + j) * d);
        ap[(i * n + j) * n + j] = 1.0f;
      }
    }
  } else {
    s = states.unsqueeze(1).expand({b, n, d}).reshape({b * n, d});
    a = torch::eye(n).repeat({b, 1});
  }
  const torch::Tensor s_next = model_->dynamics().predict_mc(s, a, k, gen).mean;
  const torch::Tensor r = model_->reward()->predict(s, a, s_next);
  torch::Tensor v = value_->samples(s_next, k, gen).mean(0);
  const torch::Tensor term = config_.terminal_aware_q ? terminal_(s_next) : torch::Tensor();
  const bool host_q = host && r.scalar_type() == torch::kFloat32 && v.scalar_type() == torch::kFloat32 &&
                      r.numel() == b * n && v.numel() == b * n &&
                      (!term.defined() || (term.scalar_type() == torch::kBool && term.numel() == b * n));
  if (!host_q) {
    if (term.defined()) v = v * term.logical_not().to(torch::kFloat32);
    return (r + config_.gamma * v).view({b, n});
  }
  // r + gamma * (v * alive) as the torch ops round it (kernels::q_assemble), without their dispatch.
  const torch::Tensor rc = r.contiguous(), vc = v.contiguous(), tc = term.defined() ? term.contiguous() : term;
  torch::Tensor q = torch::empty({b, n});
  kernels::q_assemble(rc.data_ptr<float>(), vc.data_ptr<float>(), tc.defined() ? tc.data_ptr<bool>() : nullptr,
                      static_cast<float>(config_.gamma), b * n, q.data_ptr<float>());
  return q;
}

torch::Tensor VLearningAgent::greedy(const torch::Tensor& states) { return q_values(states).argmax(1); }

Action VLearningAgent::act(const Eigen::VectorXf& observation) {
  if (uniform01(rngs_.exploration) < epsilon_) return Action::discrete(uniform_int(rngs_.exploration, n_actions_));
  const torch::Tensor q = q_values(observation_tensor(observation));
  check_finite(q, "Q values");
  return Action::discrete(q.argmax(1).item<int64_t>());
}

Action VLearningAgent::act_greedy(const Eigen::VectorXf& observation) {
  const torch::Tensor q = q_values(observation_tensor(observation), rngs_.evaluation);
  check_finite(q, "Q values");
  return Action::discrete(q.argmax(1).item<int64_t>());
}

std::vector<Action> VLearningAgent::greedy_probe(const std::vector<Eigen::VectorXf>& states, uint64_t seed) {
  // The same MC draws at every probe: a changed action is a changed network, not MC noise.
  at::Generator gen = make_generator(seed);
  const torch::Tensor q = q_values(observation_batch(states), gen);
  check_finite(q, "Q values");
  const torch::Tensor best = q.argmax(1).contiguous();
  std::vector<Action> out;
  for (int64_t i = 0; i < best.size(0); ++i) out.push_back(Action::discrete(best.data_ptr<int64_t>()[i]));
  return out;
}

void VLearningAgent::observe(const Transition& t) {
  replay_.add(t.observation, t.action.index, t.reward, t.next_observation, t.terminated, t.truncated);
}

torch::Tensor VLearningAgent::value_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                                            const torch::Tensor& terminal) {
  torch::NoGradGuard no_grad;
  const torch::Tensor ev = value_->samples(next_states, rollout_->options().particles_, rngs_.dropout).mean(0);
  return rewards + config_.gamma * terminal.logical_not().to(torch::kFloat32) * ev;
}

double VLearningAgent::train_value(const torch::Tensor& states, const torch::Tensor& rewards,
                                   const torch::Tensor& next_states, const torch::Tensor& terminal, double weight) {
  return train_value_on(states, value_targets(rewards, next_states, terminal), weight);
}

double VLearningAgent::train_value_on(const torch::Tensor& states, const torch::Tensor& targets, double weight) {
  return value_->train(states, targets, rngs_.dropout, weight);
}

UpdateInfo VLearningAgent::update() {
  ++env_steps_;
  // Algorithm 3, lines 9-19: f, r and V on N real transitions, then V on N_rollout simulated ones.
  const auto train = [this](const TransitionBatch& t) {
    train_value(t.states, t.rewards, t.next_states, t.terminated, t.weight);
  };
  return dyna_update(env_steps_,
                     DynaParts{*model_, *rollout_, replay_, models_, rngs_, config_.batch, config_.rollout_samples,
                               config_.learning_starts},
                     train, train,
                     TargetHook{config_.gamma, [this](const TransitionBatch& t, const torch::Tensor& y) {
                                  train_value_on(t.states, y, 1.0);
                                }});
}

void VLearningAgent::serialize(StateArchive& archive) {
  archive.expect("agent", name());
  archive.object("rngs", rngs_);
  archive.object("model", *model_);
  archive.object("value", *value_);
  archive.object("replay", replay_);
  archive.object("rollout", *rollout_);
  archive.value("epsilon", epsilon_);
  archive.value("env_steps", env_steps_);
}

}  // namespace ar
