#pragma once
/// \file
/// Agents by label, so a main such as compare_agents runs any registered agent, including one
/// defined out of tree: `agent_registry().add({"name", "summary", {keys}, factory})` from the
/// user's own translation unit. Built in: `vlearning` (Algorithm 3), `dynaq`, `ddpg`. Agent
/// labels carry the agent's hyperparameters as keys, e.g. `dynaq:q_lr=5e-4:gamma=0.98`.

#include "agents/model_learner.h"
#include "envs/env.h"
#include "envs/termination.h"
#include "framework/agent.h"
#include "framework/labels.h"
#include "framework/rollout.h"
#include "framework/seeding.h"

#include <memory>
#include <string>

namespace ar {

/// What every agent factory gets besides its label's keys.
struct AgentContext {
  const ObservationSpace& observation;
  const ActionSpace& actions;
  TerminationFn terminal;
  const RunRngs& rngs;
  /// The rollout (strategy label, K, cap, normalizer settings).
  RolloutOptions rollout;
  /// f's uncertainty source label ("dropout", "ensemble:e=5").
  std::string uncertainty = "dropout";
  /// Hidden width of f and r (ModelLearnerConfig's default, the paper's CartPole models: 8).
  int64_t model_hidden = ModelLearnerConfig{}.hidden;
  /// V's, Q's or the critic's uncertainty source label ("dropout", "ensemble:e=5").
  std::string value_uncertainty = "dropout";
  /// Env steps between refits of f's normalizers (0: never, f sees raw inputs). Default: 100.
  int64_t refit_dynamics_every = ModelLearnerConfig{}.refit_every;
};

using AgentRegistry = Registry<Agent, const AgentContext&>;
/// The agent registry (vlearning, dynaq, ddpg built in).
AgentRegistry& agent_registry();

/// The canonical form of an agent label. Throws std::invalid_argument on an unknown name or key.
std::string canonical_agent(const std::string& label);

}  // namespace ar
