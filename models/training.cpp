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

namespace {

void check_same(const std::vector<torch::Tensor>& t, const std::vector<torch::Tensor>& s, const char* who) {
  bool same = t.size() == s.size();
  for (size_t i = 0; same && i < t.size(); ++i) same = t[i].sizes() == s[i].sizes();
  if (!same) {
    throw std::invalid_argument(std::string(who) + ": target and source have different parameter shapes; expected "
                                "two modules of the same architecture");
  }
}

}  // namespace

void hard_update(torch::nn::Module& target, const torch::nn::Module& source) {
  torch::NoGradGuard no_grad;
  const auto tp = target.parameters(), sp = source.parameters();
  check_same(tp, sp, "hard_update");
  for (size_t i = 0; i < tp.size(); ++i) tp[i].copy_(sp[i]);
  const auto tb = target.buffers(), sb = source.buffers();
  check_same(tb, sb, "hard_update");
  for (size_t i = 0; i < tb.size(); ++i) tb[i].copy_(sb[i]);
}

void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau) {
  if (!(tau > 0.0 && tau <= 1.0)) {
    throw std::invalid_argument("soft_update: tau = " + std::to_string(tau) + " is invalid; expected a value in (0, 1]");
  }
  torch::NoGradGuard no_grad;
  const auto tp = target.parameters(), sp = source.parameters();
  check_same(tp, sp, "soft_update");
  for (size_t i = 0; i < tp.size(); ++i) tp[i].mul_(1.0 - tau).add_(sp[i], tau);
}

}  // namespace ar
