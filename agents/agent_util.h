#pragma once
/// \file
/// Small pieces the agents share: config checks that name the field, the observation as a
/// tensor, the rollout summary for UpdateInfo, picking N_rollout simulated transitions.

#include "agents/model_learner.h"
#include "framework/agent.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/seeding.h"

#include <ATen/core/Generator.h>
#include <Eigen/Core>
#include <torch/types.h>

#include <array>
#include <functional>
#include <vector>
#include <string>

namespace ar {

/// Chained range checks that throw std::invalid_argument "<owner>: <field> = <value> is
/// invalid; expected ...".
class ConfigChecker {
 public:
  explicit ConfigChecker(std::string owner) : owner_(std::move(owner)) {}
  ConfigChecker& positive(const char* field, int64_t v);                ///< v >= 1
  ConfigChecker& non_negative(const char* field, int64_t v);            ///< v >= 0
  ConfigChecker& positive_real(const char* field, double v);            ///< v > 0 and finite
  ConfigChecker& learning_rate(const char* field, double v);            ///< v in (0, 1]
  ConfigChecker& probability(const char* field, double v);              ///< v in [0, 1)
  ConfigChecker& unit(const char* field, double v);                     ///< v in [0, 1]
  ConfigChecker& decay(const char* field, double v);                    ///< v in (0, 1]
  ConfigChecker& at_least(const char* field, int64_t v, int64_t min, const char* min_name);

 private:
  template <typename T>
  [[noreturn]] void fail(const char* field, const T& v, const std::string& expected) const;
  std::string owner_;
};

/// Throws DivergenceError naming `quantity` when any element of `t` is not finite (a cheap check
/// of an agent's outputs: Q values, actions).
void check_finite(const torch::Tensor& t, const std::string& quantity);

/// A rough upper estimate of the memory an agent's main tensors need, checked before anything
/// is allocated so an oversized configuration fails at once with the estimate instead of
/// swapping or dying later.
struct MemoryEstimate {
  int64_t state_dim = 0, action_dim = 0;  ///< D and the encoded action width
  int64_t capacity = 0;                   ///< replay capacity
  int64_t particles = 0;                  ///< K
  int64_t rows = 0;                       ///< the largest batch of rows a step evaluates (B x actions)
  /// (hidden width, hidden layers, copies) of each network kind; copies counts ensemble
  /// members and target networks.
  std::vector<std::array<int64_t, 3>> nets;
  /// Replay (capacity x (2 D + A + 3) floats), parameters x 4 (values, gradients, two Adam
  /// moments) and K x rows x width x (layers + 1) x 2 floats of activations, in bytes.
  double bytes() const;
  /// Throws std::invalid_argument "<who>: the configuration needs about X GiB ...; expected at
  /// most `limit` GiB" when bytes() exceeds the limit (default 16 GiB).
  void check(const std::string& who, double limit_gib = 16.0) const;
};

/// Throws std::invalid_argument naming `owner` when the rollout's sim_update is "min:n=N" with
/// N > rollout_samples (no pick could reach N: every simulated update would be skipped while the
/// rollouts are still paid for).
void check_sim_update(const RolloutOptions& rollout, int64_t rollout_samples, const std::string& owner);

/// An observation [D] as a float32 tensor [1, D] (a copy).
torch::Tensor observation_tensor(const Eigen::VectorXf& observation);
/// Observations, each [D], as one float32 batch [P, D]. Throws std::invalid_argument when
/// there are none or their sizes differ.
torch::Tensor observation_batch(const std::vector<Eigen::VectorXf>& observations);

/// Fills info.mean_horizon (mean over the active start rows), mean_model_error,
/// mean_value_error (means of the finite recorded values) and simulated from a rollout.
void summarize_rollout(const RolloutResult& sim, const torch::Tensor& active, UpdateInfo& info);

/// min(n, k) distinct row indices of [0, n) in random order, [min(n, k)] int64.
torch::Tensor pick_rows(int64_t n, int64_t k, at::Generator& gen);

/// The imagined half of a Dyna-style step (Algorithm 3, lines 13-19): roll out from the real
/// batch's next states (rows whose real transition was terminal do not roll out), fill `info`
/// (horizon 0 when the strategy is "none"), pick `n_rollout` simulated transitions and hand
/// them to `train` as a TransitionBatch (terminated = predicted terminal, truncated = false).
/// The rollout's sim_update_ decides the update: "full" always trains (weight 1), "min:n=N"
/// skips it when fewer than N were picked, "weight" sets the batch's weight to picked / n_rollout,
/// "scale:x=F" to the constant F.
/// Draws the rollout from `rollout_gen`, the pick from `pick_gen`. With `replay` set and the
/// rollout's novelty_reference_ > 0 it also fills info.novelty (the picked transitions' s') and
/// info.real_novelty (the real batch's non-terminal s') against that replay, drawing nothing.
void learn_from_rollout(Rollout& rollout, const TransitionBatch& real, const RolloutModels& models,
                        int64_t n_rollout, at::Generator& rollout_gen, at::Generator& pick_gen,
                        const std::function<void(const TransitionBatch&)>& train, UpdateInfo& info,
                        const ReplayBuffer* replay = nullptr);

/// What the shared Dyna step (dyna_update) works on: an agent's model learner, rollout, replay,
/// rollout callbacks, generators and batch sizes. References: the agent owns them all.
struct DynaParts {
  ModelLearner& model;
  Rollout& rollout;
  const ReplayBuffer& replay;
  const RolloutModels& models;
  RunRngs& rngs;
  int64_t batch;            ///< N real transitions per step
  int64_t rollout_samples;  ///< N_rollout simulated transitions per step
  int64_t learning_starts;  ///< learning starts at max(learning_starts, batch, 2) stored transitions
};

/// The target hook of the Dyna step, for rules that expand targets instead of adding
/// simulated transitions (HorizonRule::expands_targets, STEVE).
struct TargetHook {
  /// The agent's discount.
  double gamma = 0.99;
  /// Trains on the real batch with targets [N] in place of the agent's own. Unset: the agent
  /// does not support target-expanding rules.
  std::function<void(const TransitionBatch&, const torch::Tensor&)> train;
};

/// Throws std::invalid_argument naming the agent and the rule when `rollout`'s rule expands
/// targets and the agent has no target hook (constructors call it, so a bad pairing fails
/// before any run starts).
void check_target_hook(const Rollout& rollout, bool agent_has_hook, const std::string& agent);

/// One Dyna step after env step `env_step` (the one place the real half of every agent's
/// update() lives): nothing until the replay holds enough; then refit f's normalizers when due,
/// the rollout's on_env_step (rule schedules, normalizer refresh; replay generator), N real
/// transitions (replay generator), one model step on f and r (dropout generator), `train_real`
/// on the real batch, and learn_from_rollout with `train_simulated` (rollout from the dropout
/// generator, pick from the replay generator). Returns the step's UpdateInfo.
/// With a target-expanding rule the rollout runs before any value training, no simulated
/// transition is trained on, and `targets.train` gets the real batch with expanded_targets()
/// (info.mean_horizon is then the mean expansion depth); train_real is not called.
UpdateInfo dyna_update(int64_t env_step, const DynaParts& parts,
                       const std::function<void(const TransitionBatch&)>& train_real,
                       const std::function<void(const TransitionBatch&)>& train_simulated,
                       const TargetHook& targets = TargetHook());

/// Wall seconds of the Dyna step's phases on the calling thread since it started (or since the
/// caller last reset it): where an agent's learning time goes (bench_agents prints them).
/// Instrumentation only; nothing reads it inside the library. `refresh`: f's refit and the
/// rollout's on_env_step (rule schedules, normalizer refresh); `model`: the replay sample and
/// one model step on f and r; `real`: train_real (or STEVE's target training); `rollout`: the
/// rollout itself; `simulated`: the pick and train_simulated (and the novelty diagnostic when on).
struct DynaPhaseSeconds {
  double refresh = 0, model = 0, real = 0, rollout = 0, simulated = 0;
  double total() const { return refresh + model + real + rollout + simulated; }
};
DynaPhaseSeconds& dyna_phase_seconds();

/// The rollout an agent uses: `given` when set (a user's ready-made Rollout), else one built
/// from `options`.
std::unique_ptr<Rollout> make_agent_rollout(const RolloutOptions& options, std::unique_ptr<Rollout> given);

}  // namespace ar
