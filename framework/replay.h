#pragma once
/// \file
/// Fixed-capacity ring buffer of real transitions, stored as preallocated CPU tensors.

#include <ATen/core/Generator.h>
#include <Eigen/Core>
#include <torch/types.h>

#include <cstdint>

namespace ar {

class StateArchive;

/// Options for ReplayBuffer.
/// Example: `ReplayBuffer replay(ReplayOptions(/*state_dim=*/4).capacity(100000));`
struct ReplayOptions {
  explicit ReplayOptions(int64_t state_dim) : state_dim_(state_dim) {}
  /// Observation width. Must be >= 1.
  int64_t state_dim_;
  /// Maximum number of transitions; the oldest is overwritten once full. Default: 200000.
  int64_t capacity_ = 200000;
  /// Continuous action width; 0 (the default) stores discrete actions as int64 indices.
  int64_t action_dim_ = 0;

  ReplayOptions& capacity(int64_t v) { capacity_ = v; return *this; }
  ReplayOptions& action_dim(int64_t v) { action_dim_ = v; return *this; }
  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// A minibatch of transitions; row i of every tensor belongs to the same transition.
struct TransitionBatch {
  torch::Tensor states;       ///< [N, D] float32
  torch::Tensor actions;      ///< [N] int64 (discrete) or [N, A] float32 (continuous)
  torch::Tensor rewards;      ///< [N] float32
  torch::Tensor next_states;  ///< [N, D] float32
  torch::Tensor terminated;   ///< [N] bool: s' is terminal, do not bootstrap
  torch::Tensor truncated;    ///< [N] bool: the time limit ended the episode at s'
  /// Weight of this batch's loss (1 for real batches; under `sim_update = weight` a simulated
  /// batch of m transitions gets m / N_rollout). Agents scale their loss's gradients by it.
  double weight = 1.0;
  int64_t size() const { return states.defined() ? states.size(0) : 0; }
};

/// Uniform-sampling ring buffer. Not thread-safe.
class ReplayBuffer {
 public:
  explicit ReplayBuffer(ReplayOptions options);

  /// Stores one discrete-action transition. s, s2: [D]. Throws on a wrong size, on a
  /// continuous-action buffer, or on a non-finite value.
  void add(const Eigen::VectorXf& s, int64_t action, double reward, const Eigen::VectorXf& s2,
           bool terminated, bool truncated);
  /// Stores one continuous-action transition; action [A].
  void add(const Eigen::VectorXf& s, const Eigen::VectorXf& action, double reward,
           const Eigen::VectorXf& s2, bool terminated, bool truncated);

  /// N transitions drawn uniformly with replacement from the stored ones, indices from `gen`.
  /// Throws std::logic_error when the buffer is empty and std::invalid_argument when n < 1.
  TransitionBatch sample(int64_t n, at::Generator& gen) const;
  /// N stored states [N, D] drawn uniformly with replacement (for normalizer statistics).
  torch::Tensor sample_states(int64_t n, at::Generator& gen) const;
  /// The transitions at the given slot indices [N] (int64, each in [0, size())).
  TransitionBatch gather(const torch::Tensor& indices) const;

  /// Per-dimension population variance of all stored states s, [D]. Throws when empty.
  torch::Tensor state_variance() const;

  int64_t size() const { return size_; }
  int64_t capacity() const { return options_.capacity_; }
  bool discrete_actions() const { return options_.action_dim_ == 0; }
  /// Transitions added since construction (> size() once the ring has wrapped).
  int64_t added() const { return added_; }
  /// Slot the next add() writes to.
  int64_t next_slot() const { return pos_; }
  /// Checkpoint state: the filled rows, the write position and the count of adds.
  void serialize(StateArchive& archive);
  /// The stored states, [size(), D] (a view, valid until the next add()).
  torch::Tensor states() const;

 private:
  void check_states(const Eigen::VectorXf& s, const Eigen::VectorXf& s2, double reward) const;
  void put_common(const Eigen::VectorXf& s, double reward, const Eigen::VectorXf& s2, bool terminated,
                  bool truncated);

  ReplayOptions options_;
  torch::Tensor s_, a_, r_, s2_, term_, trunc_;
  int64_t size_ = 0;
  int64_t pos_ = 0;
  int64_t added_ = 0;
};

/// The distance from each query state to the nearest of at most `max_reference` stored states
/// (the slots 0, c, 2c, ... with c = ceil(size / max_reference): all of them when size <=
/// max_reference), in units of the per-dimension population standard deviation of all stored
/// states (floored at 1e-6): min_j sqrt(sum_d ((q_d - s_jd) / sd_d)^2). queries [n, D] ->
/// [n] float64, computed in float64; draws nothing. Throws std::logic_error when the buffer is
/// empty, std::invalid_argument when queries are not [n, D] or max_reference < 1.
torch::Tensor nearest_replay_distance(const ReplayBuffer& replay, const torch::Tensor& queries, int64_t max_reference);

}  // namespace ar
