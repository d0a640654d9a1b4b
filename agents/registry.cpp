#include "agents/registry.h"

#include "agents/ddpg.h"
#include "agents/dynaq.h"
#include "agents/vlearning.h"

namespace ar {
namespace {

constexpr int64_t kBigInt = int64_t{1} << 40;

}  // namespace

AgentRegistry& agent_registry() {
  static AgentRegistry* registry = [] {
    auto* r = new AgentRegistry("agent");
    using Ptr = std::unique_ptr<Agent>;
    r->add({"vlearning",
            "V-learning with model rollouts (the paper's Algorithm 3); discrete actions",
            {{"lr", "0.001", "Adam learning rate of f, r and V"},
             {"gamma", "0.99", "discount"},
             {"batch", "32", "N real transitions per step"},
             {"rollout_samples", "32", "N_rollout simulated transitions per step"},
             {"eps_decay", "0.95", "per-episode epsilon decay"},
             {"terminal_aware_q", "1", "1: E[V(s')] zeroed at predicted-terminal s' in Q; 0: not (the paper's Q)"}},
            [](const Params& p, const AgentContext& c) -> Ptr {
              VLearningConfig v;
              v.lr = p.real("lr", 1e-12, 1);
              v.gamma = p.real("gamma", 0, 1);
              v.batch = p.integer("batch", 1, 1 << 20);
              v.rollout_samples = p.integer("rollout_samples", 1, 1 << 20);
              v.eps_decay = p.real("eps_decay", 1e-12, 1);
              v.terminal_aware_q = p.integer("terminal_aware_q", 0, 1) == 1;
              v.model_hidden = c.model_hidden;
              v.refit_dynamics_every = c.refit_dynamics_every;
              v.uncertainty = c.uncertainty;
              v.value_uncertainty = c.value_uncertainty;
              v.rollout = c.rollout;
              return std::make_unique<VLearningAgent>(v, c.observation, c.actions, c.terminal, c.rngs);
            }});
    r->add({"dynaq",
            "Dyna-Q: a DQN-style Q-network with MC dropout, trained on real and imagined transitions; discrete actions",
            {{"q_hidden", "64", "Q hidden width"},
             {"q_lr", "0.001", "Adam learning rate of Q"},
             {"model_lr", "0.001", "Adam learning rate of f and r"},
             {"gamma", "0.99", "discount"},
             {"batch", "32", "N real transitions per step"},
             {"rollout_samples", "32", "N_rollout simulated transitions per step"},
             {"eps_start", "1", "initial epsilon"},
             {"eps_end", "0.01", "final epsilon"},
             {"eps_decay", "0.95", "per-episode epsilon decay"},
             {"target_update_every", "200", "env steps between hard target copies"}},
            [](const Params& p, const AgentContext& c) -> Ptr {
              DynaQConfig d;
              d.q_hidden = p.integer("q_hidden", 1, 1 << 16);
              d.q_lr = p.real("q_lr", 1e-12, 1);
              d.model.lr = p.real("model_lr", 1e-12, 1);
              d.gamma = p.real("gamma", 0, 1);
              d.batch = p.integer("batch", 1, 1 << 20);
              d.rollout_samples = p.integer("rollout_samples", 1, 1 << 20);
              d.eps_start = p.real("eps_start", 0, 1);
              d.eps_end = p.real("eps_end", 0, 1);
              d.eps_decay = p.real("eps_decay", 1e-12, 1);
              d.target_update_every = p.integer("target_update_every", 1, kBigInt);
              d.model.hidden = c.model_hidden;
              d.model.refit_every = c.refit_dynamics_every;
              d.model.uncertainty = c.uncertainty;
              d.q_uncertainty = c.value_uncertainty;
              d.rollout = c.rollout;
              return std::make_unique<DynaQAgent>(d, c.observation, c.actions, c.terminal, c.rngs);
            }});
    r->add({"ddpg",
            "DDPG-style actor-critic with an MC-dropout critic, trained on real and imagined transitions; continuous actions",
            {{"actor_lr", "0.001", "Adam learning rate of the actor"},
             {"critic_lr", "0.001", "Adam learning rate of the critic"},
             {"model_lr", "0.001", "Adam learning rate of f and r"},
             {"gamma", "0.99", "discount"},
             {"tau", "0.005", "soft target update rate"},
             {"noise", "0.1", "Gaussian exploration noise (fraction of the half action range)"},
             {"random_steps", "1000", "uniformly random warm-up steps"},
             {"batch", "64", "N real transitions per step"},
             {"rollout_samples", "64", "N_rollout simulated transitions per step"}},
            [](const Params& p, const AgentContext& c) -> Ptr {
              DdpgConfig d;
              d.actor_lr = p.real("actor_lr", 1e-12, 1);
              d.critic_lr = p.real("critic_lr", 1e-12, 1);
              d.model.lr = p.real("model_lr", 1e-12, 1);
              d.gamma = p.real("gamma", 0, 1);
              d.tau = p.real("tau", 1e-12, 1);
              d.exploration_noise = p.real("noise", 0, 1);
              d.random_steps = p.integer("random_steps", 0, kBigInt);
              d.batch = p.integer("batch", 1, 1 << 20);
              d.rollout_samples = p.integer("rollout_samples", 1, 1 << 20);
              d.model.hidden = c.model_hidden;
              d.model.refit_every = c.refit_dynamics_every;
              d.model.uncertainty = c.uncertainty;
              d.critic_uncertainty = c.value_uncertainty;
              d.rollout = c.rollout;
              return std::make_unique<DdpgAgent>(d, c.observation, c.actions, c.terminal, c.rngs);
            }});
    return r;
  }();
  return *registry;
}

std::string canonical_agent(const std::string& label) { return agent_registry().params(label).canonical(); }

}  // namespace ar
