#pragma once
/// \file
/// Small pieces the agents share: config checks that name the field, the observation as a
/// tensor, the rollout summary for UpdateInfo, picking N_rollout simulated transitions.

#include "framework/agent.h"
#include "framework/replay.h"
#include "framework/rollout.h"

#include <ATen/core/Generator.h>
#include <Eigen/Core>
#include <torch/types.h>

#include <functional>
#include <string>

namespace ar {

/// Chained range checks that throw std::invalid_argument "<owner>: <field> = <value> is
/// invalid; expected ...".
class ConfigChecker {
 public:
  explicit ConfigChecker(std::string owner) : owner_(std::move(owner)) {}
  ConfigChecker& positive(const char* field, int64_t v);                ///< v >= 1
  ConfigChecker& non_negative(const char* field, int64_t v);            ///< v >= 0
  ConfigChecker& positive_real(const char* field, double v);            ///< v > 0
  ConfigChecker& probability(const char* field, double v);              ///< v in [0, 1)
  ConfigChecker& unit(const char* field, double v);                     ///< v in [0, 1]
  ConfigChecker& decay(const char* field, double v);                    ///< v in (0, 1]
  ConfigChecker& at_least(const char* field, int64_t v, int64_t min, const char* min_name);

 private:
  template <typename T>
  [[noreturn]] void fail(const char* field, const T& v, const std::string& expected) const;
  std::string owner_;
};

/// An observation [D] as a float32 tensor [1, D] (a copy).
torch::Tensor observation_tensor(const Eigen::VectorXf& observation);

/// Fills info.mean_horizon (mean over the active start rows), mean_model_error,
/// mean_value_error (means of the finite recorded values) and simulated from a rollout.
void summarize_rollout(const RolloutResult& sim, const torch::Tensor& active, UpdateInfo& info);

/// min(n, k) distinct row indices of [0, n) in random order, [min(n, k)] int64.
torch::Tensor pick_rows(int64_t n, int64_t k, at::Generator& gen);

/// The imagined half of a Dyna-style step (Algorithm 3, lines 13-19): roll out from the real
/// batch's next states (rows whose real transition was terminal do not roll out), fill `info`
/// (horizon 0 when the strategy is "none"), pick `n_rollout` simulated transitions and hand
/// them to `train` as a TransitionBatch (terminated = predicted terminal, truncated = false).
/// Draws the rollout from `rollout_gen`, the pick from `pick_gen`.
void learn_from_rollout(const Rollout& rollout, const TransitionBatch& real, const RolloutModels& models,
                        int64_t n_rollout, at::Generator& rollout_gen, at::Generator& pick_gen,
                        const std::function<void(const TransitionBatch&)>& train, UpdateInfo& info);

}  // namespace ar
