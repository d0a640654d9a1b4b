#pragma once
/// \file
/// V-learning with dynamic-model rollouts: the paper's Algorithm 3 (section 5.1).
///
/// Learns V, f and r (no Q network). The greedy policy reconstructs
///   Q(s, a) = r(s, a, s') + gamma * E[V(s')],  s' = E[f(s, a)],
/// both expectations being means over K MC-dropout samples. Every environment step: store the
/// transition, sample N real transitions, one Adam step on f and on r (L2 losses), one on V
/// toward y = r + gamma * E[V(s')] (no bootstrap past terminal states; truncation bootstraps),
/// roll out from the sampled s' with the configured strategy, pick N_rollout simulated
/// transitions at random and update V on them the same way.

#include "agents/model_learner.h"
#include "envs/env.h"
#include "envs/termination.h"
#include "framework/agent.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/seeding.h"
#include "models/models.h"

#include "models/training.h"

#include <memory>

namespace ar {

/// V-learning hyperparameters. The paper fixes the networks (section 5.2); the rest it leaves
/// open, and the defaults below are those of the PyTorch peer (`shared/peers/vlearn_peer.py`)
/// so that results and speed compare like for like, with one exception: f here learns from
/// normalized inputs and targets refitted every 100 steps (`refit_dynamics_every`); the peer
/// feeds raw states (set refit_dynamics_every = 0 for that).
struct VLearningConfig {
  // --- Networks (paper, section 5.2) ---
  /// Hidden width of f and r. Default: 8.
  int64_t model_hidden = 8;
  /// Hidden width of V. Default: 256.
  int64_t value_hidden = 256;
  /// Hidden layers of every network ("3-layer": three linear layers). Default: 2.
  int64_t hidden_layers = 2;
  /// MC-dropout probability of f and V (r has none). Default: 0.05.
  double dropout = 0.05;
  /// Adam learning rate of f, r and V. Default: 1e-3.
  double lr = 1e-3;

  // --- Algorithm 3's open hyperparameters ---
  /// N, real transitions per minibatch. Default: 32 (a common DQN-era minibatch).
  int64_t batch = 32;
  /// N_rollout, simulated transitions V is trained on per step. Default: 32 (= N, so simulated
  /// data weighs as much as real data in V's updates).
  int64_t rollout_samples = 32;
  /// Discount. Default: 0.99.
  double gamma = 0.99;
  /// Epsilon-greedy: eps = max(eps_end, eps_start * eps_decay^episode). Defaults 1.0, 0.01,
  /// 0.95 (per episode): mostly random for ~20 episodes, near-greedy after ~90.
  double eps_start = 1.0, eps_end = 0.01, eps_decay = 0.95;
  /// Replay capacity. Default: 200000 (never full at the paper's scale: 200 episodes <= 40000 steps).
  int64_t capacity = 200000;
  /// Learning starts once the replay holds max(learning_starts, batch) transitions. Default: 32.
  int64_t learning_starts = 32;
  /// Refit f's input/target normalizers on the whole replay every this many env steps (0:
  /// never; f then sees raw inputs). Default: 100 (= the variance normalizer's M).
  int64_t refit_dynamics_every = 100;
  /// Zero E[V(s')] in Q when s' is a predicted terminal state, consistent with targets that do
  /// not bootstrap past terminal states. Default: true.
  bool terminal_aware_q = true;

  /// f's uncertainty source (framework/particles.h): "dropout" (default, the paper) or
  /// "ensemble:e=5" (bootstrap ensemble).
  std::string uncertainty = "dropout";
  /// V's uncertainty source (framework/particles.h): "dropout" (default, the paper) or
  /// "ensemble:e=5" (E value networks).
  std::string value_uncertainty = "dropout";

  /// Strategy, K (particles and MC samples of every expectation), normalizer M and sample size.
  RolloutOptions rollout;

  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// Algorithm 3 on a discrete-action env. Deterministic for a given seed and thread count.
class VLearningAgent final : public Agent {
 public:
  /// obs/action spaces from the env (actions must be discrete); `terminal` is the env's
  /// batched termination function; all randomness comes from `rngs`. `rollout`, when given,
  /// replaces the one config.rollout describes (a user's own rule or normalizer objects); K is
  /// then its options' particles.
  VLearningAgent(VLearningConfig config, const ObservationSpace& obs, const ActionSpace& actions,
                 TerminationFn terminal, const RunRngs& rngs, std::unique_ptr<Rollout> rollout = nullptr);
  // The rollout callbacks point at this object.
  VLearningAgent(const VLearningAgent&) = delete;
  VLearningAgent& operator=(const VLearningAgent&) = delete;

  std::string name() const override { return "vlearning"; }
  void begin_episode(int64_t episode) override;
  Action act(const Eigen::VectorXf& observation) override;
  bool has_greedy() const override { return true; }
  /// No exploration; draws (if any) from RunRngs::evaluation only.
  Action act_greedy(const Eigen::VectorXf& observation) override;
  bool has_greedy_probe() const override { return true; }
  std::vector<Action> greedy_probe(const std::vector<Eigen::VectorXf>& states, uint64_t seed) override;
  void observe(const Transition& transition) override;
  UpdateInfo update() override;
  bool can_checkpoint() const override { return true; }
  ModelAccess model_access() const override { return {&models_, rollout_.get(), &replay_, config_.gamma}; }
  void serialize(StateArchive& archive) override;

  /// Q(s, a) for all actions: states [B, D] -> [B, n_actions]. No grad. MC samples of f and V
  /// from `gen` (the overload without: the dropout stream).
  torch::Tensor q_values(const torch::Tensor& states);
  torch::Tensor q_values(const torch::Tensor& states, at::Generator& gen);
  /// Greedy actions: states [B, D] -> [B] int64.
  torch::Tensor greedy(const torch::Tensor& states);
  /// V targets y = r + gamma * (1 - terminal) * E[V(s')]: rewards [N], next states [N, D],
  /// terminal [N] bool -> [N]. No grad.
  torch::Tensor value_targets(const torch::Tensor& rewards, const torch::Tensor& next_states,
                              const torch::Tensor& terminal);

  double epsilon() const { return epsilon_; }
  const VLearningConfig& config() const { return config_; }
  const ReplayBuffer& replay() const { return replay_; }
  const Rollout& rollout() const { return *rollout_; }
  Rollout& rollout() { return *rollout_; }
  /// f behind its uncertainty source.
  const ParticleDynamics& dynamics() const { return model_->dynamics(); }
  const RewardModel& reward_model() const { return model_->reward(); }
  /// V's first network (the only one under MC dropout).
  ValueModel value() const { return value_->networks().front(); }
  /// V behind its uncertainty source.
  const ValueUncertainty& value_source() const { return *value_; }
  /// The callbacks the rollout uses (greedy policy, V's MC samples, the models).
  const RolloutModels& rollout_models() const { return models_; }

 private:
  double train_value(const torch::Tensor& states, const torch::Tensor& rewards, const torch::Tensor& next_states,
                     const torch::Tensor& terminal, double weight);
  double train_value_on(const torch::Tensor& states, const torch::Tensor& targets, double weight);

  VLearningConfig config_;
  int64_t state_dim_, n_actions_;
  TerminationFn terminal_;
  RunRngs rngs_;
  std::unique_ptr<ModelLearner> model_;  // f and r
  std::unique_ptr<ValueUncertainty> value_;
  ReplayBuffer replay_;
  std::unique_ptr<Rollout> rollout_;
  RolloutModels models_;
  double epsilon_ = 1.0;
  int64_t env_steps_ = 0;
};

}  // namespace ar
