#pragma once
/// \file
/// A tanh MLP whose dropout is an explicit argument of the forward pass (MC dropout), never a
/// train()/eval() mode. Dropout sits after every hidden activation; the output layer is linear.

#include <ATen/core/Generator.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include <cstdint>
#include <vector>

namespace ar {

/// Options for Mlp.
/// Example:
///   Mlp net(MlpOptions(/*in=*/6, /*out=*/4).hidden(8).hidden_layers(2).dropout(0.05), gen);
struct MlpOptions {
  MlpOptions(int64_t in, int64_t out) : in_(in), out_(out) {}
  /// Input width. Must be >= 1.
  TORCH_ARG(int64_t, in);
  /// Output width. Must be >= 1.
  TORCH_ARG(int64_t, out);
  /// Width of every hidden layer. Default: 8 (the paper's f and r).
  TORCH_ARG(int64_t, hidden) = 8;
  /// Number of hidden layers. Default: 2 (the paper's "3-layer" networks: three linear layers).
  TORCH_ARG(int64_t, hidden_layers) = 2;
  /// Dropout probability after every hidden activation, in [0, 1). Default: 0.05.
  TORCH_ARG(double, dropout) = 0.05;

 public:
  /// Throws std::invalid_argument naming the field and its value when one is out of range.
  void validate() const;
};

/// Fixed dropout masks for K particles: one tensor [K, hidden] per hidden layer, already scaled
/// by 1 / (1 - p) (inverted dropout), so a kept unit is multiplied by exactly 1 / (1 - p) and a
/// dropped one by 0. With p = 0 every mask is all ones.
struct DropoutMasks {
  std::vector<torch::Tensor> layers;
  /// K, the number of particles the masks are for (0 when empty).
  int64_t particles() const { return layers.empty() ? 0 : layers.front().size(0); }
};

/// Mean and (unbiased, K - 1) variance over K Monte Carlo samples.
struct MeanVar {
  torch::Tensor mean;
  torch::Tensor var;
};

/// Reduces samples [K, ...] over dim 0 to their mean and unbiased variance [...].
/// Throws std::invalid_argument when K < 2 (a variance needs two samples).
MeanVar mean_var_over_samples(const torch::Tensor& samples);

/// tanh MLP with MC dropout. Parameters are initialised like torch::nn::Linear's default
/// (uniform in +-1/sqrt(fan_in) for weights and biases) but from the generator passed in, so no
/// global torch generator is ever read.
class MlpImpl : public torch::nn::Module {
 public:
  /// Builds the layers and initialises them from `init_gen`. Throws on invalid options.
  MlpImpl(MlpOptions options, at::Generator& init_gen);

  // Without autograd, nets narrower than kSparseDropoutMinWidth run every pass below in one
  // torch-free call (kernels/small_mlp.h); the arithmetic is the same up to float rounding.

  /// Deterministic pass, no dropout (the network's weights as trained): x [..., in] -> [..., out].
  torch::Tensor forward(const torch::Tensor& x) const;
  /// MC-dropout pass with fresh masks for every row: x [..., in] -> [..., out]. Training uses
  /// this too (dropout on, as the paper trains). With p = 0 it equals forward(x) exactly.
  torch::Tensor forward_sampled(const torch::Tensor& x, at::Generator& gen) const;
  /// MC-dropout pass with fixed per-particle masks: x [K, B, in] -> [K, B, out]; row (k, b) uses
  /// mask k. One batched op per layer, no loop over K. Throws when K or widths do not match.
  torch::Tensor forward_masked(const torch::Tensor& x, const DropoutMasks& masks) const;
  /// K weight samples of the network applied to one batch: x [B, in] -> [K, B, out]; sample k
  /// uses mask k for every row (the weight-sampling form of MC dropout, paper section 2.2).
  /// Equals forward_masked(x expanded to [K, B, in], masks) up to float rounding, but computes
  /// less: the first layer once for all samples, and the first hidden-to-hidden product once
  /// plus, per sample, a correction over the units its mask drops (about p x hidden of them):
  ///   W (m_k * h) = (1/(1-p)) (W h - W[:, D_k] h[D_k]),  D_k = units dropped by mask k,
  /// so its multiply-adds fall from K x hidden^2 to (1 + K p) x hidden^2 per row. Nets narrower
  /// than kSparseDropoutMinWidth take the dense path (the correction's bookkeeping costs more
  /// than it saves there). With two hidden layers and no autograd the per-sample part runs in one
  /// fused kernel (kernels/mc_head.h); otherwise in torch ops, which autograd can follow.
  /// Throws when shapes or K do not match.
  torch::Tensor forward_weight_samples(const torch::Tensor& x, const DropoutMasks& masks) const;
  /// Narrowest hidden layer for which forward_weight_samples uses the dropped-unit correction.
  static constexpr int64_t kSparseDropoutMinWidth = 64;
  /// Training pass without autograd: forward_sampled(x) with fresh masks (the same draws from
  /// `gen`), the mean-squared-error loss against `target`, and its gradient computed by hand and
  /// added to every parameter's grad (defined if it was not), exactly what
  /// mse_loss(forward_sampled(x, gen), target).backward() does, in about half the tensor ops
  /// and without the autograd engine. x [N, in], target [N, out] -> the loss.
  double mse_backward(const torch::Tensor& x, const torch::Tensor& target, at::Generator& gen);
  /// The same for the one output column of each row that `columns` selects (a Q-learning loss):
  /// exactly what mse_loss(forward_sampled(x, gen).gather(1, columns.unsqueeze(1)).squeeze(1),
  /// target).backward() does, with the same draws. x [N, in], columns [N] int64 in [0, out),
  /// target [N] -> the loss. Throws std::invalid_argument on other shapes or a column outside.
  double selected_mse_backward(const torch::Tensor& x, const torch::Tensor& columns, const torch::Tensor& target,
                               at::Generator& gen);
  /// Backward through the deterministic pass forward(x) from an output gradient, without
  /// autograd: grad_out [N, out] is dL/dy. With `params` every parameter's gradient is added to
  /// its grad (defined if it was not), as forward(x).backward(grad_out) would; with `input_grad`
  /// it returns dL/dx [N, in] (else an undefined tensor). x [N, in]. Equals autograd's to float
  /// rounding (test Mlp.BackwardFromEqualsAutograd). Throws std::invalid_argument on other shapes.
  torch::Tensor backward_from(const torch::Tensor& x, const torch::Tensor& grad_out, bool params, bool input_grad);
  /// Whether the three training passes above, and the passes without autograd that the
  /// small-MLP kernel does not take (nets at least kSparseDropoutMinWidth wide, and layouts it
  /// declines), run as host loops and direct calls of the BLAS sgemm_ that libtorch links (the
  /// default; kernels/blas.h) or as torch ops. Both give the same bits with one intra-op thread,
  /// this project's setting (tests Mlp.HostTrainingPassEqualsTorchOps,
  /// Mlp.HostForwardPassEqualsTorchOps); the host path skips ~50 dispatched ops per training
  /// pass. Strided inputs take the torch ops. Process-wide; for those tests and for benchmarks.
  static void set_host_training(bool on);
  /// Whether the host path is on, the process has a BLAS sgemm_ and that sgemm_ reproduced
  /// libtorch's addmm on a check product (run once).
  static bool host_training();
  /// Samples masks for K particles from `gen` (see DropoutMasks).
  DropoutMasks sample_masks(int64_t particles, at::Generator& gen) const;

  /// Re-initialises every parameter from `gen` (the constructor calls this).
  void reset_parameters(at::Generator& gen);

  const MlpOptions& options() const { return options_; }
  /// Weight of linear layer i, [out_i, in_i]; layer 0 reads the input.
  const torch::Tensor& weight(size_t i) const { return weights_.at(i); }
  /// Bias of linear layer i, [out_i].
  const torch::Tensor& bias(size_t i) const { return biases_.at(i); }
  size_t num_linear_layers() const { return weights_.size(); }

 private:
  void check_input(const torch::Tensor& x, const char* who) const;
  // Adds the nominal matmul FLOPs of `rows` input rows to mlp_flop_counter() (x3 with backward)
  // and, unless `executed_too` is false, the same to mlp_executed_flop_counter().
  void count_flops(int64_t rows, bool with_backward, bool executed_too = true) const;
  torch::Tensor run(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const;
  // run() through kernels::small_mlp_forward (no autograd); undefined for a layout it does not take.
  torch::Tensor run_small(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const;
  // run() as host loops and BLAS calls (no autograd), bit for bit its torch ops; undefined for a
  // layout it does not take.
  torch::Tensor run_host(const torch::Tensor& x, const std::vector<torch::Tensor>* masks) const;
  // The backward loop shared by the hand-written passes: from dz = dL/d(output) down through
  // the layers whose inputs are h (h[l + 1] = act[l] * mask[l]); returns dL/dx when input_grad.
  torch::Tensor backprop(const std::vector<torch::Tensor>& h, const std::vector<torch::Tensor>& act,
                         const std::vector<torch::Tensor>& masks, torch::Tensor dz, bool params, bool input_grad);
  // mse_backward's body: `columns` undefined for every output, else the selected one per row.
  double backward_mse(const torch::Tensor& x, const torch::Tensor& target, const torch::Tensor& columns, at::Generator& gen);

  // The host path of the training passes (mlp.cpp): false when it does not take the inputs,
  // and the caller runs the torch ops.
  struct HostPass;
  bool host_takes(const torch::Tensor& x) const;
  void host_forward(HostPass& pass, bool dense_hidden) const;
  void host_backprop(const HostPass& pass, std::vector<float> dz, bool params, float* dx);
  bool host_backward_mse(const torch::Tensor& x, const torch::Tensor& target, const torch::Tensor& columns,
                         at::Generator& gen, double& loss);
  bool host_backward_from(const torch::Tensor& x, const torch::Tensor& grad_out, bool params, bool input_grad,
                          torch::Tensor& dx);

  // weight(1) transposed for the MC-dropout kernel, recomputed when the weight changes. Not
  // safe for concurrent forward passes on one Mlp (neither is anything else in a torch Module).
  const torch::Tensor& transposed_hidden_weight() const;

  MlpOptions options_;
  std::vector<torch::Tensor> weights_;
  std::vector<torch::Tensor> biases_;
  mutable torch::Tensor w1t_;
  mutable int64_t w1t_version_ = -1;
  mutable const void* w1t_source_ = nullptr;
};
TORCH_MODULE(Mlp);

/// The hidden activation of every Mlp: tanh of float32 x through kernels::fast_tanh (at most
/// 4 ulp from the exact tanh; 6 on CPUs without AVX2+FMA), differentiable (torch's tanh
/// backward). Without autograd a contiguous x that nobody else holds is overwritten in place.
/// Other dtypes use torch::tanh.
torch::Tensor activation(torch::Tensor x);

/// Passes the host path (MlpImpl::set_host_training) ran on the calling thread since it started
/// (or since the caller last reset it): lets a test see that the path it compares was taken.
int64_t& mlp_host_pass_counter();

/// An inverted-dropout mask of `shape`: each entry independently 1 / keep with probability keep
/// (to within 2^-32), else 0, drawn from `gen` (a CPU generator). keep in (0, 1].
torch::Tensor dropout_mask(at::IntArrayRef shape, double keep, at::Generator& gen);

/// Matmul FLOPs of every Mlp pass made on the calling thread since it started (or since the
/// caller last reset it): 2 x multiply-adds of the whole network per input row, x3 when autograd
/// records the pass (forward + backward), the PyTorch peer's convention. The count is nominal:
/// a pass that computes less than row-by-row evaluation would (a first layer shared by K
/// particles) still counts the full work, so the figure measures the algorithm, not the
/// implementation. Instrumentation only; nothing reads it inside the library.
int64_t& mlp_flop_counter();

/// The matmul FLOPs the calling thread's Mlp passes actually multiplied, same convention (2 x
/// multiply-adds, x3 when a graph is recorded). It differs from mlp_flop_counter() in two
/// places: forward_weight_samples' dropped-unit path counts its shared first and hidden products
/// once per row, its per-sample corrections (the dropped units' columns) and its per-sample
/// later layers; and K particles that share one input (an expanded [K, B, in] view with masks)
/// count their first layer once. The rate of this count, not the nominal one, is what compares
/// with a GEMM ceiling. Instrumentation only.
int64_t& mlp_executed_flop_counter();

/// One-hot encodes discrete actions [...] (int64) into [..., n] float32.
/// Throws std::invalid_argument when an index is outside [0, n).
torch::Tensor one_hot_actions(const torch::Tensor& actions, int64_t n);

}  // namespace ar
