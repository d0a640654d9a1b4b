#include "models/mlp.h"

#include <torch/torch.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ar {

void MlpOptions::validate() const {
  auto fail = [](const char* field, auto value, const char* expected) {
    std::ostringstream os;
    os << "MlpOptions: " << field << " = " << value << " is invalid; expected " << expected;
    throw std::invalid_argument(os.str());
  };
  if (in_ < 1) fail("in", in_, ">= 1");
  if (out_ < 1) fail("out", out_, ">= 1");
  if (hidden_ < 1) fail("hidden", hidden_, ">= 1");
  if (hidden_layers_ < 1) fail("hidden_layers", hidden_layers_, ">= 1");
  if (!(dropout_ >= 0.0 && dropout_ < 1.0)) fail("dropout", dropout_, "a value in [0, 1)");
}

MeanVar mean_var_over_samples(const torch::Tensor& samples) {
  if (samples.dim() < 1 || samples.size(0) < 2) {
    std::ostringstream os;
    os << "mean_var_over_samples: samples of shape " << samples.sizes()
       << " are invalid; expected [K, ...] with K >= 2";
    throw std::invalid_argument(os.str());
  }
  auto [var, mean] = torch::var_mean(samples, /*dim=*/0, /*unbiased=*/true, /*keepdim=*/false);
  return MeanVar{mean, var};
}

MlpImpl::MlpImpl(MlpOptions options, at::Generator& init_gen) : options_(options) {
  options_.validate();
  int64_t in = options_.in();
  for (int64_t i = 0; i <= options_.hidden_layers(); ++i) {
    const int64_t out = i < options_.hidden_layers() ? options_.hidden() : options_.out();
    weights_.push_back(register_parameter("weight" + std::to_string(i), torch::empty({out, in})));
    biases_.push_back(register_parameter("bias" + std::to_string(i), torch::empty({out})));
    in = out;
  }
  reset_parameters(init_gen);
}

void MlpImpl::reset_parameters(at::Generator& gen) {
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < weights_.size(); ++i) {
    // torch::nn::Linear's default: kaiming_uniform(a = sqrt(5)) gives bound 1/sqrt(fan_in), and
    // the bias uses the same bound.
    const double bound = 1.0 / std::sqrt(static_cast<double>(weights_[i].size(1)));
    weights_[i].uniform_(-bound, bound, gen);
    biases_[i].uniform_(-bound, bound, gen);
  }
}

void MlpImpl::check_input(const torch::Tensor& x, const char* who) const {
  if (x.dim() < 1 || x.size(-1) != options_.in() || x.scalar_type() != torch::kFloat32) {
    std::ostringstream os;
    os << "Mlp::" << who << ": input of shape " << x.sizes() << " and dtype " << x.dtype()
       << " is invalid; expected float32 [..., " << options_.in() << "]";
    throw std::invalid_argument(os.str());
  }
}

int64_t& mlp_flop_counter() {
  thread_local int64_t flops = 0;
  return flops;
}

torch::Tensor MlpImpl::run(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const {
  {
    int64_t macs = 0;
    for (const torch::Tensor& w : weights_) macs += w.size(0) * w.size(1);
    const int64_t rows = x.size(-1) > 0 ? x.numel() / x.size(-1) : 0;
    mlp_flop_counter() += 2 * macs * rows * (torch::GradMode::is_enabled() ? 3 : 1);
  }
  torch::Tensor h = x;
  const size_t last = weights_.size() - 1;
  for (size_t i = 0; i < last; ++i) {
    if (i == 0 && masks != nullptr && x.dim() == 3 && x.size(0) > 1 && x.stride(0) == 0) {
      // The K particles share one input (an expanded [B, in] view) and dropout only acts after
      // the activation, so the first layer is the same for all of them: compute it once. The
      // [1, B, hidden] result regains its K rows from the [K, 1, hidden] mask.
      h = torch::tanh(torch::nn::functional::linear(x[0], weights_[0], biases_[0])).unsqueeze(0);
    } else {
      h = torch::tanh(torch::nn::functional::linear(h, weights_[i], biases_[i]));
    }
    if (masks != nullptr) h = h * (*masks)[i];
  }
  return torch::nn::functional::linear(h, weights_[last], biases_[last]);
}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) const {
  check_input(x, "forward");
  return run(x, nullptr);
}

torch::Tensor MlpImpl::forward_sampled(const torch::Tensor& x, at::Generator& gen) const {
  check_input(x, "forward_sampled");
  if (options_.dropout() == 0.0) return run(x, nullptr);
  const double keep = 1.0 - options_.dropout();
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = options_.hidden();
  std::vector<torch::Tensor> masks;
  for (int64_t i = 0; i < options_.hidden_layers(); ++i) {
    masks.push_back(torch::empty(shape).bernoulli_(keep, gen).div_(keep));
  }
  return run(x, &masks);
}

DropoutMasks MlpImpl::sample_masks(int64_t particles, at::Generator& gen) const {
  if (particles < 1) {
    throw std::invalid_argument("Mlp::sample_masks: particles = " + std::to_string(particles) +
                                " is invalid; expected >= 1");
  }
  DropoutMasks m;
  const double keep = 1.0 - options_.dropout();
  for (int64_t i = 0; i < options_.hidden_layers(); ++i) {
    if (options_.dropout() == 0.0) {
      m.layers.push_back(torch::ones({particles, options_.hidden()}));
    } else {
      m.layers.push_back(torch::empty({particles, options_.hidden()}).bernoulli_(keep, gen).div_(keep));
    }
  }
  return m;
}

torch::Tensor MlpImpl::forward_masked(const torch::Tensor& x, const DropoutMasks& masks) const {
  check_input(x, "forward_masked");
  const auto n_layers = static_cast<size_t>(options_.hidden_layers());
  if (x.dim() != 3 || masks.layers.size() != n_layers || masks.particles() != x.size(0)) {
    std::ostringstream os;
    os << "Mlp::forward_masked: input " << x.sizes() << " with " << masks.layers.size()
       << " mask layers for " << masks.particles() << " particles is invalid; expected [K, B, "
       << options_.in() << "] and " << n_layers << " masks of [K, " << options_.hidden() << "]";
    throw std::invalid_argument(os.str());
  }
  std::vector<torch::Tensor> per_particle;
  for (const torch::Tensor& m : masks.layers) {
    if (m.dim() != 2 || m.size(1) != options_.hidden()) {
      std::ostringstream os;
      os << "Mlp::forward_masked: mask of shape " << m.sizes() << " is invalid; expected [K, "
         << options_.hidden() << "]";
      throw std::invalid_argument(os.str());
    }
    // [K, 1, hidden] broadcasts mask k over the B rows of particle k.
    per_particle.push_back(m.unsqueeze(1));
  }
  return run(x, &per_particle);
}

torch::Tensor one_hot_actions(const torch::Tensor& actions, int64_t n) {
  if (actions.scalar_type() != torch::kLong) {
    std::ostringstream os;
    os << "one_hot_actions: dtype " << actions.dtype() << " is invalid; expected int64 indices";
    throw std::invalid_argument(os.str());
  }
  if (actions.numel() > 0) {
    const int64_t lo = actions.min().item<int64_t>(), hi = actions.max().item<int64_t>();
    if (lo < 0 || hi >= n) {
      throw std::invalid_argument("one_hot_actions: action index " + std::to_string(lo < 0 ? lo : hi) +
                                  " is invalid; expected a value in [0, " + std::to_string(n) + ")");
    }
  }
  return torch::one_hot(actions, n).to(torch::kFloat32);
}

}  // namespace ar
