#include "agents/vlearning.h"

#include "models/training.h"

#include <torch/torch.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

template <typename T>
[[noreturn]] void fail(const char* field, const T& value, const char* expected) {
  std::ostringstream os;
  os << "VLearningConfig: " << field << " = " << value << " is invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

double nan_mean(const torch::Tensor& t) {
  const torch::Tensor finite = t.masked_select(torch::isfinite(t));
  return finite.numel() ? finite.to(torch::kDouble).mean().item<double>() : std::nan("");
}

}  // namespace

void VLearningConfig::validate() const {
  if (model_hidden < 1) fail("model_hidden", model_hidden, ">= 1");
  if (value_hidden < 1) fail("value_hidden", value_hidden, ">= 1");
  if (hidden_layers < 1) fail("hidden_layers", hidden_layers, ">= 1");
  if (!(dropout >= 0 && dropout < 1)) fail("dropout", dropout, "a value in [0, 1)");
  if (!(lr > 0)) fail("lr", lr, "a value > 0");
  if (batch < 1) fail("batch", batch, ">= 1");
  if (rollout_samples < 1) fail("rollout_samples", rollout_samples, ">= 1");
  if (!(gamma >= 0 && gamma <= 1)) fail("gamma", gamma, "a value in [0, 1]");
  if (!(eps_start >= 0 && eps_start <= 1)) fail("eps_start", eps_start, "a value in [0, 1]");
  if (!(eps_end >= 0 && eps_end <= 1)) fail("eps_end", eps_end, "a value in [0, 1]");
  if (!(eps_decay > 0 && eps_decay <= 1)) fail("eps_decay", eps_decay, "a value in (0, 1]");
  if (capacity < batch) fail("capacity", capacity, ">= batch");
  if (learning_starts < 1) fail("learning_starts", learning_starts, ">= 1");
  if (refit_dynamics_every < 0) fail("refit_dynamics_every", refit_dynamics_every, ">= 0");
  rollout.validate();
}

VLearningAgent::VLearningAgent(VLearningConfig config, const ObservationSpace& obs, const ActionSpace& actions,
                               TerminationFn terminal, const RunRngs& rngs)
    : config_((config.validate(), std::move(config))),
      state_dim_(obs.dim),
      n_actions_(actions.n),
      terminal_(std::move(terminal)),
      rngs_(rngs),
      replay_(ReplayOptions(obs.dim).capacity(config_.capacity)),
      rollout_(config_.rollout) {
  if (!actions.is_discrete()) {
    throw std::invalid_argument("VLearningAgent: the action space must be discrete (Algorithm 3 maximises over actions)");
  }
  if (!terminal_) throw std::invalid_argument("VLearningAgent: the termination function is not set");
  const VLearningConfig& c = config_;
  f_ = DynamicsModel(DynamicsModelOptions(state_dim_, n_actions_)
                         .hidden(c.model_hidden)
                         .hidden_layers(c.hidden_layers)
                         .dropout(c.dropout)
                         .lr(c.lr),
                     rngs_.model_init);
  r_ = RewardModel(RewardModelOptions(state_dim_, n_actions_).hidden(c.model_hidden).hidden_layers(c.hidden_layers).lr(c.lr),
                   rngs_.model_init);
  v_ = ValueModel(ValueModelOptions(state_dim_).hidden(c.value_hidden).hidden_layers(c.hidden_layers).dropout(c.dropout).lr(c.lr),
                  rngs_.model_init);
  opt_f_ = make_adam(*f_, c.lr);
  opt_r_ = make_adam(*r_, c.lr);
  opt_v_ = make_adam(*v_, c.lr);

  models_ = model_callbacks(f_, r_, n_actions_);
  models_.terminal = terminal_;
  models_.policy = [this](const torch::Tensor& s) { return greedy(s); };
  models_.value_samples = [this](const torch::Tensor& s, int64_t k) { return v_->samples(s, k, rngs_.dropout); };
}

void VLearningAgent::begin_episode(int64_t episode) {
  epsilon_ = std::max(config_.eps_end, config_.eps_start * std::pow(config_.eps_decay, static_cast<double>(episode)));
}

torch::Tensor VLearningAgent::q_values(const torch::Tensor& states) {
  torch::NoGradGuard no_grad;
  if (states.dim() != 2 || states.size(1) != state_dim_) {
    std::ostringstream os;
    os << "VLearningAgent::q_values: states " << states.sizes() << " are invalid; expected [B, " << state_dim_ << "]";
    throw std::invalid_argument(os.str());
  }
  const int64_t b = states.size(0), n = n_actions_, k = config_.rollout.particles_;
  // Every (state, action) pair as one row: [B * n, D] and [B * n, n].
  const torch::Tensor s = states.unsqueeze(1).expand({b, n, state_dim_}).reshape({b * n, state_dim_});
  const torch::Tensor a = one_hot_actions(torch::arange(n, torch::kLong).repeat({b}), n);
  const torch::Tensor s_next = f_->predict_mc(s, a, k, rngs_.dropout).mean;
  const torch::Tensor r = r_->predict(s, a, s_next);
  torch::Tensor v = v_->samples(s_next, k, rngs_.dropout).mean(0);
  if (config_.terminal_aware_q) v = v * terminal_(s_next).logical_not().to(torch::kFloat32);
  return (r + config_.gamma * v).view({b, n});
}

torch::Tensor VLearningAgent::greedy(const torch::Tensor& states) { return q_values(states).argmax(1); }

Action VLearningAgent::act(const Eigen::VectorXf& observation) {
  if (uniform01(rngs_.exploration) < epsilon_) return Action::discrete(uniform_int(rngs_.exploration, n_actions_));
  torch::Tensor s = torch::from_blob(const_cast<float*>(observation.data()), {1, observation.size()}, torch::kFloat32);
  return Action::discrete(greedy(s.clone()).item<int64_t>());
}

void VLearningAgent::observe(const Transition& t) {
  replay_.add(t.observation, t.action.index, t.reward, t.next_observation, t.terminated, t.truncated);
}

torch::Tensor VLearningAgent::value_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                                            const torch::Tensor& terminal) {
  torch::NoGradGuard no_grad;
  const torch::Tensor ev = v_->samples(next_states, config_.rollout.particles_, rngs_.dropout).mean(0);
  return rewards + config_.gamma * terminal.logical_not().to(torch::kFloat32) * ev;
}

double VLearningAgent::train_value(const torch::Tensor& states, const torch::Tensor& rewards,
                                   const torch::Tensor& next_states, const torch::Tensor& terminal) {
  const torch::Tensor y = value_targets(rewards, next_states, terminal);
  return optimize(*opt_v_, v_->loss(states, y, rngs_.dropout));
}

UpdateInfo VLearningAgent::update() {
  ++env_steps_;
  UpdateInfo info;
  if (replay_.size() < std::max(config_.learning_starts, int64_t{2})) return info;
  info.learned = true;

  if (config_.refit_dynamics_every > 0 &&
      (last_refit_ < 0 || env_steps_ - last_refit_ >= config_.refit_dynamics_every)) {
    const TransitionBatch all = replay_.gather(torch::arange(replay_.size(), torch::kLong));
    f_->fit_normalization(all.states, one_hot_actions(all.actions, n_actions_), all.next_states);
    last_refit_ = env_steps_;
  }
  rollout_.on_env_step(env_steps_, replay_, models_, rngs_.replay);

  // Algorithm 3, lines 9-12: f, r and V on N real transitions.
  const TransitionBatch b = replay_.sample(config_.batch, rngs_.replay);
  const torch::Tensor a = one_hot_actions(b.actions, n_actions_);
  optimize(*opt_f_, f_->loss(b.states, a, b.next_states, rngs_.dropout));
  optimize(*opt_r_, r_->loss(b.states, a, b.next_states, b.rewards, rngs_.dropout));
  train_value(b.states, b.rewards, b.next_states, b.terminated);

  if (rollout_.rule().max_horizon() == 0) {
    info.mean_horizon = 0.0;
    return info;
  }
  // Lines 13-19: roll out from the sampled s' (never from a terminal one), train V on N_rollout
  // of the simulated transitions.
  const torch::Tensor active = b.terminated.logical_not();
  const RolloutResult sim = rollout_.run(b.next_states, active, models_, rngs_.dropout);
  const torch::Tensor horizons = sim.horizon.masked_select(active);
  info.mean_horizon = horizons.numel() ? horizons.to(torch::kDouble).mean().item<double>() : 0.0;
  info.mean_model_error = nan_mean(sim.model_error);
  info.mean_value_error = nan_mean(sim.value_error);
  info.simulated = sim.size();
  if (sim.size() > 0) {
    torch::Tensor pick = torch::randperm(sim.size(), rngs_.replay, torch::kLong);
    pick = pick.narrow(0, 0, std::min(sim.size(), config_.rollout_samples));
    train_value(sim.states.index_select(0, pick), sim.rewards.index_select(0, pick),
                sim.next_states.index_select(0, pick), sim.terminal.index_select(0, pick));
  }
  return info;
}

}  // namespace ar
