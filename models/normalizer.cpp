#include "models/normalizer.h"

#include "models/kernels/elementwise.h"

#include <torch/torch.h>

#include <sstream>
#include <stdexcept>
#include <vector>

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

namespace {
// The host loops need float32 operands, and no autograd graph to build through them.
bool host_path(std::initializer_list<const torch::Tensor*> ts) {
  for (const torch::Tensor* t : ts) {
    if (t->scalar_type() != torch::kFloat32 || (torch::GradMode::is_enabled() && t->requires_grad())) return false;
  }
  return true;
}
}  // namespace

torch::Tensor NormalizerImpl::normalize(const torch::Tensor& x) const {
  if (x.dim() < 1 || x.size(-1) != dim() || !host_path({&x, &mean_, &std_})) return (x - mean_) / std_;
  const torch::Tensor c = x.contiguous();
  torch::Tensor out = torch::empty(c.sizes());
  const kernels::Columns part{c.data_ptr<float>(), dim()};
  kernels::normalize_concat(&part, 1, c.numel() / dim(), mean_.data_ptr<float>(), std_.data_ptr<float>(),
                            out.data_ptr<float>());
  return out;
}

torch::Tensor NormalizerImpl::normalize_concat(const torch::Tensor& a, const torch::Tensor& b) const {
  if (a.dim() < 1 || a.dim() != b.dim() || a.size(-1) + b.size(-1) != dim() ||
      a.sizes().slice(0, a.dim() - 1) != b.sizes().slice(0, b.dim() - 1) || !host_path({&a, &b, &mean_, &std_})) {
    return normalize(torch::cat({a, b}, -1));
  }
  const torch::Tensor ac = a.contiguous(), bc = b.contiguous();
  std::vector<int64_t> shape(a.sizes().begin(), a.sizes().end());
  shape.back() = dim();
  torch::Tensor out = torch::empty(shape);
  const kernels::Columns parts[2] = {{ac.data_ptr<float>(), a.size(-1)}, {bc.data_ptr<float>(), b.size(-1)}};
  kernels::normalize_concat(parts, 2, out.numel() / dim(), mean_.data_ptr<float>(), std_.data_ptr<float>(),
                            out.data_ptr<float>());
  return out;
}

torch::Tensor NormalizerImpl::denormalize(const torch::Tensor& x) const {
  if (x.dim() < 1 || x.size(-1) != dim() || !host_path({&x, &mean_, &std_})) return x * std_ + mean_;
  const torch::Tensor c = x.contiguous();
  torch::Tensor out = torch::empty(c.sizes());
  kernels::denormalize_add(c.data_ptr<float>(), c.numel() / dim(), dim(), std_.data_ptr<float>(), mean_.data_ptr<float>(),
                           nullptr, out.data_ptr<float>());
  return out;
}

torch::Tensor NormalizerImpl::add_denormalized(const torch::Tensor& base, const torch::Tensor& x) const {
  if (x.dim() < 1 || x.size(-1) != dim() || base.sizes() != x.sizes() || !host_path({&base, &x, &mean_, &std_})) {
    return base + denormalize(x);
  }
  const torch::Tensor c = x.contiguous(), bc = base.contiguous();
  torch::Tensor out = torch::empty(c.sizes());
  kernels::denormalize_add(c.data_ptr<float>(), c.numel() / dim(), dim(), std_.data_ptr<float>(), mean_.data_ptr<float>(),
                           bc.data_ptr<float>(), out.data_ptr<float>());
  return out;
}

}  // namespace ar
