#include "envs/termination.h"

#include "envs/cartpole.h"
#include "envs/registry.h"

#include <torch/torch.h>

#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

void check_obs(const torch::Tensor& obs, int64_t dim, const char* who) {
  if (obs.dim() != 2 || (dim > 0 && obs.size(1) != dim) || !obs.is_floating_point()) {
    std::ostringstream os;
    os << who << ": observations of shape " << obs.sizes() << " and dtype " << obs.dtype()
       << " are invalid; expected a floating tensor [N, " << (dim > 0 ? std::to_string(dim) : "D")
       << "]";
    throw std::invalid_argument(os.str());
  }
}

}  // namespace

torch::Tensor cartpole_terminal(const torch::Tensor& obs) {
  check_obs(obs, 4, "cartpole_terminal");
  using C = CartPoleConstants;
  // Widen before comparing: a float32 comparison would round the thresholds to float. One loop
  // instead of ten tensor ops: the rollout calls this at every step.
  const torch::Tensor s = obs.to(torch::kDouble).contiguous();
  const int64_t n = s.size(0);
  torch::Tensor out = torch::empty({n}, torch::kBool);
  const double* p = s.data_ptr<double>();
  bool* o = out.data_ptr<bool>();
  for (int64_t i = 0; i < n; ++i) {
    const double x = p[4 * i], theta = p[4 * i + 2];
    o[i] = x < -C::kXThreshold || x > C::kXThreshold || theta < -C::kThetaThresholdRadians ||
           theta > C::kThetaThresholdRadians;
  }
  return out;
}

torch::Tensor acrobot_terminal(const torch::Tensor& obs) {
  check_obs(obs, 6, "acrobot_terminal");
  const torch::Tensor s = obs.to(torch::kDouble);
  const torch::Tensor c1 = s.select(1, 0), s1 = s.select(1, 1), c2 = s.select(1, 2), s2 = s.select(1, 3);
  return (-c1 - (c1 * c2 - s1 * s2)).gt(1.0);
}

torch::Tensor mountaincar_terminal(const torch::Tensor& obs) {
  check_obs(obs, 2, "mountaincar_terminal");
  const torch::Tensor s = obs.to(torch::kDouble);
  return s.select(1, 0).ge(0.5) & s.select(1, 1).ge(0.0);
}

TerminationFn termination_fn(const std::string& id) {
  const std::string c = canonical_env_id(id);
  if (c == "CartPole-v1" || c == "CartPole-v0") return cartpole_terminal;
  if (c == "Acrobot-v1") return acrobot_terminal;
  if (c == "MountainCar-v0") return mountaincar_terminal;
  if (c == "Pendulum-v1") return never_terminal;
  // Every id make_env knows must appear above; tests/envs/termination_test.cpp checks it.
  throw std::logic_error("termination_fn: env '" + c + "' has no termination function");
}

torch::Tensor never_terminal(const torch::Tensor& obs) {
  check_obs(obs, 0, "never_terminal");
  return torch::zeros({obs.size(0)}, torch::kBool);
}

}  // namespace ar
