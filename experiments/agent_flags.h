#pragma once
// The agent flags of the mains that run any registered agent (compare_agents, calibrate_rollout):
// the agent label, the env, f's and V's uncertainty sources, K, the cap, f's width and the
// paper-faithful switches, and the one way an agent is built from them.

#include "agents/model_learner.h"
#include "agents/registry.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/particles.h"
#include "framework/rollout.h"
#include "framework/seeding.h"
#include "experiments/vlearning_flags.h"

#include <CLI/CLI.hpp>

#include <memory>
#include <stdexcept>
#include <string>

namespace ar {

struct AgentFlags {
  std::string agent_label = "dynaq", env_id, uncertainty = "dropout", value_uncertainty = "dropout";
  int64_t particles = 10, max_horizon = 20;
  int64_t model_hidden = ModelLearnerConfig{}.hidden;
  /// RolloutOptions::novelty_reference_ (the main sets it from LoopFlags::novelty_reference).
  int64_t novelty_reference = 0;
  SwitchFlags sw;

  // After resolve(): the canonical agent label, its registered name, the canonical env id and
  // the canonical uncertainty labels.
  std::string agent, agent_name, env, uncertainty_label, value_label;

  AgentFlags() { sw.terminal_aware_q = ""; }  // the agent's own unless given (V-learning's only)

  /// --agent and --env (added first, so a main can place its own flags after them).
  void add_agent(CLI::App& app) {
    app.add_option("--agent", agent_label, "agent label name[:key=value]...; registered:\n" + agent_registry().describe())
        ->capture_default_str();
    app.add_option("--env", env_id, "default: CartPole-v1 for discrete-action agents, Pendulum-v1 for ddpg");
  }
  /// --value-uncertainty and --uncertainty.
  void add_uncertainty(CLI::App& app) {
    app.add_option("--value-uncertainty", value_uncertainty,
                   "V's, Q's or the critic's uncertainty source: dropout or ensemble[:e=5][:boot=1]")
        ->capture_default_str();
    app.add_option("--uncertainty", uncertainty, "f's uncertainty source: dropout or ensemble[:e=5][:ts=inf|1]")
        ->capture_default_str();
  }
  /// --particles, --max-horizon, --model-hidden.
  void add_model(CLI::App& app) {
    app.add_option("--particles", particles, "K")->capture_default_str();
    app.add_option("--max-horizon", max_horizon, "default cap of rules with a cap key")->capture_default_str();
    app.add_option("--model-hidden", model_hidden, "hidden width of f and r (the paper's CartPole models: 8)")
        ->capture_default_str()
        ->check(CLI::Range(int64_t{1}, int64_t{4096}));
  }
  /// The paper-faithful switches (SwitchFlags).
  void add_switches(CLI::App& app) { sw.add(app, "env steps between refits of f's normalizers (0: never, f sees raw inputs)"); }

  /// After parsing: the preset, --terminal-aware-q as V-learning's label key, the canonical
  /// labels and the env (default by action kind). Throws std::invalid_argument naming the value.
  void resolve(const CLI::App& app) {
    agent_name = agent_registry().params(agent_label).name();
    sw.resolve(app, agent_name == "vlearning");
    // terminal_aware_q is V-learning's (its Q is built from V): the flag, or the preset, becomes
    // its label key unless the label gives the key itself (then the label wins over the preset).
    const bool taq_flag = app.count("--terminal-aware-q") > 0;
    if (agent_name == "vlearning" && agent_registry().params(agent_label).given("terminal_aware_q")) {
      if (taq_flag) {
        throw std::invalid_argument("--terminal-aware-q " + sw.terminal_aware_q + " and the agent key terminal_aware_q of '" +
                                    agent_label + "' are both given; expected one of them");
      }
    } else if (agent_name == "vlearning" && sw.terminal_aware_q == "off") {
      agent_label += ":terminal_aware_q=0";
    } else if (agent_name != "vlearning" && taq_flag) {
      throw std::invalid_argument("--terminal-aware-q is V-learning's (Q built from V); agent '" + agent_name +
                                  "' learns its Q or critic directly; expected --agent vlearning");
    }
    agent = canonical_agent(agent_label);
    const bool ddpg = agent_name == "ddpg";
    if (env_id.empty()) env_id = ddpg ? "Pendulum-v1" : "CartPole-v1";
    env = canonical_env_id(env_id);
    if ((agent_name == "ddpg" || agent_name == "dynaq" || agent_name == "vlearning") &&
        make_env(env)->action_space().is_discrete() == ddpg) {
      throw std::invalid_argument("--env " + env + " has " + (ddpg ? "discrete" : "continuous") + " actions; --agent " +
                                  agent_name + " needs " + (ddpg ? "continuous" : "discrete") + " ones");
    }
    uncertainty_label = canonical_uncertainty(uncertainty);
    value_label = canonical_value_uncertainty(value_uncertainty);
  }

  /// The rollout options of strategy `s` with these flags (validated).
  RolloutOptions rollout_for(const std::string& s) const {
    RolloutOptions r = RolloutOptions()
                           .strategy(s)
                           .particles(particles)
                           .max_horizon(max_horizon)
                           .termination(sw.termination)
                           .sim_update(sw.sim_update)
                           .novelty_reference(novelty_reference);
    r.validate();
    return r;
  }

  /// A fresh agent for strategy `s` on env `e` (of this->env) with generators `rngs`.
  std::unique_ptr<Agent> make_agent(const std::string& s, const Env& e, const RunRngs& rngs) const {
    AgentContext c{e.observation_space(), e.action_space(), termination_fn(env), rngs, rollout_for(s),
                   uncertainty_label, model_hidden, value_label, sw.refit_dynamics_every};
    return agent_registry().make(agent, c);
  }

  /// config.txt lines of the agent settings (only where they differ from the defaults, so
  /// folders made before a setting existed resume).
  std::string config_lines() const {
    std::string s = "particles " + std::to_string(particles) + "\nmax_horizon " + std::to_string(max_horizon) + "\n";
    if (model_hidden != ModelLearnerConfig{}.hidden) s += "model_hidden " + std::to_string(model_hidden) + "\n";
    if (uncertainty_label != "dropout") s += "uncertainty " + uncertainty_label + "\n";
    if (value_label != "dropout") s += "value_uncertainty " + value_label + "\n";
    return s + sw.config_lines(/*skip_vlearning=*/false);
  }

  /// The scale line's agent part: "env, K = 10, uncertainty ..., preset ... (...)".
  std::string scale_text() const {
    return env + ", K = " + std::to_string(particles) + ", uncertainty " + uncertainty_label + ", value uncertainty " +
           value_label + ", preset " + sw.preset + " (rollout termination " + sw.termination + ", refit every " +
           std::to_string(sw.refit_dynamics_every) + ", sim update " + sw.sim_update + ")";
  }
};

}  // namespace ar
