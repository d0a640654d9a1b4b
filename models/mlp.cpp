#include "models/mlp.h"

#include "models/kernels/blas.h"
#include "models/kernels/dense.h"
#include "models/kernels/dropout.h"
#include "models/kernels/elementwise.h"
#include "models/kernels/fast_tanh.h"
#include "models/kernels/mc_head.h"
#include "models/kernels/optim.h"
#include "models/kernels/small_mlp.h"
#include "models/training.h"

#include <torch/torch.h>

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

torch::Tensor fast_tanh_into(const torch::Tensor& x, torch::Tensor out) {
  kernels::fast_tanh(x.data_ptr<float>(), out.data_ptr<float>(), x.numel());
  return out;
}

// tanh through kernels::fast_tanh, differentiable with torch's own tanh backward.
struct FastTanh : public torch::autograd::Function<FastTanh> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x) {
    const torch::Tensor c = x.contiguous();
    torch::Tensor y = fast_tanh_into(c, torch::empty_like(c));
    ctx->save_for_backward({y});
    return y;
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    return {torch::tanh_backward(grad[0], ctx->get_saved_variables()[0])};
  }
};

// x [N, in] times wt [in, out], plus bias [out] when defined, through kernels::dense_affine
// when it takes the width; undefined otherwise (the caller uses BLAS). x, wt contiguous.
torch::Tensor fast_affine(const torch::Tensor& x, const torch::Tensor& wt, const torch::Tensor& bias) {
  const int64_t out = wt.size(1);
  if (!kernels::dense_affine_takes(out) || !x.is_contiguous() || !wt.is_contiguous()) return {};
  torch::Tensor y = torch::empty({x.size(0), out});
  kernels::dense_affine(x.data_ptr<float>(), x.size(0), x.size(1), wt.data_ptr<float>(),
                        bias.defined() ? bias.data_ptr<float>() : nullptr, out, y.data_ptr<float>());
  return y;
}

}  // namespace

torch::Tensor activation(torch::Tensor x) {
  if (x.scalar_type() != torch::kFloat32) return torch::tanh(x);
  if (torch::GradMode::is_enabled() && x.requires_grad()) return FastTanh::apply(x);
  // No autograd: overwrite a fresh contiguous result (the caller's temporary) in place.
  if (x.is_contiguous() && x.use_count() == 1 && x.storage().use_count() == 1) return fast_tanh_into(x, x);
  const torch::Tensor c = x.contiguous();
  return fast_tanh_into(c, torch::empty_like(c));
}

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
  if ((torch::GradMode::is_enabled() && samples.requires_grad()) || samples.scalar_type() != torch::kFloat32) {
    auto [var, mean] = torch::var_mean(samples, /*dim=*/0, /*unbiased=*/true, /*keepdim=*/false);
    return MeanVar{mean, var};
  }
  // Two passes over [K, n] in plain loops, accumulated in double: torch's reduction over the
  // outer dim cost ~15 us on the rollout's [10, 32, 4], more than the 8-wide dynamics pass.
  const torch::Tensor x = samples.contiguous();
  const int64_t k = x.size(0), n = x.numel() / k;
  torch::Tensor mean = torch::empty(x.sizes().slice(1)), var = torch::empty(x.sizes().slice(1));
  const float* in = x.data_ptr<float>();
  std::vector<double> m(static_cast<size_t>(n), 0.0), v(static_cast<size_t>(n), 0.0);
  for (int64_t s = 0; s < k; ++s) {
    for (int64_t i = 0; i < n; ++i) m[i] += in[s * n + i];
  }
  for (int64_t i = 0; i < n; ++i) m[i] /= static_cast<double>(k);
  for (int64_t s = 0; s < k; ++s) {
    for (int64_t i = 0; i < n; ++i) {
      const double d = in[s * n + i] - m[i];
      v[i] += d * d;
    }
  }
  float* mo = mean.data_ptr<float>();
  float* vo = var.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    mo[i] = static_cast<float>(m[i]);
    vo[i] = static_cast<float>(v[i] / static_cast<double>(k - 1));
  }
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

int64_t& mlp_executed_flop_counter() {
  thread_local int64_t flops = 0;
  return flops;
}

void MlpImpl::count_flops(int64_t rows, bool with_backward, bool executed_too) const {
  int64_t macs = 0;
  for (const torch::Tensor& w : weights_) macs += w.size(0) * w.size(1);
  const int64_t flops = 2 * macs * rows * (with_backward ? 3 : 1);
  mlp_flop_counter() += flops;
  if (executed_too) mlp_executed_flop_counter() += flops;
}

torch::Tensor MlpImpl::run_small(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const {
  const int64_t in = options_.in(), width = options_.hidden();
  std::vector<int64_t> out_shape(x.sizes().begin(), x.sizes().end());
  out_shape.back() = options_.out();
  torch::Tensor xc;
  int64_t k = 1, b = x.numel() / in, k_stride = 0;
  std::vector<torch::Tensor> mc;  // contiguous [K, hidden] masks
  if (masks != nullptr) {
    const torch::Tensor& m0 = masks->front();
    if (x.dim() == 3 && m0.dim() == 3 && m0.size(0) == x.size(0) && m0.size(1) == 1) {
      // Per-particle masks [K, 1, H] over x [K, B, in]; a stride-0 K means one shared input.
      k = x.size(0);
      b = x.size(1);
      if (x.stride(0) == 0 && x[0].is_contiguous()) {
        xc = x[0];
      } else {
        xc = x.contiguous();
        k_stride = b * in;
      }
      for (const torch::Tensor& m : *masks) mc.push_back(m.squeeze(1).contiguous());
    } else if (m0.dim() == x.dim() && m0.sizes().slice(0, x.dim() - 1) == x.sizes().slice(0, x.dim() - 1)) {
      // A mask for every row (forward_sampled): each row is its own sample.
      k = b;
      b = 1;
      xc = x.contiguous();
      k_stride = in;
      for (const torch::Tensor& m : *masks) mc.push_back(m.reshape({k, width}).contiguous());
    } else {
      return {};
    }
  } else {
    xc = x.contiguous();
  }
  torch::Tensor y = torch::empty(out_shape);
  if (k * b == 0) return y;
  std::vector<kernels::DenseLayer> layers;
  for (size_t i = 0; i < weights_.size(); ++i) {
    if (!weights_[i].is_contiguous() || !biases_[i].is_contiguous()) return {};
    layers.push_back({weights_[i].data_ptr<float>(), biases_[i].data_ptr<float>(), weights_[i].size(1), weights_[i].size(0)});
  }
  std::vector<const float*> mask_ptrs;
  for (const torch::Tensor& m : mc) mask_ptrs.push_back(m.data_ptr<float>());
  kernels::small_mlp_forward(xc.data_ptr<float>(), k, b, k_stride, layers.data(), static_cast<int64_t>(layers.size()),
                             masks != nullptr ? mask_ptrs.data() : nullptr, y.data_ptr<float>());
  return y;
}

torch::Tensor MlpImpl::run(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const {
  const int64_t rows = x.size(-1) > 0 ? x.numel() / x.size(-1) : 0;
  const bool backward = torch::GradMode::is_enabled();
  // K particles that share one input (an expanded [B, in] view) compute the first layer once,
  // on both paths below (run_small when that input is contiguous).
  const bool shared_first = masks != nullptr && x.dim() == 3 && x.size(0) > 1 && x.stride(0) == 0 &&
                            (backward || options_.hidden() >= kSparseDropoutMinWidth || x[0].is_contiguous());
  count_flops(rows, backward);
  if (shared_first) {
    const int64_t saved = (x.size(0) - 1) * x.size(1) * weights_[0].size(0) * weights_[0].size(1);
    mlp_executed_flop_counter() -= 2 * saved * (backward ? 3 : 1);
  }
  // Narrow nets without autograd: one torch-free call instead of ~3 torch ops per layer.
  if (!torch::GradMode::is_enabled() && options_.hidden() < kSparseDropoutMinWidth) {
    torch::Tensor y = run_small(x, masks);
    if (y.defined()) return y;
  }
  // Wider nets without autograd: the same products through BLAS directly, bit for bit.
  if (!torch::GradMode::is_enabled()) {
    torch::Tensor y = run_host(x, masks);
    if (y.defined()) return y;
  }
  torch::Tensor h = x;
  const size_t last = weights_.size() - 1;
  for (size_t i = 0; i < last; ++i) {
    if (i == 0 && masks != nullptr && x.dim() == 3 && x.size(0) > 1 && x.stride(0) == 0) {
      // The K particles share one input (an expanded [B, in] view) and dropout only acts after
      // the activation, so the first layer is the same for all of them: compute it once. The
      // [1, B, hidden] result regains its K rows from the [K, 1, hidden] mask.
      h = activation(torch::nn::functional::linear(x[0], weights_[0], biases_[0])).unsqueeze(0);
    } else {
      h = activation(torch::nn::functional::linear(h, weights_[i], biases_[i]));
    }
    if (masks != nullptr) h = h * (*masks)[i];
  }
  return torch::nn::functional::linear(h, weights_[last], biases_[last]);
}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) const {
  check_input(x, "forward");
  return run(x, nullptr);
}

namespace {

void check_keep(double keep) {
  if (!(keep > 0.0 && keep <= 1.0)) {
    throw std::invalid_argument("dropout_mask: keep = " + std::to_string(keep) + " is invalid; expected (0, 1]");
  }
}

// Fills out[0, n) with an inverted-dropout mask drawn from `gen` (dropout_mask's draws).
void fill_dropout_mask(float* out, int64_t n, double keep, at::Generator& gen) {
  check_keep(keep);
  const auto scale = static_cast<float>(1.0 / keep);
  // One 32-bit draw per unit, kept when below keep * 2^32: Bernoulli(keep) to within 2^-32.
  // torch's bernoulli_(p) spent ~9% of a V-learning step drawing these masks, and one call of
  // the generator per unit still ~4 ns: the draws come from a SplitMix64 stream (two draws per
  // hash, kernels/dropout.h) seeded by one 64-bit draw of `gen`, so every mask is still fixed
  // by `gen`'s state.
  const auto threshold = static_cast<uint64_t>(std::llround(keep * 4294967296.0));
  uint64_t state = 0;
  {
    auto* impl = at::check_generator<at::CPUGeneratorImpl>(gen);
    std::lock_guard<std::mutex> lock(gen.mutex());
    state = impl->random64();
  }
  kernels::dropout_fill(out, n, state, threshold, scale);
}

}  // namespace

torch::Tensor dropout_mask(at::IntArrayRef shape, double keep, at::Generator& gen) {
  check_keep(keep);
  torch::Tensor m = torch::empty(shape);
  fill_dropout_mask(m.data_ptr<float>(), m.numel(), keep, gen);
  return m;
}

torch::Tensor MlpImpl::forward_sampled(const torch::Tensor& x, at::Generator& gen) const {
  check_input(x, "forward_sampled");
  if (options_.dropout() == 0.0) return run(x, nullptr);
  const double keep = 1.0 - options_.dropout();
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = options_.hidden();
  std::vector<torch::Tensor> masks;
  for (int64_t i = 0; i < options_.hidden_layers(); ++i) {
    masks.push_back(dropout_mask(shape, keep, gen));
  }
  return run(x, &masks);
}

double MlpImpl::mse_backward(const torch::Tensor& x, const torch::Tensor& target, at::Generator& gen) {
  check_input(x, "mse_backward");
  if (x.dim() != 2 || target.dim() != 2 || target.size(0) != x.size(0) || target.size(1) != options_.out()) {
    std::ostringstream os;
    os << "Mlp::mse_backward: input " << x.sizes() << " and target " << target.sizes() << " are invalid; expected [N, "
       << options_.in() << "] and [N, " << options_.out() << "]";
    throw std::invalid_argument(os.str());
  }
  return backward_mse(x, target, torch::Tensor(), gen);
}

double MlpImpl::selected_mse_backward(const torch::Tensor& x, const torch::Tensor& columns, const torch::Tensor& target,
                                      at::Generator& gen) {
  check_input(x, "selected_mse_backward");
  if (x.dim() != 2 || columns.dim() != 1 || columns.scalar_type() != torch::kLong || columns.size(0) != x.size(0) ||
      target.dim() != 1 || target.size(0) != x.size(0)) {
    std::ostringstream os;
    os << "Mlp::selected_mse_backward: input " << x.sizes() << ", columns " << columns.sizes() << " ("
       << columns.scalar_type() << ") and target " << target.sizes() << " are invalid; expected [N, " << options_.in()
       << "], [N] int64 and [N]";
    throw std::invalid_argument(os.str());
  }
  if (columns.numel() > 0) {
    const torch::Tensor c = columns.contiguous();
    const int64_t* cp = c.data_ptr<int64_t>();
    const auto [lo_it, hi_it] = std::minmax_element(cp, cp + c.numel());
    const int64_t lo = *lo_it, hi = *hi_it;
    if (lo < 0 || hi >= options_.out()) {
      throw std::invalid_argument("Mlp::selected_mse_backward: column " + std::to_string(lo < 0 ? lo : hi) +
                                  " is invalid; expected one in [0, " + std::to_string(options_.out()) + ")");
    }
  }
  return backward_mse(x, target, columns, gen);
}

double MlpImpl::backward_mse(const torch::Tensor& x, const torch::Tensor& target, const torch::Tensor& columns,
                             at::Generator& gen) {
  torch::NoGradGuard no_grad;
  const int64_t n = x.size(0);
  const size_t hidden = weights_.size() - 1;
  count_flops(n, /*with_backward=*/true);
  double host_loss = 0.0;
  if (host_backward_mse(x, target, columns, gen, host_loss)) return host_loss;
  // The same draws, in the same order, as forward_sampled.
  std::vector<torch::Tensor> masks;
  if (options_.dropout() > 0.0) {
    for (size_t i = 0; i < hidden; ++i) masks.push_back(dropout_mask({n, options_.hidden()}, 1.0 - options_.dropout(), gen));
  }
  // h[l]: input of linear layer l; act[l]: tanh output of hidden layer l (h[l + 1] = act[l] * mask).
  std::vector<torch::Tensor> h(hidden + 1), act(hidden);
  h[0] = x;
  for (size_t l = 0; l < hidden; ++l) {
    // Hidden layer 1 has its transpose cached for the K-sample kernels: the dense kernel can
    // take it (V's 256 x 256 product, the largest of a training pass).
    torch::Tensor z = l == 1 && kernels::dense_affine_takes(weights_[l].size(0))
                          ? fast_affine(h[l], transposed_hidden_weight(), biases_[l])
                          : torch::Tensor();
    if (!z.defined()) z = torch::addmm(biases_[l], h[l], weights_[l].t());
    act[l] = activation(std::move(z));
    h[l + 1] = masks.empty() ? act[l] : act[l] * masks[l];
  }
  const torch::Tensor out = torch::addmm(biases_[hidden], h[hidden], weights_[hidden].t());
  const torch::Tensor index = columns.defined() ? columns.unsqueeze(1) : torch::Tensor();
  const torch::Tensor diff = columns.defined() ? out.gather(1, index).squeeze(1) - target : out - target;
  const double loss = diff.square().mean().item<double>();
  // d loss / d output: only the selected column of each row has one.
  torch::Tensor dz = diff * (2.0 / static_cast<double>(diff.numel()));
  if (columns.defined()) dz = torch::zeros_like(out).scatter_(1, index, dz.unsqueeze(1));
  backprop(h, act, masks, std::move(dz), /*params=*/true, /*input_grad=*/false);
  return loss;
}

torch::Tensor MlpImpl::backprop(const std::vector<torch::Tensor>& h, const std::vector<torch::Tensor>& act,
                                const std::vector<torch::Tensor>& masks, torch::Tensor dz, bool params, bool input_grad) {
  const auto accumulate = [](const torch::Tensor& p, torch::Tensor g) {
    if (p.grad().defined()) {
      const_cast<torch::Tensor&>(p).mutable_grad().add_(g);
    } else {
      const_cast<torch::Tensor&>(p).mutable_grad() = std::move(g);
    }
  };
  for (size_t l = weights_.size(); l-- > 0;) {
    const bool fast = kernels::dense_affine_takes(weights_[l].size(1));
    if (params) {
      torch::Tensor dw = fast ? fast_affine(dz.t().contiguous(), h[l], torch::Tensor()) : torch::Tensor();  // [out_l, in_l]
      accumulate(weights_[l], dw.defined() ? dw : dz.t().mm(h[l]));
      accumulate(biases_[l], dz.sum(0));
    }
    if (l == 0 && !input_grad) break;
    torch::Tensor dh = fast ? fast_affine(dz, weights_[l], torch::Tensor()) : torch::Tensor();  // [N, in_l]
    if (!dh.defined()) dh = dz.mm(weights_[l]);
    if (l == 0) return dh;
    if (!masks.empty()) dh.mul_(masks[l - 1]);
    dz = torch::tanh_backward(dh, act[l - 1]);
  }
  return torch::Tensor();
}

torch::Tensor MlpImpl::backward_from(const torch::Tensor& x, const torch::Tensor& grad_out, bool params, bool input_grad) {
  check_input(x, "backward_from");
  if (x.dim() != 2 || grad_out.dim() != 2 || grad_out.size(0) != x.size(0) || grad_out.size(1) != options_.out()) {
    std::ostringstream os;
    os << "Mlp::backward_from: input " << x.sizes() << " and output gradient " << grad_out.sizes()
       << " are invalid; expected [N, " << options_.in() << "] and [N, " << options_.out() << "]";
    throw std::invalid_argument(os.str());
  }
  torch::NoGradGuard no_grad;
  const size_t hidden = weights_.size() - 1;
  count_flops(x.size(0), /*with_backward=*/true);
  torch::Tensor host_dx;
  if (host_backward_from(x, grad_out, params, input_grad, host_dx)) return host_dx;
  std::vector<torch::Tensor> h(hidden + 1), act(hidden);
  h[0] = x;
  for (size_t l = 0; l < hidden; ++l) {
    act[l] = activation(torch::addmm(biases_[l], h[l], weights_[l].t()));
    h[l + 1] = act[l];
  }
  return backprop(h, act, {}, grad_out.to(torch::kFloat32), params, input_grad);
}

// ---- The training passes in host loops and BLAS calls ------------------------------------------
//
// Each step below is the torch op of the path above it with the same arithmetic: the products
// through the BLAS sgemm_ libtorch calls, with the arguments its addmm and mm pass; the bias
// sums in libtorch's order (kernels::column_sum, or torch itself for widths that function does
// not take); tanh's derivative rounded as libtorch's kernels round it; every other step one
// rounded product or sum per element. Test Mlp.HostTrainingPassEqualsTorchOps.

namespace {

std::atomic<bool> g_host_training{true};

// A float32 tensor of CPU memory that the host pass can read as a dense row-major array.
bool host_readable(const torch::Tensor& t) {
  return t.defined() && t.device().is_cpu() && t.scalar_type() == torch::kFloat32 && t.is_contiguous();
}

// Whether every layer's weight and bias is host_readable.
bool host_readable(const std::vector<torch::Tensor>& weights, const std::vector<torch::Tensor>& biases) {
  for (size_t i = 0; i < weights.size(); ++i) {
    if (!host_readable(weights[i]) || !host_readable(biases[i])) return false;
  }
  return true;
}

// z [n, out] = h [n, in] w^T + b, as torch::addmm(b, h, w.t()) computes it: b copied into every
// row, then sgemm with beta 1 on the row-major result read as column-major [out, n].
void host_addmm(const float* h, int64_t n, const torch::Tensor& w, const torch::Tensor& b, float* z) {
  const int64_t out = w.size(0), in = w.size(1);
  const float* bp = b.data_ptr<float>();
  for (int64_t r = 0; r < n; ++r) std::copy(bp, bp + out, z + r * out);
  kernels::sgemm('t', 'n', out, n, in, w.data_ptr<float>(), in, h, in, 1.0f, z, out);
}

// p.grad() += g, as backprop's accumulate does (g becomes the grad when none is defined).
void add_to_grad(const torch::Tensor& p, const float* g) {
  torch::Tensor& grad = const_cast<torch::Tensor&>(p).mutable_grad();
  const int64_t n = p.numel();
  if (!grad.defined()) {
    grad = torch::empty(p.sizes());
    std::copy(g, g + n, grad.data_ptr<float>());
  } else if (host_readable(grad)) {
    float* d = grad.data_ptr<float>();
    for (int64_t i = 0; i < n; ++i) d[i] = d[i] + g[i];
  } else {
    grad.add_(torch::from_blob(const_cast<float*>(g), p.sizes()));
  }
}

}  // namespace

namespace {
// Whether the sgemm_ found in the process computes libtorch's addmm bit for bit: checked once
// on a small product, so that a libtorch bound to another BLAS than the process's first
// (a hidden static MKL, -Bsymbolic) turns the host path off instead of changing results.
bool blas_matches_torch() {
  if (!kernels::blas_available()) return false;
  torch::NoGradGuard no_grad;
  const torch::Tensor x = torch::linspace(-1.3, 2.1, 7 * 37).reshape({7, 37}).sin();
  const torch::Tensor w = torch::linspace(-0.7, 0.9, 19 * 37).reshape({19, 37}).cos();
  const torch::Tensor b = torch::linspace(-0.2, 0.3, 19);
  torch::Tensor y = torch::empty({7, 19});
  host_addmm(x.data_ptr<float>(), 7, w, b, y.data_ptr<float>());
  return torch::equal(y, torch::addmm(b, x, w.t()));
}
}  // namespace

void MlpImpl::set_host_training(bool on) { g_host_training.store(on); }
bool MlpImpl::host_training() {
  static const bool matches = blas_matches_torch();
  return g_host_training.load() && matches;
}

int64_t& mlp_host_pass_counter() {
  thread_local int64_t passes = 0;
  return passes;
}

struct MlpImpl::HostPass {
  int64_t n = 0;
  const float* x = nullptr;              // [n, in]
  std::vector<std::vector<float>> mask;  // per hidden layer [n, hidden]; empty without dropout
  std::vector<std::vector<float>> act;   // tanh output of hidden layer l, [n, width]
  std::vector<std::vector<float>> h;     // h[l] = act[l - 1] * mask[l - 1] (l >= 1, with dropout)
  std::vector<float> out;                // [n, out]
  // The input of linear layer l.
  const float* input(size_t l) const {
    if (l == 0) return x;
    return mask.empty() ? act[l - 1].data() : h[l].data();
  }
};

bool MlpImpl::host_takes(const torch::Tensor& x) const {
  // A strided x would take other branches on the torch path (fast_affine refuses it): decline.
  if (!host_training() || x.dim() != 2 || x.size(0) < 1 || !host_readable(x)) return false;
  return host_readable(weights_, biases_);
}

void MlpImpl::host_forward(HostPass& pass, bool dense_hidden) const {
  const size_t hidden = weights_.size() - 1;
  const int64_t n = pass.n;
  pass.act.resize(hidden);
  if (!pass.mask.empty()) pass.h.resize(hidden + 1);
  for (size_t l = 0; l < hidden; ++l) {
    const int64_t out = weights_[l].size(0), in = weights_[l].size(1);
    std::vector<float>& z = pass.act[l];
    z.resize(static_cast<size_t>(n * out));
    // backward_mse's layer 1 goes through the dense kernel where it takes the width.
    const bool dense = dense_hidden && l == 1 && kernels::dense_affine_takes(out);
    if (dense) {
      kernels::dense_affine(pass.input(l), n, in, transposed_hidden_weight().data_ptr<float>(),
                            biases_[l].data_ptr<float>(), out, z.data());
    } else {
      host_addmm(pass.input(l), n, weights_[l], biases_[l], z.data());
    }
    kernels::fast_tanh(z.data(), z.data(), n * out);
    if (!pass.mask.empty()) {
      std::vector<float>& hl = pass.h[l + 1];
      const std::vector<float>& m = pass.mask[l];
      hl.resize(z.size());
      for (size_t i = 0; i < z.size(); ++i) hl[i] = z[i] * m[i];
    }
  }
  pass.out.resize(static_cast<size_t>(n * weights_[hidden].size(0)));
  host_addmm(pass.input(hidden), n, weights_[hidden], biases_[hidden], pass.out.data());
  ++mlp_host_pass_counter();
}

void MlpImpl::host_backprop(const HostPass& pass, std::vector<float> dz, bool params, float* dx) {
  const bool fused = torch_kernels_fuse_multiply_add();
  const int64_t n = pass.n;
  std::vector<float> dw, db, dh, dzt;
  for (size_t l = weights_.size(); l-- > 0;) {
    const int64_t out = weights_[l].size(0), in = weights_[l].size(1);
    const float* hl = pass.input(l);
    const bool fast = kernels::dense_affine_takes(in);
    if (params) {
      dw.resize(static_cast<size_t>(out * in));
      if (fast) {
        // fast_affine(dz.t().contiguous(), h[l]).
        dzt.resize(dz.size());
        for (int64_t r = 0; r < n; ++r) {
          for (int64_t c = 0; c < out; ++c) dzt[static_cast<size_t>(c * n + r)] = dz[static_cast<size_t>(r * out + c)];
        }
        kernels::dense_affine(dzt.data(), out, n, hl, nullptr, in, dw.data());
      } else {
        // dz.t().mm(h[l]): the row-major [out, in] result read as column-major [in, out] is
        // h (column-major [in, n]) times dz^T.
        kernels::sgemm('n', 't', in, out, n, hl, in, dz.data(), out, 0.0f, dw.data(), in);
      }
      add_to_grad(weights_[l], dw.data());
      if (kernels::column_sum_takes(n, out)) {
        db.resize(static_cast<size_t>(out));
        kernels::column_sum(dz.data(), n, out, db.data());
        add_to_grad(biases_[l], db.data());
      } else {
        const torch::Tensor sum = torch::from_blob(dz.data(), {n, out}).sum(0);
        add_to_grad(biases_[l], sum.data_ptr<float>());
      }
    }
    if (l == 0 && dx == nullptr) break;
    float* dst = dx;
    if (l > 0) {
      dh.resize(static_cast<size_t>(n * in));
      dst = dh.data();
    }
    // dz.mm(w): column-major [in, n] = w (col-major [in, out]) times dz (col-major [out, n]).
    if (!(fast && kernels::dense_affine(dz.data(), n, out, weights_[l].data_ptr<float>(), nullptr, in, dst))) {
      kernels::sgemm('n', 'n', in, n, out, weights_[l].data_ptr<float>(), in, dz.data(), out, 0.0f, dst, in);
    }
    if (l == 0) break;
    if (!pass.mask.empty()) {
      const std::vector<float>& m = pass.mask[l - 1];
      for (size_t i = 0; i < dh.size(); ++i) dh[i] = dh[i] * m[i];
    }
    dz.resize(dh.size());
    kernels::tanh_backward(dz.data(), dh.data(), pass.act[l - 1].data(), n * in, fused);
  }
}

torch::Tensor MlpImpl::run_host(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const {
  if (!host_training() || !x.device().is_cpu() || x.scalar_type() != torch::kFloat32 || x.numel() == 0 ||
      !host_readable(weights_, biases_)) {
    return {};
  }
  const int64_t in = options_.in(), width = options_.hidden();
  // The layouts run() gives one addmm per layer: x [N, in], or x [K, B, in] contiguous (linear
  // flattens it), or with per-particle masks [K, 1, hidden] an expanded x whose first layer
  // runs once on x[0]; masks of the activations' own shape multiply row by row.
  bool per_particle = false, shared = false;
  int64_t k = 1, rows = 0;
  torch::Tensor first;  // the rows layer 0 reads
  const bool flat = x.dim() == 2 || (x.dim() == 3 && x.is_contiguous());
  if (masks == nullptr) {
    if (!flat) return {};
    first = x.contiguous();
    rows = first.numel() / in;
  } else {
    const torch::Tensor& m0 = masks->front();
    if (x.dim() == 3 && m0.dim() == 3 && m0.size(0) == x.size(0) && m0.size(1) == 1 && m0.size(2) == width) {
      per_particle = true;
      k = x.size(0);
      rows = k * x.size(1);
      shared = k > 1 && x.stride(0) == 0;
      first = shared ? x[0] : x;
      if (!first.is_contiguous()) return {};
    } else {
      std::vector<int64_t> want(x.sizes().begin(), x.sizes().end());
      want.back() = width;
      if (!flat || m0.sizes() != at::IntArrayRef(want)) return {};
      first = x.contiguous();
      rows = first.numel() / in;
    }
    for (const torch::Tensor& m : *masks) {
      if (!host_readable(m) || m.sizes() != m0.sizes()) return {};
    }
  }
  const size_t hidden = weights_.size() - 1;
  std::vector<std::vector<float>> z(hidden), h(masks != nullptr ? hidden : 0);
  const float* input = first.data_ptr<float>();
  int64_t n = shared ? first.size(0) : rows;  // rows of the current layer's input
  for (size_t l = 0; l < hidden; ++l) {
    z[l].resize(static_cast<size_t>(n * width));
    host_addmm(input, n, weights_[l], biases_[l], z[l].data());
    kernels::fast_tanh(z[l].data(), z[l].data(), n * width);
    input = z[l].data();
    if (masks == nullptr) continue;
    const float* m = (*masks)[l].data_ptr<float>();
    std::vector<float>& hl = h[l];
    hl.resize(static_cast<size_t>(rows * width));
    if (per_particle) {
      // Row (p, b) is particle p's: mask p, and the shared layer's row b.
      const int64_t per = rows / k;
      for (int64_t r = 0; r < rows; ++r) {
        const float* src = z[l].data() + (n == rows ? r : r % per) * width;
        const float* mk = m + (r / per) * width;
        float* dst = hl.data() + r * width;
        for (int64_t j = 0; j < width; ++j) dst[j] = src[j] * mk[j];
      }
    } else {
      for (size_t i = 0; i < hl.size(); ++i) hl[i] = z[l][i] * m[i];
    }
    input = hl.data();
    n = rows;
  }
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = options_.out();
  torch::Tensor y = torch::empty(shape);
  host_addmm(input, n, weights_[hidden], biases_[hidden], y.data_ptr<float>());
  ++mlp_host_pass_counter();
  return y;
}

bool MlpImpl::host_backward_mse(const torch::Tensor& x, const torch::Tensor& target, const torch::Tensor& columns,
                                at::Generator& gen, double& loss) {
  if (!host_takes(x) || target.scalar_type() != torch::kFloat32 || !target.device().is_cpu()) return false;
  // host_takes has checked that x is contiguous.
  const torch::Tensor tc = target.contiguous();
  const torch::Tensor cc = columns.defined() ? columns.contiguous() : torch::Tensor();
  HostPass pass;
  pass.n = x.size(0);
  pass.x = x.data_ptr<float>();
  const int64_t n = pass.n, width = options_.hidden(), out = options_.out();
  // The same draws, in the same order, as forward_sampled.
  if (options_.dropout() > 0.0) {
    pass.mask.resize(weights_.size() - 1);
    for (std::vector<float>& m : pass.mask) {
      m.resize(static_cast<size_t>(n * width));
      fill_dropout_mask(m.data(), n * width, 1.0 - options_.dropout(), gen);
    }
  }
  host_forward(pass, /*dense_hidden=*/true);
  const float* t = tc.data_ptr<float>();
  std::vector<float> diff(static_cast<size_t>(cc.defined() ? n : n * out));
  if (cc.defined()) {
    const int64_t* col = cc.data_ptr<int64_t>();
    for (int64_t r = 0; r < n; ++r) diff[static_cast<size_t>(r)] = pass.out[static_cast<size_t>(r * out + col[r])] - t[r];
  } else {
    for (size_t i = 0; i < diff.size(); ++i) diff[i] = pass.out[i] - t[i];
  }
  // The loss's reduction stays torch's own (its summation order is not reproduced here).
  const std::vector<int64_t> shape = cc.defined() ? std::vector<int64_t>{n} : std::vector<int64_t>{n, out};
  loss = torch::from_blob(diff.data(), shape).square().mean().item<double>();
  // d loss / d output, 2 (y - t) / numel, the scalar rounded to float as torch's mul does.
  const auto scale = static_cast<float>(2.0 / static_cast<double>(diff.size()));
  std::vector<float> dz(static_cast<size_t>(n * out), 0.0f);
  if (cc.defined()) {
    const int64_t* col = cc.data_ptr<int64_t>();
    for (int64_t r = 0; r < n; ++r) dz[static_cast<size_t>(r * out + col[r])] = diff[static_cast<size_t>(r)] * scale;
  } else {
    for (size_t i = 0; i < dz.size(); ++i) dz[i] = diff[i] * scale;
  }
  host_backprop(pass, std::move(dz), /*params=*/true, nullptr);
  return true;
}

bool MlpImpl::host_backward_from(const torch::Tensor& x, const torch::Tensor& grad_out, bool params, bool input_grad,
                                 torch::Tensor& dx) {
  // A strided or non-float grad_out takes other branches and sums on the torch path: decline.
  if (!host_takes(x) || !host_readable(grad_out)) return false;
  HostPass pass;
  pass.n = x.size(0);
  pass.x = x.data_ptr<float>();
  host_forward(pass, /*dense_hidden=*/false);
  const float* gp = grad_out.data_ptr<float>();
  std::vector<float> dz(gp, gp + grad_out.numel());
  if (input_grad) dx = torch::empty({pass.n, options_.in()});
  host_backprop(pass, std::move(dz), params, input_grad ? dx.data_ptr<float>() : nullptr);
  if (!input_grad) dx = torch::Tensor();
  return true;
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
      m.layers.push_back(dropout_mask({particles, options_.hidden()}, keep, gen));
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

torch::Tensor MlpImpl::forward_weight_samples(const torch::Tensor& x, const DropoutMasks& masks) const {
  check_input(x, "forward_weight_samples");
  const auto n_layers = static_cast<size_t>(options_.hidden_layers());
  const int64_t h_width = options_.hidden();
  bool ok = x.dim() == 2 && masks.layers.size() == n_layers && masks.particles() >= 1;
  for (const torch::Tensor& m : masks.layers) ok = ok && m.dim() == 2 && m.size(0) == masks.particles() && m.size(1) == h_width;
  if (!ok) {
    std::ostringstream os;
    os << "Mlp::forward_weight_samples: input " << x.sizes() << " with " << masks.layers.size() << " mask layers";
    for (const torch::Tensor& m : masks.layers) os << " " << m.sizes();
    os << " is invalid; expected [B, " << options_.in() << "] and " << n_layers << " masks of [K, " << h_width << "]";
    throw std::invalid_argument(os.str());
  }
  const int64_t k = masks.particles(), b = x.size(0);
  const double p = options_.dropout();
  if (n_layers < 2 || p == 0.0 || h_width < kSparseDropoutMinWidth) {
    // run() computes the shared first layer once for the expanded view.
    std::vector<torch::Tensor> per_particle;
    for (const torch::Tensor& m : masks.layers) per_particle.push_back(m.unsqueeze(1));
    return run(x.unsqueeze(0).expand({k, b, x.size(1)}), &per_particle);
  }
  count_flops(k * b, torch::GradMode::is_enabled(), /*executed_too=*/false);
  const double scale = 1.0 / (1.0 - p);
  // First layer, shared by all samples; the 1/(1-p) of every kept unit is folded in here.
  const torch::Tensor& w1 = weights_[1];  // [H, H]
  bool autograd = torch::GradMode::is_enabled() && x.requires_grad();
  for (size_t i = 0; i < weights_.size() && !autograd; ++i) {
    autograd = torch::GradMode::is_enabled() && (weights_[i].requires_grad() || biases_[i].requires_grad());
  }
  // What this path multiplies: the first and hidden products once per row, the corrections of
  // `corrected` dropped columns per row (summed over samples), the later layers per sample; x3
  // only when a graph is recorded.
  const auto count_executed = [&](int64_t corrected) {
    int64_t macs = b * (weights_[0].size(0) * weights_[0].size(1) + weights_[1].size(0) * weights_[1].size(1)) +
                   b * corrected * weights_[1].size(0);
    for (size_t i = 2; i < weights_.size(); ++i) macs += k * b * weights_[i].size(0) * weights_[i].size(1);
    mlp_executed_flop_counter() += 2 * macs * (autograd ? 3 : 1);
  };
  torch::Tensor a0;  // [B, H]
  if (!autograd && host_takes(x)) {
    // The same three steps without dispatch: addmm as libtorch computes it, tanh, and the
    // scale rounded to float as mul_ rounds a double scalar for a float tensor.
    a0 = torch::empty({b, h_width});
    float* ap = a0.data_ptr<float>();
    host_addmm(x.data_ptr<float>(), b, weights_[0], biases_[0], ap);
    kernels::fast_tanh(ap, ap, b * h_width);
    const auto s = static_cast<float>(scale);
    for (int64_t i = 0; i < b * h_width; ++i) ap[i] = ap[i] * s;
    ++mlp_host_pass_counter();
  } else {
    a0 = activation(torch::nn::functional::linear(x, weights_[0], biases_[0]));
    // In place only without autograd: tanh's backward needs its output unchanged.
    a0 = autograd ? a0 * scale : a0.mul_(scale);
  }
  const torch::Tensor& m0 = masks.layers[0];
  if (n_layers == 2 && !autograd) {
    const torch::Tensor& w1t = transposed_hidden_weight();
    torch::Tensor base = fast_affine(a0, w1t, biases_[1]);      // [B, H]
    if (!base.defined()) base = torch::addmm(biases_[1], a0, w1.t());
    // The paper's depth without autograd: one fused kernel finishes every sample and row.
    const torch::Tensor m0c = m0.contiguous();
    const float* mp = m0c.data_ptr<float>();
    std::vector<int32_t> drop_idx;
    std::vector<int64_t> drop_off(static_cast<size_t>(k) + 1, 0);
    for (int64_t s = 0; s < k; ++s) {
      for (int64_t j = 0; j < h_width; ++j) {
        if (mp[s * h_width + j] == 0.0f) drop_idx.push_back(static_cast<int32_t>(j));
      }
      drop_off[static_cast<size_t>(s) + 1] = static_cast<int64_t>(drop_idx.size());
    }
    const torch::Tensor w2 = weights_[2].contiguous(), b2 = biases_[2].contiguous();
    const torch::Tensor m1 = masks.layers[1].contiguous();
    torch::Tensor out = torch::empty({k, b, w2.size(0)});
    count_executed(static_cast<int64_t>(drop_idx.size()));
    kernels::mc_dropout_head(base.data_ptr<float>(), a0.data_ptr<float>(), b, h_width, w1t.data_ptr<float>(),
                             drop_idx.data(), drop_off.data(), k, w2.data_ptr<float>(), m1.data_ptr<float>(),
                             b2.data_ptr<float>(), w2.size(0), out.data_ptr<float>());
    return out;
  }
  const torch::Tensor base = torch::addmm(biases_[1], a0, w1.t());  // [B, H]
  const torch::Tensor dropped = m0.eq(0);                                                                  // [K, H]
  const int64_t dmax = dropped.sum(1).max().item<int64_t>();
  count_executed(k * dmax);  // padded to the largest count
  torch::Tensor h;
  if (dmax == 0) {
    h = activation(base.clone()).unsqueeze(0).expand({k, b, h_width});
  } else {
    // Column indices of every sample's dropped units first (a stable sort puts the zeros of the
    // mask in front), padded to the largest count; padding columns get weight 0 below.
    const torch::Tensor order = std::get<1>(torch::sort(m0, /*stable=*/true, /*dim=*/1, /*descending=*/false)).narrow(1, 0, dmax);
    const torch::Tensor real_drop = dropped.gather(1, order).to(torch::kFloat32);  // [K, dmax]
    const torch::Tensor flat = order.reshape({-1});
    const torch::Tensor g = a0.index_select(1, flat).view({b, k, dmax}).permute({1, 0, 2});  // [K, B, dmax]
    const torch::Tensor wg = (w1.index_select(1, flat).view({h_width, k, dmax}) * real_drop.unsqueeze(0))
                                 .permute({1, 2, 0});  // [K, dmax, H]
    h = activation(torch::baddbmm(base.unsqueeze(0), g, wg, /*beta=*/1, /*alpha=*/-1));  // [K, B, H]
  }
  const size_t last = weights_.size() - 1;
  for (size_t i = 2; i < last + 1; ++i) {
    // The mask of hidden layer i-1 folded into the next weights: [K, out_i, H], one bmm.
    const torch::Tensor w = weights_[i].unsqueeze(0) * masks.layers[i - 1].unsqueeze(1);
    h = torch::baddbmm(biases_[i].view({1, 1, -1}), h, w.transpose(1, 2));
    if (i < last) h = activation(std::move(h));
  }
  return h;
}

const torch::Tensor& MlpImpl::transposed_hidden_weight() const {
  const torch::Tensor& w1 = weights_[1];
  // Adam updates the weight in place, which bumps its version counter.
  if (!w1t_.defined() || w1t_version_ != w1._version() || w1t_source_ != w1.data_ptr()) {
    torch::NoGradGuard no_grad;
    // Into the old buffer when nobody else holds it: one copy_ (libtorch's blocked transpose)
    // instead of clone's allocation and copy, after every Adam step of V.
    const bool reuse = w1t_.defined() && w1t_.use_count() == 1 && w1t_.storage().use_count() == 1 &&
                       w1t_.sizes() == w1.t().sizes() && w1t_.dtype() == w1.dtype();
    if (reuse) {
      w1t_.copy_(w1.t());
    } else {
      w1t_ = w1.t().contiguous();
    }
    w1t_version_ = w1._version();
    w1t_source_ = w1.data_ptr();
  }
  return w1t_;
}

torch::Tensor one_hot_actions(const torch::Tensor& actions, int64_t n) {
  if (actions.scalar_type() != torch::kLong) {
    std::ostringstream os;
    os << "one_hot_actions: dtype " << actions.dtype() << " is invalid; expected int64 indices";
    throw std::invalid_argument(os.str());
  }
  // One loop that checks and encodes (the rollout encodes every step; torch's min, max and
  // one_hot were five ops of dispatch for a few dozen indices).
  const torch::Tensor a = actions.contiguous();
  std::vector<int64_t> shape(a.sizes().begin(), a.sizes().end());
  shape.push_back(n);
  torch::Tensor out = torch::zeros(shape);
  const int64_t* ap = a.data_ptr<int64_t>();
  float* op = out.data_ptr<float>();
  for (int64_t i = 0; i < a.numel(); ++i) {
    if (ap[i] < 0 || ap[i] >= n) {
      throw std::invalid_argument("one_hot_actions: action index " + std::to_string(ap[i]) +
                                  " is invalid; expected a value in [0, " + std::to_string(n) + ")");
    }
    op[i * n + ap[i]] = 1.0f;
  }
  return out;
}

}  // namespace ar
