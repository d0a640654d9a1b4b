#pragma once
/// \file
/// Small training helpers shared by agents.

#include <torch/nn/module.h>
#include <torch/optim/adam.h>
#include <torch/types.h>

#include <memory>

namespace ar {

/// Adam over all parameters of `module` with learning rate `lr` (> 0, else std::invalid_argument).
std::unique_ptr<torch::optim::Adam> make_adam(torch::nn::Module& module, double lr);

/// zero_grad, backward on `loss` (a scalar), one optimizer step. Returns the loss value.
double optimize(torch::optim::Optimizer& optimizer, const torch::Tensor& loss);

/// target <- source for every parameter and buffer (same architecture, else std::invalid_argument).
void hard_update(torch::nn::Module& target, const torch::nn::Module& source);
/// target <- (1 - tau) target + tau source for every parameter; tau in (0, 1].
void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau);

}  // namespace ar
