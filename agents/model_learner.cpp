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
  if (!(lr > 0 && lr <= 1)) fail("lr", lr, "a learning rate in (0, 1]");
  if (refit_every < 0) fail("refit_every", refit_every, ">= 0");
  canonical_uncertainty(uncertainty);
}

ModelLearner::ModelLearner(ModelLearnerConfig config, int64_t state_dim, int64_t action_dim,
                           std::function<torch::Tensor(const torch::Tensor&)> encode, at::Generator& init_gen)
    : config_((config.validate(), config)), encode_(std::move(encode)) {
  if (!encode_) throw std::invalid_argument("ModelLearner: the action encoder is not set");
  DynamicsContext context;
  context.state_dim = state_dim;
  context.action_dim = action_dim;
  context.hidden = config_.hidden;
  context.hidden_layers = config_.hidden_layers;
  context.dropout = config_.dropout;
  context.lr = config_.lr;
  f_ = make_particle_dynamics(config_.uncertainty, context, init_gen);
  r_ = RewardModel(
      RewardModelOptions(state_dim, action_dim).hidden(config_.hidden).hidden_layers(config_.hidden_layers).lr(config_.lr),
      init_gen);
  opt_r_ = make_adam(*r_, config_.lr, "r");
}

void ModelLearner::maybe_refit(int64_t env_step, const ReplayBuffer& replay) {
  if (config_.refit_every == 0 || replay.size() < 2) return;
  if (last_refit_ >= 0 && env_step - last_refit_ < config_.refit_every) return;
  const TransitionBatch all = replay.gather(torch::arange(replay.size(), torch::kLong));
  f_->fit_normalization(all.states, encode_(all.actions), all.next_states);
  last_refit_ = env_step;
}

void ModelLearner::train(const TransitionBatch& b, const ReplayBuffer& replay, at::Generator& gen) {
  const torch::Tensor a = encode_(b.actions);
  f_->train(b, a, replay, encode_, gen);
  optimize(*opt_r_, [&] { return r_->loss_backward(b.states, a, b.next_states, b.rewards, gen); });
}

RolloutModels ModelLearner::rollout_callbacks() const {
  const ParticleDynamics* f = f_.get();
  RolloutModels m = model_callbacks([f](int64_t k, at::Generator& gen) { return f->sample_particles(k, gen); }, r_,
                                    /*discrete_actions=*/0);
  m.encode_action = encode_;
  return m;
}

}  // namespace ar
