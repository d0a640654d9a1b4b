#pragma once
/// \file
/// Per-feature affine normalization (x - mean) / std, fitted from data and saved with the module.

#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

namespace ar {

/// Holds mean [D] and std [D] as module buffers. Starts as the identity (mean 0, std 1). Without
/// autograd, float32 inputs take host loops (kernels/elementwise.h) that round exactly as the
/// torch ops they replace.
class NormalizerImpl : public torch::nn::Module {
 public:
  explicit NormalizerImpl(int64_t dim);

  /// Fits mean and population std per feature from data [N, D]. Features whose std is below
  /// 1e-6 (a constant column, such as an action never taken yet) get std 1 so that they pass
  /// through centred instead of blowing up. Throws on a wrong shape or N < 1.
  void fit(const torch::Tensor& data);
  /// (x - mean) / std, x [..., D] -> [..., D].
  torch::Tensor normalize(const torch::Tensor& x) const;
  /// (concat(a, b) - mean) / std with a [..., Da], b [..., D - Da] of the same leading dims ->
  /// [..., D]: normalize(torch::cat({a, b}, -1)) in one pass when autograd does not follow.
  torch::Tensor normalize_concat(const torch::Tensor& a, const torch::Tensor& b) const;
  /// x * std + mean, x [..., D] -> [..., D].
  torch::Tensor denormalize(const torch::Tensor& x) const;
  /// base + denormalize(x), base and x [..., D] of one shape -> [..., D], in one pass when
  /// autograd does not follow.
  torch::Tensor add_denormalized(const torch::Tensor& base, const torch::Tensor& x) const;

  int64_t dim() const { return mean_.size(0); }
  const torch::Tensor& mean() const { return mean_; }
  const torch::Tensor& std() const { return std_; }

 private:
  torch::Tensor mean_, std_;
};
TORCH_MODULE(Normalizer);

}  // namespace ar
