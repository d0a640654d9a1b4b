#include "agents/model_learner.h"

#include "models/state.h"

#include "models/training.h"

#include <torch/torch.h>

#include <algorithm>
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
                           std::function<torch::Tensor(const torch::Tensor&)> encode, at::Generator& init_gen,
                           const std::string& termination)
    : config_((config.validate(), config)), encode_(std::move(encode)), termination_(canonical_termination(termination)) {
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
  if (termination_ == "learned") {
    term_sum_ = torch::zeros({state_dim}, torch::kDouble);
    term_sum_sq_ = torch::zeros({state_dim}, torch::kDouble);
    term_ = Mlp(MlpOptions(state_dim, 1).hidden(kTerminationHidden).hidden_layers(config_.hidden_layers).dropout(0.0),
                init_gen);
    opt_term_ = make_adam(*term_, config_.lr, "termination");
  }
}

TerminationFn ModelLearner::imagined_termination(TerminationFn known) const {
  if (termination_ == "none") return never_terminal;
  if (termination_ == "known") {
    if (!known) throw std::invalid_argument("ModelLearner: termination 'known' needs the env's termination function");
    return known;
  }
  // Untrained (nothing seen yet) the classifier's answers are noise: never terminal until then.
  return [this](const torch::Tensor& s) {
    if (seen_total_ == 0) return torch::zeros({s.size(0)}, torch::kBool);
    return termination_probability(s) > 0.5;
  };
}

torch::Tensor ModelLearner::termination_probability(const torch::Tensor& next_states) const {
  if (!term_) throw std::logic_error("ModelLearner::termination_probability: the termination is '" + termination_ + "', not learned");
  torch::NoGradGuard no_grad;
  // Weighting the positives by w multiplies the odds the classifier learns by w: dividing them
  // back out gives the unweighted P, so P > 0.5 is the test that minimizes the error rate.
  return torch::sigmoid(term_->forward(termination_inputs(next_states)).squeeze(-1) - std::log(positive_weight_));
}

torch::Tensor ModelLearner::termination_inputs(const torch::Tensor& s) const {
  // Standardized by the moments of every next state trained on so far: termination tests are
  // thresholds on a few coordinates (CartPole's angle at 0.21 rad), sharp only in unit scale.
  const double n = std::max(seen_total_, 1.0);
  const torch::Tensor mean = term_sum_ / n;
  const torch::Tensor sd = (term_sum_sq_ / n - mean * mean).clamp_min(1e-6).sqrt();
  return ((s.to(torch::kDouble) - mean) / sd).to(torch::kFloat32);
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
  if (term_) {
    const torch::Tensor y = b.terminated.to(torch::kFloat32);
    seen_terminal_ += y.sum().item<double>();
    seen_total_ += static_cast<double>(y.size(0));
    const torch::Tensor s2 = b.next_states.to(torch::kDouble);
    term_sum_ += s2.sum(0);
    term_sum_sq_ += (s2 * s2).sum(0);
    positive_weight_ = std::clamp((seen_total_ - seen_terminal_) / std::max(seen_terminal_, 1.0), 1.0, 1000.0);
    const torch::Tensor logits = term_->forward(termination_inputs(b.next_states)).squeeze(-1);
    optimize(*opt_term_, torch::binary_cross_entropy_with_logits(logits, y, {}, torch::full({1}, positive_weight_)));
  }
}

RolloutModels ModelLearner::rollout_callbacks() const {
  const ParticleDynamics* f = f_.get();
  RolloutModels m = model_callbacks([f](int64_t k, at::Generator& gen) { return f->sample_particles(k, gen); }, r_,
                                    /*discrete_actions=*/0);
  m.encode_action = encode_;
  return m;
}

void ModelLearner::serialize(StateArchive& archive) {
  archive.object("f", *f_);
  archive.module("r", *r_);
  archive.object("opt_r", *opt_r_);
  archive.value("last_refit", last_refit_);
  archive.expect("termination", termination_);
  if (termination_ == "learned") {
    archive.module("term", *term_);
    archive.object("opt_term", *opt_term_);
    archive.value("seen_terminal", seen_terminal_);
    archive.value("seen_total", seen_total_);
    archive.value("positive_weight", positive_weight_);
    archive.tensor("term_sum", term_sum_);
    archive.tensor("term_sum_sq", term_sum_sq_);
  }
}

}  // namespace ar
