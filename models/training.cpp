#include "models/training.h"

#include <torch/torch.h>

#include <stdexcept>

namespace ar {

std::unique_ptr<torch::optim::Adam> make_adam(torch::nn::Module& module, double lr) {
  if (!(lr > 0.0)) {
    throw std::invalid_argument("make_adam: lr = " + std::to_string(lr) + " is invalid; expected > 0");
  }
  return std::make_unique<torch::optim::Adam>(module.parameters(), torch::optim::AdamOptions(lr));
}

double optimize(torch::optim::Optimizer& optimizer, const torch::Tensor& loss) {
  optimizer.zero_grad();
  loss.backward();
  optimizer.step();
  return loss.item<double>();
}

}  // namespace ar
