#include "models/normalizer.h"

#include <torch/torch.h>

#include <sstream>
#include <stdexcept>

namespace ar {

NormalizerImpl::NormalizerImpl(int64_t dim) {
  if (dim < 1) {
    throw std::invalid_argument("Normalizer: dim = " + std::to_string(dim) + " is invalid; expected >= 1");
  }
  mean_ = register_buffer("mean", torch::zeros({dim}));
  std_ = register_buffer("std", torch::ones({dim}));
}

void NormalizerImpl::fit(const torch::Tensor& data) {
  if (data.dim() != 2 || data.size(1) != dim() || data.size(0) < 1) {
    std::ostringstream os;
    os << "Normalizer::fit: data of shape " << data.sizes() << " is invalid; expected [N >= 1, "
       << dim() << "]";
    throw std::invalid_argument(os.str());
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor d = data.to(torch::kFloat32);
  auto [var, mean] = torch::var_mean(d, /*dim=*/0, /*unbiased=*/false, /*keepdim=*/false);
  torch::Tensor std = var.sqrt();
  std = torch::where(std < 1e-6, torch::ones_like(std), std);
  mean_.copy_(mean);
  std_.copy_(std);
}

torch::Tensor NormalizerImpl::normalize(const torch::Tensor& x) const { return (x - mean_) / std_; }

torch::Tensor NormalizerImpl::denormalize(const torch::Tensor& x) const { return x * std_ + mean_; }

}  // namespace ar
