#include "envs/tensor.h"

#include <torch/torch.h>

#include <sstream>
#include <stdexcept>

namespace ar {

torch::Tensor to_tensor(const Eigen::VectorXf& v) {
  torch::Tensor t = torch::empty({v.size()}, torch::kFloat32);
  std::copy(v.data(), v.data() + v.size(), t.data_ptr<float>());
  return t;
}

torch::Tensor to_tensor(const Eigen::VectorXd& v) { return to_tensor(Eigen::VectorXf(v.cast<float>())); }

Eigen::VectorXf to_eigen(const torch::Tensor& t) {
  if (t.dim() != 1) {
    std::ostringstream os;
    os << "to_eigen: tensor of shape " << t.sizes() << " is invalid; expected 1-D [D]";
    throw std::invalid_argument(os.str());
  }
  const torch::Tensor c = t.to(torch::kFloat32).contiguous();
  Eigen::VectorXf v(c.size(0));
  std::copy(c.data_ptr<float>(), c.data_ptr<float>() + c.size(0), v.data());
  return v;
}

}  // namespace ar
