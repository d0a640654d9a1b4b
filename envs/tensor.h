#pragma once
/// \file
/// Conversions between the envs' Eigen vectors and torch tensors (CPU, float32).

#include <Eigen/Core>
#include <torch/types.h>

namespace ar {

/// Copies an observation [D] into a new float32 tensor [D].
torch::Tensor to_tensor(const Eigen::VectorXf& v);
/// Copies a double vector [D] into a new float32 tensor [D].
torch::Tensor to_tensor(const Eigen::VectorXd& v);
/// Copies a 1-D tensor [D] (any dtype) into a float vector. Throws on a tensor that is not 1-D.
Eigen::VectorXf to_eigen(const torch::Tensor& t);

}  // namespace ar
