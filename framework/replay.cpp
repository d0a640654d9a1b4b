#include "framework/replay.h"

#include "models/state.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace ar {

void ReplayOptions::validate() const {
  auto fail = [](const char* field, int64_t v, const char* expected) {
    throw std::invalid_argument(std::string("ReplayOptions: ") + field + " = " + std::to_string(v) +
                                " is invalid; expected " + expected);
  };
  if (state_dim_ < 1) fail("state_dim", state_dim_, ">= 1");
  if (capacity_ < 1) fail("capacity", capacity_, ">= 1");
  if (action_dim_ < 0) fail("action_dim", action_dim_, ">= 0 (0 = discrete actions)");
}

ReplayBuffer::ReplayBuffer(ReplayOptions options) : options_((options.validate(), options)) {
  const int64_t c = options_.capacity_, d = options_.state_dim_;
  s_ = torch::zeros({c, d});
  s2_ = torch::zeros({c, d});
  r_ = torch::zeros({c});
  term_ = torch::zeros({c}, torch::kBool);
  trunc_ = torch::zeros({c}, torch::kBool);
  a_ = discrete_actions() ? torch::zeros({c}, torch::kLong) : torch::zeros({c, options_.action_dim_});
}

void ReplayBuffer::check_states(const Eigen::VectorXf& s, const Eigen::VectorXf& s2, double reward) const {
  if (s.size() != options_.state_dim_ || s2.size() != options_.state_dim_) {
    throw std::invalid_argument("ReplayBuffer::add: states of sizes " + std::to_string(s.size()) + " and " +
                                std::to_string(s2.size()) + " are invalid; expected " +
                                std::to_string(options_.state_dim_));
  }
  if (!s.allFinite() || !s2.allFinite() || !std::isfinite(reward)) {
    throw std::invalid_argument("ReplayBuffer::add: a state or the reward is not finite");
  }
}

void ReplayBuffer::put_common(const Eigen::VectorXf& s, double reward, const Eigen::VectorXf& s2,
                              bool terminated, bool truncated) {
  const int64_t d = options_.state_dim_;
  std::copy(s.data(), s.data() + d, s_.data_ptr<float>() + pos_ * d);
  std::copy(s2.data(), s2.data() + d, s2_.data_ptr<float>() + pos_ * d);
  r_.data_ptr<float>()[pos_] = static_cast<float>(reward);
  term_.data_ptr<bool>()[pos_] = terminated;
  trunc_.data_ptr<bool>()[pos_] = truncated;
  pos_ = (pos_ + 1) % options_.capacity_;
  size_ = std::min(size_ + 1, options_.capacity_);
  ++added_;
}

void ReplayBuffer::add(const Eigen::VectorXf& s, int64_t action, double reward, const Eigen::VectorXf& s2,
                       bool terminated, bool truncated) {
  if (!discrete_actions()) {
    throw std::invalid_argument("ReplayBuffer::add: discrete action " + std::to_string(action) +
                                " given to a buffer of continuous actions of width " +
                                std::to_string(options_.action_dim_));
  }
  check_states(s, s2, reward);
  a_.data_ptr<int64_t>()[pos_] = action;
  put_common(s, reward, s2, terminated, truncated);
}

void ReplayBuffer::add(const Eigen::VectorXf& s, const Eigen::VectorXf& action, double reward,
                       const Eigen::VectorXf& s2, bool terminated, bool truncated) {
  if (discrete_actions() || action.size() != options_.action_dim_ || !action.allFinite()) {
    throw std::invalid_argument("ReplayBuffer::add: continuous action of size " + std::to_string(action.size()) +
                                " is invalid; expected " +
                                (discrete_actions() ? std::string("a discrete index")
                                                    : std::to_string(options_.action_dim_) + " finite values"));
  }
  check_states(s, s2, reward);
  std::copy(action.data(), action.data() + action.size(), a_.data_ptr<float>() + pos_ * options_.action_dim_);
  put_common(s, reward, s2, terminated, truncated);
}

TransitionBatch ReplayBuffer::gather(const torch::Tensor& idx) const {
  return TransitionBatch{s_.index_select(0, idx),  a_.index_select(0, idx),    r_.index_select(0, idx),
                         s2_.index_select(0, idx), term_.index_select(0, idx), trunc_.index_select(0, idx), 1.0};
}

TransitionBatch ReplayBuffer::sample(int64_t n, at::Generator& gen) const {
  if (size_ == 0) throw std::logic_error("ReplayBuffer::sample: the buffer is empty");
  if (n < 1) throw std::invalid_argument("ReplayBuffer::sample: n = " + std::to_string(n) + " is invalid; expected >= 1");
  return gather(torch::randint(0, size_, {n}, gen, torch::kLong));
}

torch::Tensor ReplayBuffer::sample_states(int64_t n, at::Generator& gen) const {
  if (size_ == 0) throw std::logic_error("ReplayBuffer::sample_states: the buffer is empty");
  if (n < 1) throw std::invalid_argument("ReplayBuffer::sample_states: n = " + std::to_string(n) + " is invalid; expected >= 1");
  return s_.index_select(0, torch::randint(0, size_, {n}, gen, torch::kLong));
}

torch::Tensor ReplayBuffer::states() const { return s_.narrow(0, 0, size_); }

torch::Tensor ReplayBuffer::state_variance() const {
  if (size_ == 0) throw std::logic_error("ReplayBuffer::state_variance: the buffer is empty");
  return torch::var(states(), /*dim=*/0, /*unbiased=*/false);
}

torch::Tensor nearest_replay_distance(const ReplayBuffer& replay, const torch::Tensor& queries, int64_t max_reference) {
  if (replay.size() == 0) throw std::logic_error("nearest_replay_distance: the buffer is empty");
  const torch::Tensor all = replay.states();
  const int64_t d = all.size(1);
  if (queries.dim() != 2 || queries.size(1) != d) {
    std::ostringstream os;
    os << "nearest_replay_distance: queries " << queries.sizes() << " are invalid; expected [n, " << d << "]";
    throw std::invalid_argument(os.str());
  }
  if (max_reference < 1) {
    throw std::invalid_argument("nearest_replay_distance: max_reference = " + std::to_string(max_reference) +
                                " is invalid; expected >= 1");
  }
  const int64_t size = replay.size(), stride = (size + max_reference - 1) / max_reference;
  const torch::Tensor ref = all.slice(0, 0, size, stride).to(torch::kDouble).contiguous();  // [m, D]
  const torch::Tensor inv_sd = torch::var(all.to(torch::kDouble), 0, /*unbiased=*/false).sqrt().clamp_min(1e-6).reciprocal();
  const torch::Tensor q = queries.to(torch::kDouble).contiguous();
  const int64_t m = ref.size(0), n = q.size(0);
  const double* r = ref.data_ptr<double>();
  const double* w = inv_sd.data_ptr<double>();
  const double* x = q.data_ptr<double>();
  torch::Tensor out = torch::empty({n}, torch::kDouble);
  double* o = out.data_ptr<double>();
  for (int64_t i = 0; i < n; ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (int64_t j = 0; j < m; ++j) {
      double s = 0;
      for (int64_t k = 0; k < d; ++k) {
        const double z = (x[i * d + k] - r[j * d + k]) * w[k];
        s += z * z;
      }
      best = std::min(best, s);
    }
    o[i] = std::sqrt(best);
  }
  return out;
}

void ReplayBuffer::serialize(StateArchive& archive) {
  archive.expect("capacity", std::to_string(options_.capacity_));
  int64_t rows = size_;
  // Every column is visited with the same row count; the last one sets size_ when loading.
  archive.rows("s", s_, rows);
  archive.rows("a", a_, rows);
  archive.rows("r", r_, rows);
  archive.rows("s2", s2_, rows);
  archive.rows("terminated", term_, rows);
  archive.rows("truncated", trunc_, rows);
  archive.value("pos", pos_);
  archive.value("added", added_);
  if (archive.loading()) size_ = rows;
}

}  // namespace ar
