#include "models/training.h"

#include "models/state.h"

#include "models/kernels/optim.h"

#include <ATen/Version.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

namespace ar {

namespace {
// "ar::ValueModelImpl" -> "ValueModel".
std::string readable_name(std::string n) {
  if (n.rfind("ar::", 0) == 0) n = n.substr(4);
  if (n.size() > 4 && n.compare(n.size() - 4, 4, "Impl") == 0) n.resize(n.size() - 4);
  return n;
}

std::string lr_text(double lr) {
  std::ostringstream os;
  os << lr;
  return os.str();
}

void check_weight(double weight) {
  if (!(weight > 0 && std::isfinite(weight))) {
    throw std::invalid_argument("optimize: weight = " + std::to_string(weight) + " is invalid; expected a finite value > 0");
  }
}

void check_loss(const Adam& optimizer, double loss) {
  if (std::isfinite(loss)) return;
  std::ostringstream os;
  os << optimizer.label() << " loss is " << loss << " at optimizer step " << optimizer.steps() + 1
     << "; the run diverged (try a smaller learning rate)";
  throw DivergenceError(optimizer.label() + " loss", os.str());
}
}  // namespace

Adam::Adam(torch::nn::Module& module, double lr, std::string label)
    : lr_(lr), label_(label.empty() ? readable_name(module.name()) : std::move(label)) {
  if (!(lr > 0.0) || !std::isfinite(lr)) {
    throw std::invalid_argument("Adam: lr = " + lr_text(lr) + " is invalid; expected a finite value > 0");
  }
  params_ = module.parameters();
  std::vector<torch::Tensor>& params = params_;
  int64_t total = 0;
  for (const torch::Tensor& p : params) total += p.numel();
  torch::NoGradGuard no_grad;
  flat_param_ = torch::empty({total});
  flat_grad_ = torch::zeros({total});
  exp_avg_ = torch::zeros({total});
  exp_avg_sq_ = torch::zeros({total});
  int64_t offset = 0;
  for (torch::Tensor& p : params) {
    if (p.scalar_type() != torch::kFloat32) {
      throw std::invalid_argument("Adam: a parameter of dtype " + std::string(p.dtype().name()) +
                                  " is invalid; expected float32");
    }
    const int64_t n = p.numel();
    torch::Tensor view = flat_param_.narrow(0, offset, n).view(p.sizes());
    view.copy_(p.detach());
    p.set_data(view);
    p.mutable_grad() = flat_grad_.narrow(0, offset, n).view(p.sizes());
    views_.push_back(view.data_ptr());
    offset += n;
  }
}

void Adam::zero_grad() { flat_grad_.zero_(); }

void Adam::scale_gradients(double factor) {
  torch::NoGradGuard no_grad;
  flat_grad_.mul_(factor);
}

void Adam::step() {
  for (size_t i = 0; i < params_.size(); ++i) {
    if (params_[i].data_ptr() != views_[i]) {
      throw std::logic_error("Adam (" + label_ + "): parameter " + std::to_string(i) + " of " +
                             std::to_string(params_.size()) + " no longer views the optimizer's flat buffer, so a "
                             "step would not reach it (was the module loaded with torch::load after the optimizer "
                             "was built?); expected ar::load_parameters, which copies in place, or a new optimizer");
    }
  }
  torch::NoGradGuard no_grad;
  const double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  ++step_;
  const double bias_correction1 = 1.0 - std::pow(beta1, static_cast<double>(step_));
  const double bias_correction2 = 1.0 - std::pow(beta2, static_cast<double>(step_));
  const double step_size = -lr_ / bias_correction1;
  const std::string& capability = torch_cpu_capability();
  if (capability == "unknown") {
    // torch::optim::Adam's arithmetic, op for op, on the flat vectors.
    exp_avg_.mul_(beta1).add_(flat_grad_, 1.0 - beta1);
    exp_avg_sq_.mul_(beta2).addcmul_(flat_grad_, flat_grad_, 1.0 - beta2);
    const torch::Tensor denom = (exp_avg_sq_.sqrt() / std::sqrt(bias_correction2)).add_(eps);
    flat_param_.addcdiv_(exp_avg_, denom, step_size);
  } else {
    // The same arithmetic in one pass, rounded as those ops round (kernels/optim.h).
    const kernels::AdamScalars sc{static_cast<float>(beta1), static_cast<float>(1.0 - beta1),
                                  static_cast<float>(beta2), static_cast<float>(1.0 - beta2),
                                  static_cast<float>(std::sqrt(bias_correction2)), static_cast<float>(eps),
                                  static_cast<float>(step_size)};
    kernels::adam_step(flat_param_.data_ptr<float>(), exp_avg_.data_ptr<float>(), exp_avg_sq_.data_ptr<float>(),
                       flat_grad_.data_ptr<float>(), flat_param_.numel(), sc, torch_kernels_fuse_multiply_add());
  }
  // The parameters are views made by set_data, whose version counters are their own: without
  // this, Mlp's cached transposed weight kept serving the weight of the first call.
  for (const torch::Tensor& p : params_) torch::autograd::impl::bump_version(p);
}

std::unique_ptr<Adam> make_adam(torch::nn::Module& module, double lr, std::string label) {
  if (!(lr > 0.0) || !std::isfinite(lr)) {
    throw std::invalid_argument("make_adam: lr = " + lr_text(lr) + " is invalid; expected a finite value > 0");
  }
  return std::make_unique<Adam>(module, lr, std::move(label));
}

double optimize(Adam& optimizer, const torch::Tensor& loss) {
  optimizer.zero_grad();
  loss.backward();
  const double value = loss.item<double>();
  check_loss(optimizer, value);
  optimizer.step();
  return value;
}

double optimize(Adam& optimizer, const torch::Tensor& loss, double weight) {
  check_weight(weight);
  if (weight == 1.0) return optimize(optimizer, loss);
  optimizer.zero_grad();
  (loss * weight).backward();
  const double value = loss.item<double>();
  check_loss(optimizer, value);
  optimizer.step();
  return value;
}

double optimize(Adam& optimizer, const std::function<double()>& add_gradients) {
  optimizer.zero_grad();
  const double loss = add_gradients();
  check_loss(optimizer, loss);
  optimizer.step();
  return loss;
}

double optimize(Adam& optimizer, const std::function<double()>& add_gradients, double weight) {
  check_weight(weight);
  if (weight == 1.0) return optimize(optimizer, add_gradients);
  optimizer.zero_grad();
  const double loss = add_gradients();
  check_loss(optimizer, loss);
  optimizer.scale_gradients(weight);
  optimizer.step();
  return loss;
}

void Adam::serialize(StateArchive& archive) {
  archive.value("steps", step_);
  archive.tensor("exp_avg", exp_avg_);
  archive.tensor("exp_avg_sq", exp_avg_sq_);
}

void save_parameters(const torch::nn::Module& module, const std::string& path) {
  torch::serialize::OutputArchive archive;
  for (const auto& p : module.named_parameters()) archive.write(p.key(), p.value());
  for (const auto& b : module.named_buffers()) archive.write(b.key(), b.value(), /*is_buffer=*/true);
  save_atomic(path, [&](const std::string& tmp) { archive.save_to(tmp); }, "save_parameters");
}

void load_parameters(torch::nn::Module& module, const std::string& path) {
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const std::exception& e) {
    throw std::runtime_error("load_parameters: cannot read '" + path + "': " + e.what());
  }
  // Everything is read and checked before anything is copied: a bad file changes nothing.
  std::vector<std::pair<torch::Tensor, torch::Tensor>> copies;
  const auto take = [&](const std::string& name, const torch::Tensor& into, bool is_buffer) {
    torch::Tensor t;
    if (!archive.try_read(name, t, is_buffer)) {
      throw std::runtime_error("load_parameters: '" + path + "' has no tensor '" + name + "'; expected the archive of "
                               "this module's architecture");
    }
    if (t.sizes() != into.sizes() || t.scalar_type() != into.scalar_type()) {
      std::ostringstream os;
      os << "load_parameters: '" << path << "' holds " << name << " as " << t.sizes() << " " << t.dtype() << "; expected "
         << into.sizes() << " " << into.dtype();
      throw std::runtime_error(os.str());
    }
    copies.emplace_back(into, t);
  };
  for (const auto& p : module.named_parameters()) take(p.key(), p.value(), false);
  for (const auto& b : module.named_buffers()) take(b.key(), b.value(), true);
  torch::NoGradGuard no_grad;
  // copy_ writes through the flat buffer and bumps the version counters (Mlp's weight caches).
  for (auto& [into, from] : copies) into.copy_(from);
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
  const bool by_kernel = torch_cpu_capability() != "unknown";
  for (size_t i = 0; i < tp.size(); ++i) {
    if (by_kernel && tp[i].is_contiguous() && sp[i].is_contiguous() && tp[i].scalar_type() == torch::kFloat32 &&
        sp[i].scalar_type() == torch::kFloat32) {
      // tp.mul_(1 - tau).add_(sp, tau) in one pass, rounded as those two ops round.
      kernels::soft_update(tp[i].data_ptr<float>(), sp[i].data_ptr<float>(), tp[i].numel(), static_cast<float>(1.0 - tau),
                           static_cast<float>(tau), torch_kernels_fuse_multiply_add());
      torch::autograd::impl::bump_version(tp[i]);
    } else {
      tp[i].mul_(1.0 - tau).add_(sp[i], tau);
    }
  }
}

const std::string& torch_cpu_capability() {
  // Read once: libtorch fixes its kernel level at its first vectorized op.
  static const std::string level = [] {
    const std::string config = at::show_config();
    const std::string key = "CPU capability usage: ";
    const size_t at = config.find(key);
    if (at == std::string::npos) return std::string("unknown");
    const std::string v = config.substr(at + key.size(), config.find('\n', at) - at - key.size());
    return v == "AVX512" || v == "AVX2" || v == "NO AVX" ? v : std::string("unknown");
  }();
  return level;
}

bool torch_kernels_fuse_multiply_add() {
  static const bool fused = torch_cpu_capability() == "AVX512" || torch_cpu_capability() == "AVX2";
  return fused;
}

}  // namespace ar
