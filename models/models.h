#pragma once
/// \file
/// The paper's three learned models, each an MC-dropout MLP (section 5.2 defaults):
///   DynamicsModel f(s, a) -> s'      (predicts the normalized state difference)
///   RewardModel   r(s, a, s') -> r
///   ValueModel    V(s) -> value
/// Actions enter the models as float vectors [..., action_dim]: one-hot for discrete spaces
/// (see one_hot_actions), raw values for continuous ones.

#include "models/mlp.h"
#include "models/normalizer.h"

#include <ATen/core/Generator.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace ar {

/// Options for DynamicsModel.
/// Example:
///   DynamicsModel f(DynamicsModelOptions(/*state_dim=*/4, /*action_dim=*/2), gen);
struct DynamicsModelOptions {
  DynamicsModelOptions(int64_t state_dim, int64_t action_dim)
      : state_dim_(state_dim), action_dim_(action_dim) {}
  TORCH_ARG(int64_t, state_dim);
  /// Width of the encoded action (2 for CartPole's one-hot actions).
  TORCH_ARG(int64_t, action_dim);
  /// Hidden width. Default: 8 (paper, section 5.2).
  TORCH_ARG(int64_t, hidden) = 8;
  /// Hidden layers. Default: 2 (three linear layers, paper section 5.2).
  TORCH_ARG(int64_t, hidden_layers) = 2;
  /// MC-dropout probability. Default: 0.05 (paper).
  TORCH_ARG(double, dropout) = 0.05;
  /// Adam learning rate for whoever trains it. Default: 1e-3 (paper).
  TORCH_ARG(double, lr) = 1e-3;
 public:
  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// Options for RewardModel (input [s, a, s']).
struct RewardModelOptions {
  RewardModelOptions(int64_t state_dim, int64_t action_dim)
      : state_dim_(state_dim), action_dim_(action_dim) {}
  TORCH_ARG(int64_t, state_dim);
  TORCH_ARG(int64_t, action_dim);
  /// Hidden width. Default: 8 (paper).
  TORCH_ARG(int64_t, hidden) = 8;
  /// Hidden layers. Default: 2 (paper).
  TORCH_ARG(int64_t, hidden_layers) = 2;
  /// Dropout probability. Default: 0 (the paper puts dropout on f and V only).
  TORCH_ARG(double, dropout) = 0.0;
  /// Adam learning rate. Default: 1e-3 (paper).
  TORCH_ARG(double, lr) = 1e-3;
 public:
  void validate() const;
};

/// Options for ValueModel.
struct ValueModelOptions {
  explicit ValueModelOptions(int64_t state_dim) : state_dim_(state_dim) {}
  TORCH_ARG(int64_t, state_dim);
  /// Hidden width. Default: 256 (paper).
  TORCH_ARG(int64_t, hidden) = 256;
  /// Hidden layers. Default: 2 (paper).
  TORCH_ARG(int64_t, hidden_layers) = 2;
  /// MC-dropout probability. Default: 0.05 (paper).
  TORCH_ARG(double, dropout) = 0.05;
  /// Adam learning rate. Default: 1e-3 (paper).
  TORCH_ARG(double, lr) = 1e-3;
 public:
  void validate() const;
};

/// f(s, a) -> s'. The network sees normalized inputs [s, a] and predicts the normalized
/// difference s' - s; both normalizers are identity until fit_normalization() is called.
class DynamicsModelImpl : public torch::nn::Module {
 public:
  DynamicsModelImpl(DynamicsModelOptions options, at::Generator& init_gen);

  /// Fits the input normalizer on [s, a] and the target normalizer on s' - s.
  /// states [N, D], actions [N, A], next_states [N, D].
  void fit_normalization(const torch::Tensor& states, const torch::Tensor& actions,
                         const torch::Tensor& next_states);

  /// Deterministic prediction (no dropout): s [..., D], a [..., A] -> s' [..., D].
  torch::Tensor predict(const torch::Tensor& states, const torch::Tensor& actions) const;
  /// One MC-dropout sample with fresh masks per row: s [..., D], a [..., A] -> s' [..., D].
  torch::Tensor predict_sampled(const torch::Tensor& states, const torch::Tensor& actions,
                                at::Generator& gen) const;
  /// Particles with fixed masks: s [K, B, D], a [K, B, A] or [B, A] (shared by all particles)
  /// -> s' [K, B, D]; particle k uses mask k for all its rows.
  torch::Tensor predict_masked(const torch::Tensor& states, const torch::Tensor& actions,
                               const DropoutMasks& masks) const;
  /// Masks for K particles (see Mlp::sample_masks).
  DropoutMasks sample_masks(int64_t particles, at::Generator& gen) const;
  /// Mean and variance of s' over K MC-dropout samples: s [B, D], a [B, A] -> {[B, D], [B, D]}.
  /// Sample k uses dropout mask k for every row (weight-sampling form of MC dropout).
  MeanVar predict_mc(const torch::Tensor& states, const torch::Tensor& actions, int64_t samples,
                     at::Generator& gen) const;
  /// Training loss with dropout on: mean squared error between predicted and true normalized
  /// differences. s [N, D], a [N, A], s' [N, D] -> scalar.
  torch::Tensor loss(const torch::Tensor& states, const torch::Tensor& actions,
                     const torch::Tensor& next_states, at::Generator& gen) const;

  /// loss() and its backward in one pass without autograd (Mlp::mse_backward): adds the
  /// gradient to the parameters' grads and returns the loss. Shapes as loss().
  double loss_backward(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& next_states,
                       at::Generator& gen);

  const DynamicsModelOptions& options() const { return options_; }
  const Mlp& net() const { return net_; }
  const Normalizer& input_normalizer() const { return input_norm_; }
  const Normalizer& target_normalizer() const { return target_norm_; }

 private:
  torch::Tensor inputs(const torch::Tensor& states, const torch::Tensor& actions, const char* who) const;

  DynamicsModelOptions options_;
  Mlp net_{nullptr};
  Normalizer input_norm_{nullptr}, target_norm_{nullptr};
};
TORCH_MODULE(DynamicsModel);

/// r(s, a, s') -> scalar reward. No input normalization.
class RewardModelImpl : public torch::nn::Module {
 public:
  RewardModelImpl(RewardModelOptions options, at::Generator& init_gen);

  /// Deterministic: s [..., D], a [..., A], s' [..., D] -> r [...].
  torch::Tensor predict(const torch::Tensor& states, const torch::Tensor& actions,
                        const torch::Tensor& next_states) const;
  /// One sample with fresh dropout masks (identical to predict() at the default p = 0).
  torch::Tensor predict_sampled(const torch::Tensor& states, const torch::Tensor& actions,
                                const torch::Tensor& next_states, at::Generator& gen) const;
  /// Mean squared error to rewards [N], dropout on. Shapes as predict(); -> scalar.
  torch::Tensor loss(const torch::Tensor& states, const torch::Tensor& actions,
                     const torch::Tensor& next_states, const torch::Tensor& rewards,
                     at::Generator& gen) const;

  /// loss() and its backward without autograd (Mlp::mse_backward); returns the loss.
  double loss_backward(const torch::Tensor& states, const torch::Tensor& actions, const torch::Tensor& next_states,
                       const torch::Tensor& rewards, at::Generator& gen);

  const RewardModelOptions& options() const { return options_; }
  const Mlp& net() const { return net_; }

 private:
  torch::Tensor inputs(const torch::Tensor& states, const torch::Tensor& actions,
                       const torch::Tensor& next_states, const char* who) const;
  RewardModelOptions options_;
  Mlp net_{nullptr};
};
TORCH_MODULE(RewardModel);

/// V(s) -> scalar value, with MC dropout for its uncertainty.
class ValueModelImpl : public torch::nn::Module {
 public:
  ValueModelImpl(ValueModelOptions options, at::Generator& init_gen);

  /// Deterministic: s [..., D] -> V [...].
  torch::Tensor predict(const torch::Tensor& states) const;
  /// One MC-dropout sample with fresh masks per row: s [..., D] -> V [...].
  torch::Tensor predict_sampled(const torch::Tensor& states, at::Generator& gen) const;
  /// K MC-dropout samples: s [B, D] -> [K, B]. Sample k uses dropout mask k for every row
  /// (the weight-sampling form of MC dropout: K networks W^k, each applied to the whole batch).
  torch::Tensor samples(const torch::Tensor& states, int64_t samples, at::Generator& gen) const;
  /// Mean and variance over K samples: s [B, D] -> {[B], [B]}.
  MeanVar predict_mc(const torch::Tensor& states, int64_t samples, at::Generator& gen) const;
  /// One sample per slice: s [K, B, D] -> [K, B], slice k with dropout mask k (K masks drawn
  /// from `gen`), e.g. K particles each paired with its own network sample.
  torch::Tensor paired_samples(const torch::Tensor& states, at::Generator& gen) const;
  /// Mean squared error to targets [N], dropout on: s [N, D] -> scalar.
  torch::Tensor loss(const torch::Tensor& states, const torch::Tensor& targets, at::Generator& gen) const;

  /// loss() and its backward without autograd (Mlp::mse_backward); returns the loss.
  double loss_backward(const torch::Tensor& states, const torch::Tensor& targets, at::Generator& gen);

  const ValueModelOptions& options() const { return options_; }
  const Mlp& net() const { return net_; }

 private:
  void check_states(const torch::Tensor& states, const char* who) const;
  ValueModelOptions options_;
  Mlp net_{nullptr};
};
TORCH_MODULE(ValueModel);

}  // namespace ar
