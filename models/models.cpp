#include "models/models.h"

#include <torch/torch.h>

#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

template <typename T>
[[noreturn]] void fail(const char* owner, const char* field, const T& value, const char* expected) {
  std::ostringstream os;
  os << owner << ": " << field << " = " << value << " is invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

// The fields every model shares with its MLP.
void check_net_fields(const char* owner, int64_t hidden, int64_t hidden_layers, double dropout,
                      double lr) {
  if (hidden < 1) fail(owner, "hidden", hidden, ">= 1");
  if (hidden_layers < 1) fail(owner, "hidden_layers", hidden_layers, ">= 1");
  if (!(dropout >= 0.0 && dropout < 1.0)) fail(owner, "dropout", dropout, "a value in [0, 1)");
  if (!(lr > 0.0)) fail(owner, "lr", lr, "a value > 0");
}

[[noreturn]] void bad_shapes(const char* who, std::initializer_list<torch::Tensor> ts,
                             const std::string& expected) {
  std::ostringstream os;
  os << who << ": inputs of shapes";
  for (const torch::Tensor& t : ts) os << ' ' << t.sizes();
  os << " are invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

bool same_leading(const torch::Tensor& a, const torch::Tensor& b) {
  return a.dim() == b.dim() && a.dim() >= 1 && a.sizes().slice(0, a.dim() - 1) == b.sizes().slice(0, b.dim() - 1);
}

void check_samples(int64_t k, const char* who) {
  if (k < 2) {
    throw std::invalid_argument(std::string(who) + ": samples = " + std::to_string(k) +
                                " is invalid; expected >= 2 (a variance needs two samples)");
  }
}

}  // namespace

void DynamicsModelOptions::validate() const {
  if (state_dim_ < 1) fail("DynamicsModelOptions", "state_dim", state_dim_, ">= 1");
  if (action_dim_ < 1) fail("DynamicsModelOptions", "action_dim", action_dim_, ">= 1");
  check_net_fields("DynamicsModelOptions", hidden_, hidden_layers_, dropout_, lr_);
}

void RewardModelOptions::validate() const {
  if (state_dim_ < 1) fail("RewardModelOptions", "state_dim", state_dim_, ">= 1");
  if (action_dim_ < 1) fail("RewardModelOptions", "action_dim", action_dim_, ">= 1");
  check_net_fields("RewardModelOptions", hidden_, hidden_layers_, dropout_, lr_);
}

void ValueModelOptions::validate() const {
  if (state_dim_ < 1) fail("ValueModelOptions", "state_dim", state_dim_, ">= 1");
  check_net_fields("ValueModelOptions", hidden_, hidden_layers_, dropout_, lr_);
}

// ---------------------------------------------------------------------------------------------
// DynamicsModel

DynamicsModelImpl::DynamicsModelImpl(DynamicsModelOptions options, at::Generator& init_gen)
    : options_((options.validate(), options)) {
  const int64_t in = options_.state_dim() + options_.action_dim();
  net_ = register_module("net", Mlp(MlpOptions(in, options_.state_dim())
                                        .hidden(options_.hidden())
                                        .hidden_layers(options_.hidden_layers())
                                        .dropout(options_.dropout()),
                                    init_gen));
  input_norm_ = register_module("input_norm", Normalizer(in));
  target_norm_ = register_module("target_norm", Normalizer(options_.state_dim()));
}

torch::Tensor DynamicsModelImpl::inputs(const torch::Tensor& states, const torch::Tensor& actions,
                                        const char* who) const {
  const int64_t d = options_.state_dim(), a = options_.action_dim();
  if (!same_leading(states, actions) || states.size(-1) != d || actions.size(-1) != a) {
    bad_shapes(who, {states, actions},
               "states [..., " + std::to_string(d) + "] and actions [..., " + std::to_string(a) +
                   "] with the same leading dims");
  }
  return input_norm_->normalize_concat(states, actions);
}

void DynamicsModelImpl::fit_normalization(const torch::Tensor& states, const torch::Tensor& actions,
                                          const torch::Tensor& next_states) {
  if (states.dim() != 2 || !same_leading(states, next_states) || states.sizes() != next_states.sizes()) {
    bad_shapes("DynamicsModel::fit_normalization", {states, actions, next_states},
               "states [N, D], actions [N, A], next_states [N, D]");
  }
  // Validates the action shape too; the normalized result is not needed.
  (void)inputs(states, actions, "DynamicsModel::fit_normalization");
  input_norm_->fit(torch::cat({states, actions}, -1));
  target_norm_->fit(next_states - states);
}

torch::Tensor DynamicsModelImpl::predict(const torch::Tensor& states, const torch::Tensor& actions) const {
  const torch::Tensor x = inputs(states, actions, "DynamicsModel::predict");
  return target_norm_->add_denormalized(states, net_->forward(x));
}

torch::Tensor DynamicsModelImpl::predict_sampled(const torch::Tensor& states, const torch::Tensor& actions,
                                                 at::Generator& gen) const {
  const torch::Tensor x = inputs(states, actions, "DynamicsModel::predict_sampled");
  return states + target_norm_->denormalize(net_->forward_sampled(x, gen));
}

torch::Tensor DynamicsModelImpl::predict_masked(const torch::Tensor& states, const torch::Tensor& actions,
                                                const DropoutMasks& masks) const {
  if (states.dim() != 3) {
    bad_shapes("DynamicsModel::predict_masked", {states, actions},
               "states [K, B, D] and actions [K, B, A] or [B, A]");
  }
  torch::Tensor a = actions;
  if (actions.dim() == 2) a = actions.unsqueeze(0).expand({states.size(0), actions.size(0), actions.size(1)});
  const torch::Tensor x = inputs(states, a, "DynamicsModel::predict_masked");
  return target_norm_->add_denormalized(states, net_->forward_masked(x, masks));
}

DropoutMasks DynamicsModelImpl::sample_masks(int64_t particles, at::Generator& gen) const {
  return net_->sample_masks(particles, gen);
}

MeanVar DynamicsModelImpl::predict_mc(const torch::Tensor& states, const torch::Tensor& actions,
                                      int64_t samples, at::Generator& gen) const {
  check_samples(samples, "DynamicsModel::predict_mc");
  if (states.dim() != 2) bad_shapes("DynamicsModel::predict_mc", {states, actions}, "states [B, D], actions [B, A]");
  // Without dropout every sample is the same network: exact mean, exact zero variance, 1/K the work.
  if (options_.dropout() == 0.0) {
    const torch::Tensor mean = predict(states, actions);
    return MeanVar{mean, torch::zeros_like(mean)};
  }
  // Sample k uses mask k for every row: the weight-sampling form of MC dropout (paper, section
  // 2.2). Each row still averages K independent weight draws; the rows share them.
  const auto k = samples;
  const torch::Tensor x = inputs(states, actions, "DynamicsModel::predict_mc");  // [B, in]
  // The K samples share one input: an expanded view lets the net compute its first layer once.
  const torch::Tensor out = net_->forward_masked(x.unsqueeze(0).expand({k, x.size(0), x.size(1)}), sample_masks(k, gen));
  return mean_var_over_samples(states.unsqueeze(0) + target_norm_->denormalize(out));
}

torch::Tensor DynamicsModelImpl::loss(const torch::Tensor& states, const torch::Tensor& actions,
                                      const torch::Tensor& next_states, at::Generator& gen) const {
  if (states.dim() != 2 || states.sizes() != next_states.sizes()) {
    bad_shapes("DynamicsModel::loss", {states, actions, next_states}, "states [N, D], actions [N, A], next_states [N, D]");
  }
  const torch::Tensor x = inputs(states, actions, "DynamicsModel::loss");
  const torch::Tensor target = target_norm_->normalize(next_states - states);
  return torch::mse_loss(net_->forward_sampled(x, gen), target);
}

double DynamicsModelImpl::loss_backward(const torch::Tensor& states, const torch::Tensor& actions,
                                        const torch::Tensor& next_states, at::Generator& gen) {
  if (states.dim() != 2 || states.sizes() != next_states.sizes()) {
    bad_shapes("DynamicsModel::loss_backward", {states, actions, next_states},
               "states [N, D], actions [N, A], next_states [N, D]");
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor x = inputs(states, actions, "DynamicsModel::loss_backward");
  return net_->mse_backward(x, target_norm_->normalize(next_states - states), gen);
}

// ---------------------------------------------------------------------------------------------
// RewardModel

RewardModelImpl::RewardModelImpl(RewardModelOptions options, at::Generator& init_gen)
    : options_((options.validate(), options)) {
  const int64_t in = 2 * options_.state_dim() + options_.action_dim();
  net_ = register_module("net", Mlp(MlpOptions(in, 1)
                                        .hidden(options_.hidden())
                                        .hidden_layers(options_.hidden_layers())
                                        .dropout(options_.dropout()),
                                    init_gen));
}

torch::Tensor RewardModelImpl::inputs(const torch::Tensor& states, const torch::Tensor& actions,
                                      const torch::Tensor& next_states, const char* who) const {
  const int64_t d = options_.state_dim(), a = options_.action_dim();
  if (!same_leading(states, actions) || !same_leading(states, next_states) || states.size(-1) != d ||
      next_states.size(-1) != d || actions.size(-1) != a) {
    bad_shapes(who, {states, actions, next_states},
               "states [..., " + std::to_string(d) + "], actions [..., " + std::to_string(a) +
                   "], next_states [..., " + std::to_string(d) + "] with the same leading dims");
  }
  return torch::cat({states, actions, next_states}, -1);
}

torch::Tensor RewardModelImpl::predict(const torch::Tensor& states, const torch::Tensor& actions,
                                       const torch::Tensor& next_states) const {
  return net_->forward(inputs(states, actions, next_states, "RewardModel::predict")).squeeze(-1);
}

torch::Tensor RewardModelImpl::predict_sampled(const torch::Tensor& states, const torch::Tensor& actions,
                                               const torch::Tensor& next_states, at::Generator& gen) const {
  return net_->forward_sampled(inputs(states, actions, next_states, "RewardModel::predict_sampled"), gen)
      .squeeze(-1);
}

torch::Tensor RewardModelImpl::loss(const torch::Tensor& states, const torch::Tensor& actions,
                                    const torch::Tensor& next_states, const torch::Tensor& rewards,
                                    at::Generator& gen) const {
  if (states.dim() != 2 || rewards.dim() != 1 || rewards.size(0) != states.size(0)) {
    bad_shapes("RewardModel::loss", {states, actions, next_states, rewards},
               "states [N, D], actions [N, A], next_states [N, D], rewards [N]");
  }
  return torch::mse_loss(predict_sampled(states, actions, next_states, gen), rewards.to(torch::kFloat32));
}

double RewardModelImpl::loss_backward(const torch::Tensor& states, const torch::Tensor& actions,
                                      const torch::Tensor& next_states, const torch::Tensor& rewards,
                                      at::Generator& gen) {
  if (states.dim() != 2 || rewards.dim() != 1 || rewards.size(0) != states.size(0)) {
    bad_shapes("RewardModel::loss_backward", {states, actions, next_states, rewards},
               "states [N, D], actions [N, A], next_states [N, D], rewards [N]");
  }
  return net_->mse_backward(inputs(states, actions, next_states, "RewardModel::loss_backward"),
                            rewards.to(torch::kFloat32).unsqueeze(1), gen);
}

// ---------------------------------------------------------------------------------------------
// ValueModel

ValueModelImpl::ValueModelImpl(ValueModelOptions options, at::Generator& init_gen)
    : options_((options.validate(), options)) {
  net_ = register_module("net", Mlp(MlpOptions(options_.state_dim(), 1)
                                        .hidden(options_.hidden())
                                        .hidden_layers(options_.hidden_layers())
                                        .dropout(options_.dropout()),
                                    init_gen));
}

void ValueModelImpl::check_states(const torch::Tensor& states, const char* who) const {
  if (states.dim() < 1 || states.size(-1) != options_.state_dim()) {
    bad_shapes(who, {states}, "states [..., " + std::to_string(options_.state_dim()) + "]");
  }
}

torch::Tensor ValueModelImpl::predict(const torch::Tensor& states) const {
  check_states(states, "ValueModel::predict");
  return net_->forward(states).squeeze(-1);
}

torch::Tensor ValueModelImpl::predict_sampled(const torch::Tensor& states, at::Generator& gen) const {
  check_states(states, "ValueModel::predict_sampled");
  return net_->forward_sampled(states, gen).squeeze(-1);
}

torch::Tensor ValueModelImpl::samples(const torch::Tensor& states, int64_t samples, at::Generator& gen) const {
  if (samples < 1) {
    throw std::invalid_argument("ValueModel::samples: samples = " + std::to_string(samples) +
                                " is invalid; expected >= 1");
  }
  if (states.dim() != 2) bad_shapes("ValueModel::samples", {states}, "states [B, D]");
  check_states(states, "ValueModel::samples");
  // One mask per sample shared by all rows (weight-sampling MC dropout, as in predict_mc of f).
  return net_->forward_weight_samples(states, net_->sample_masks(samples, gen)).squeeze(-1);
}

torch::Tensor ValueModelImpl::paired_samples(const torch::Tensor& states, at::Generator& gen) const {
  if (states.dim() != 3) bad_shapes("ValueModel::paired_samples", {states}, "states [K, B, D]");
  check_states(states, "ValueModel::paired_samples");
  return net_->forward_masked(states, net_->sample_masks(states.size(0), gen)).squeeze(-1);
}

MeanVar ValueModelImpl::predict_mc(const torch::Tensor& states, int64_t samples, at::Generator& gen) const {
  check_samples(samples, "ValueModel::predict_mc");
  if (options_.dropout() == 0.0) {
    check_states(states, "ValueModel::predict_mc");
    const torch::Tensor mean = predict(states);
    return MeanVar{mean, torch::zeros_like(mean)};
  }
  return mean_var_over_samples(this->samples(states, samples, gen));
}

torch::Tensor ValueModelImpl::loss(const torch::Tensor& states, const torch::Tensor& targets,
                                   at::Generator& gen) const {
  if (states.dim() != 2 || targets.dim() != 1 || targets.size(0) != states.size(0)) {
    bad_shapes("ValueModel::loss", {states, targets}, "states [N, D] and targets [N]");
  }
  return torch::mse_loss(predict_sampled(states, gen), targets.to(torch::kFloat32));
}

double ValueModelImpl::loss_backward(const torch::Tensor& states, const torch::Tensor& targets, at::Generator& gen) {
  if (states.dim() != 2 || targets.dim() != 1 || targets.size(0) != states.size(0)) {
    bad_shapes("ValueModel::loss_backward", {states, targets}, "states [N, D] and targets [N]");
  }
  check_states(states, "ValueModel::loss_backward");
  return net_->mse_backward(states, targets.to(torch::kFloat32).unsqueeze(1), gen);
}

}  // namespace ar
