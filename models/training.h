#pragma once
/// \file
/// Small training helpers shared by agents.

#include <torch/nn/module.h>
#include <torch/types.h>

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace ar {

class StateArchive;

/// A learning quantity became non-finite (a loss, a value, a prediction): the run diverged.
/// `quantity` names it ("V loss", "Q values"); the message adds its value and, once the
/// training loop has seen it, the episode and env step.
class DivergenceError : public std::runtime_error {
 public:
  DivergenceError(std::string quantity, const std::string& message)
      : std::runtime_error(message), quantity_(std::move(quantity)) {}
  const std::string& quantity() const { return quantity_; }

 private:
  std::string quantity_;
};

/// Adam (Kingma & Ba 2015) with torch::optim::Adam's defaults and arithmetic (betas 0.9 and
/// 0.999, eps 1e-8, no weight decay, no amsgrad) over every parameter of one module, stepped as
/// one flat vector. The constructor moves the parameters and their gradients into two
/// contiguous buffers (each parameter becomes a view of its slice, values unchanged), so a step
/// is one pass over them whatever the number of parameter tensors (kernels::adam_step, bit for
/// bit the result of torch's ops); torch's Adam spends about ten small ops per tensor, which
/// dominated the step of the 8-wide f and r. Gradients accumulate
/// into the flat buffer because they are kept defined: zero_grad() zeroes them instead of
/// resetting them. A step writes through the flat buffer, which does not reach the parameters'
/// own version counters (set_data keeps them separate), so step() bumps each one as an in-place
/// update of the parameter would: caches keyed on the version (Mlp's transposed weight) and
/// autograd's check for tensors modified in place see the change. One difference from torch's
/// Adam: a parameter that received no gradient is stepped with a zero gradient rather than
/// skipped. Not copyable (the module's parameters point into its buffers).
class Adam {
 public:
  /// lr finite and > 0, else std::invalid_argument. `label` names the network in divergence
  /// errors ("V", "Q", "critic"); empty: the module's type name.
  Adam(torch::nn::Module& module, double lr, std::string label = "");
  Adam(const Adam&) = delete;
  Adam& operator=(const Adam&) = delete;

  /// Zeroes every gradient (in place; they stay views of the flat buffer).
  void zero_grad();
  /// One Adam step from the current gradients. Throws std::logic_error when a parameter no
  /// longer views the flat buffer (its storage was replaced, e.g. by torch::load into the
  /// module after this optimizer was built: the step would change nothing the module uses).
  /// Load with load_parameters instead, which copies in place.
  void step();
  /// Multiplies every gradient by `factor` (a loss weight applied after the backward pass).
  void scale_gradients(double factor);

  double lr() const { return lr_; }
  const std::string& label() const { return label_; }
  int64_t steps() const { return step_; }
  /// Checkpoint state: the step count and both moment vectors (the parameters belong to the
  /// module: StateArchive::module). Loading copies in place, so the module stays connected.
  void serialize(StateArchive& archive);
  /// The flat parameter vector [P] that every parameter is a view of.
  const torch::Tensor& flat_parameters() const { return flat_param_; }

 private:
  double lr_;
  std::string label_;
  int64_t step_ = 0;
  std::vector<torch::Tensor> params_;
  std::vector<const void*> views_;  // where each parameter's data must stay: inside flat_param_
  torch::Tensor flat_param_, flat_grad_, exp_avg_, exp_avg_sq_;
};

/// Adam over all parameters of `module` with learning rate `lr` (finite, > 0, else
/// std::invalid_argument); `label` as in Adam's constructor.
std::unique_ptr<Adam> make_adam(torch::nn::Module& module, double lr, std::string label = "");

/// zero_grad, backward on `loss` (a scalar), one optimizer step. Returns the loss value. A
/// non-finite loss throws DivergenceError ("<label> loss") before the step, so the parameters
/// stay as they were.
double optimize(Adam& optimizer, const torch::Tensor& loss);
/// The same with the loss weighted by `weight` (> 0, finite, else std::invalid_argument): the
/// step follows d (weight x loss) / d parameter. Returns the unweighted loss. weight == 1 is the
/// plain overload exactly.
double optimize(Adam& optimizer, const torch::Tensor& loss, double weight);
/// zero_grad, `add_gradients()` (a hand-written backward such as ValueModel::loss_backward, which
/// adds d loss / d parameter to the grads and returns the loss), one optimizer step. Returns the
/// loss; a non-finite one throws DivergenceError before the step.
double optimize(Adam& optimizer, const std::function<double()>& add_gradients);
/// The same with the loss weighted by `weight` (> 0, finite): the gradients are scaled by it
/// before the step, as if the loss had been multiplied by it. Returns the unweighted loss.
double optimize(Adam& optimizer, const std::function<double()>& add_gradients, double weight);

/// Writes every parameter and buffer of `module` (torch's archive format, keyed by name) to
/// `path` atomically (save_atomic in models/state.h: a fsynced temporary renamed over it). Throws std::runtime_error naming the
/// path on an I/O error.
void save_parameters(const torch::nn::Module& module, const std::string& path);
/// Reads what save_parameters wrote into `module`, copying into the existing tensors, so an
/// Adam built on the module stays connected (torch::load would replace the storage; see
/// Adam::step). Throws std::runtime_error naming the path and the first name whose shape
/// differs or is missing; on error the module is unchanged.
void load_parameters(torch::nn::Module& module, const std::string& path);

/// target <- source for every parameter and buffer (same architecture, else std::invalid_argument).
void hard_update(torch::nn::Module& target, const torch::nn::Module& source);
/// target <- (1 - tau) target + tau source for every parameter; tau in (0, 1]. Bit for bit
/// target.mul_(1 - tau).add_(source, tau), in one pass per parameter (kernels/optim.h).
void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau);

/// libtorch's CPU kernel level as at::show_config() names it: "AVX512", "AVX2" or "NO AVX"
/// ("unknown" if it names another). Read at the first call; libtorch fixes the level at its first
/// vectorized op (ATEN_CPU_CAPABILITY, which kernels::configure_isa may lower).
const std::string& torch_cpu_capability();
/// True when libtorch's element-wise kernels compute a + s * b as one multiply-add (its AVX2 and
/// AVX-512 kernels), false for its default ones: how the optimizer kernels must round to give
/// libtorch's results (kernels/optim.h).
bool torch_kernels_fuse_multiply_add();

}  // namespace ar
