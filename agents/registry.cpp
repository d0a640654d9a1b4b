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
             {"terminal_aware_q", "1", "1: E[V(s')] zeroed at predicted-terminal s' in Q; 0: not (the paper's Q)"},
             {"value_hidden", "256", "V hidden width"},
             {"hidden_layers", "2", "hidden layers of f, r and V"},
             {"dropout", "0.05", "MC-dropout probability of f and V"},
             {"eps_start", "1", "initial epsilon"},
             {"eps_end", "0.01", "final epsilon"},
             {"capacity", "200000", "replay capacity"},
             {"learning_starts", "32", "stored transitions before learning starts"}},
            [](const Params& p, const AgentContext& c) -> Ptr {
              VLearningConfig v;
              v.lr = p.real("lr", 1e-12, 1);
              v.gamma = p.real("gamma", 0, 1);
              v.batch = p.integer("batch", 1, 1 << 20);
              v.rollout_samples = p.integer("rollout_samples", 1, 1 << 20);
              v.eps_decay = p.real("eps_decay", 1e-12, 1);
              v.terminal_aware_q = p.integer("terminal_aware_q", 0, 1) == 1;
              v.value_hidden = p.integer("value_hidden", 1, 1 << 16);
              v.hidden_layers = p.integer("hidden_layers", 1, 64);
              v.dropout = p.real("dropout", 0, 0.95);
              v.eps_start = p.real("eps_start", 0, 1);
              v.eps_end = p.real("eps_end", 0, 1);
              v.capacity = p.integer("capacity", 1, kBigInt);
              v.learning_starts = p.integer("learning_starts", 1, kBigInt);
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
             {"target_update_every", "200", "env steps between hard target copies"},
             {"q_hidden_layers", "2", "Q hidden layers"},
             {"q_dropout", "0.05", "Q's MC-dropout probability"},
             {"model_layers", "2", "hidden layers of f and r"},
             {"model_dropout", "0.05", "f's MC-dropout probability"},
             {"capacity", "200000", "replay capacity"},
             {"learning_starts", "32", "stored transitions before learning starts"}},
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
              d.q_hidden_layers = p.integer("q_hidden_layers", 1, 64);
              d.q_dropout = p.real("q_dropout", 0, 0.95);
              d.model.hidden_layers = p.integer("model_layers", 1, 64);
              d.model.dropout = p.real("model_dropout", 0, 0.95);
              d.capacity = p.integer("capacity", 1, kBigInt);
              d.learning_starts = p.integer("learning_starts", 1, kBigInt);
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
             {"rollout_samples", "64", "N_rollout simulated transitions per step"},
             {"actor_hidden", "64", "actor hidden width"},
             {"critic_hidden", "64", "critic hidden width"},
             {"hidden_layers", "2", "hidden layers of the actor and the critic"},
             {"critic_dropout", "0.05", "the critic's MC-dropout probability"},
             {"model_layers", "2", "hidden layers of f and r"},
             {"model_dropout", "0.05", "f's MC-dropout probability"},
             {"capacity", "200000", "replay capacity"},
             {"learning_starts", "1000", "stored transitions before learning starts"}},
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
              d.actor_hidden = p.integer("actor_hidden", 1, 1 << 16);
              d.critic_hidden = p.integer("critic_hidden", 1, 1 << 16);
              d.hidden_layers = p.integer("hidden_layers", 1, 64);
              d.critic_dropout = p.real("critic_dropout", 0, 0.95);
              d.model.hidden_layers = p.integer("model_layers", 1, 64);
              d.model.dropout = p.real("model_dropout", 0, 0.95);
              d.capacity = p.integer("capacity", 1, kBigInt);
              d.learning_starts = p.integer("learning_starts", 1, kBigInt);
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
