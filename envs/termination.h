#pragma once
/// \file
/// Batched termination functions for imagined rollouts: pure functions of a tensor of
/// observations, one per environment (as mbrl-lib keeps them), plus a lookup by env id.

#include <torch/types.h>

#include <functional>
#include <string>

namespace ar {

/// A batched termination test: observations [N, obs_dim] (any floating dtype) -> [N] bool.
using TerminationFn = std::function<torch::Tensor(const torch::Tensor&)>;

/// CartPole's test on observations [N, 4] -> [N] bool. Compares in double, so for float32 input
/// it equals `cartpole_terminated` applied to the float values widened to double.
/// Throws std::invalid_argument when the shape is not [N, 4].
torch::Tensor cartpole_terminal(const torch::Tensor& obs);

/// Acrobot's test on observations (cos t1, sin t1, cos t2, sin t2, dt1, dt2) [N, 6] -> [N] bool:
/// -cos(t1) - cos(t1 + t2) > 1 with cos(t1 + t2) = cos t1 cos t2 - sin t1 sin t2, in double.
/// Agrees with `acrobot_terminated` except within ~1e-6 of the boundary (float32 inputs).
torch::Tensor acrobot_terminal(const torch::Tensor& obs);

/// MountainCar's test on observations (position, velocity) [N, 2] -> [N] bool, in double:
/// position >= 0.5 and velocity >= 0.
torch::Tensor mountaincar_terminal(const torch::Tensor& obs);

/// The batched termination function of the env `id` (any name make_env accepts). Throws
/// std::invalid_argument on an unknown id.
TerminationFn termination_fn(const std::string& id);

/// A test that never terminates: [N, D] -> [N] false (for envs without terminal states).
torch::Tensor never_terminal(const torch::Tensor& obs);

}  // namespace ar
