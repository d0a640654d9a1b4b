#include "agents/model_learner.h"

#include "models/training.h"

#include <torch/torch.h>

#include <sstream>
#include <stdexcept>

namespace ar {

void ModelLearnerConfig::validate() const {
  auto fail = [](const char* field, auto v, const char* expected) {
    std::ostringstream os;
    os << "ModelLearnerConfig: " << field << " = " << v << " is invalid; expected " << expected;
    throw std::invalid_argument(os.str());
  };
  if (hidden < 1) fail("hidden", hidden, ">= 1");
  if (hidden_layers < 1) fail("hidden_layers", hidden_layers, ">= 1");
  if (!(dropout >= 0 && dropout < 1)) fail("dropout", dropout, "a value in [0, 1)");
  if (!(lr > 0)) fail("lr", lr, "a value > 0");
  if (refit_every < 0) fail("refit_every", refit_every, ">= 0");
}

ModelLearner::ModelLearner(ModelLearnerConfig config, int64_t state_dim, int64_t action_dim,
                           std::function<torch::Tensor(const torch::Tensor&)> encode, at::Generator& init_gen)
    : config_((config.validate(), config)), encode_(std::move(encode)) {
  if (!encode_) throw std::invalid_argument("ModelLearner: the action encoder is not set");
  f_ = DynamicsModel(DynamicsModelOptions(state_dim, action_dim)
                         .hidden(config_.hidden)
                         .hidden_layers(config_.hidden_layers)
                         .dropout(config_.dropout)
                         .lr(config_.lr),
                     init_gen);
  r_ = RewardModel(
      RewardModelOptions(state_dim, action_dim).hidden(config_.hidden).hidden_layers(config_.hidden_layers).lr(config_.lr),
      init_gen);
  opt_f_ = make_adam(*f_, config_.lr);
  opt_r_ = make_adam(*r_, config_.lr);
}

void ModelLearner::maybe_refit(int64_t env_step, const ReplayBuffer& replay) {
  if (config_.refit_every == 0 || replay.size() < 2) return;
  if (last_refit_ >= 0 && env_step - last_refit_ < config_.refit_every) return;
  const TransitionBatch all = replay.gather(torch::arange(replay.size(), torch::kLong));
  f_->fit_normalization(all.states, encode_(all.actions), all.next_states);
  last_refit_ = env_step;
}

void ModelLearner::train(const TransitionBatch& b, at::Generator& gen) {
  const torch::Tensor a = encode_(b.actions);
  optimize(*opt_f_, [&] { return f_->loss_backward(b.states, a, b.next_states, gen); });
  optimize(*opt_r_, [&] { return r_->loss_backward(b.states, a, b.next_states, b.rewards, gen); });
}

RolloutModels ModelLearner::rollout_callbacks() const {
  RolloutModels m = model_callbacks(f_, r_, /*discrete_actions=*/0);
  m.encode_action = encode_;
  return m;
}

}  // namespace ar
