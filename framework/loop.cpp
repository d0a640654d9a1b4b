#include "framework/loop.h"

#include "models/training.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ar {
namespace {

// Mean of the evaluated values: NaN means "not evaluated at this step" (no learning yet, no
// rollout) and is skipped; an infinity is kept, so it shows in the mean instead of vanishing.
struct MeanOfEvaluated {
  double sum = 0.0;
  int64_t n = 0;
  void add(double v) {
    if (!std::isnan(v)) sum += v, ++n;
  }
  double get() const { return n ? sum / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN(); }
};

}  // namespace

void LoopOptions::validate() const {
  if (episodes_ < 1) throw std::invalid_argument("LoopOptions: episodes = " + std::to_string(episodes_) + " is invalid; expected >= 1");
  if (max_steps_ < 0) throw std::invalid_argument("LoopOptions: max_steps = " + std::to_string(max_steps_) + " is invalid; expected >= 0");
  if (eval_every_ < 0) throw std::invalid_argument("LoopOptions: eval_every = " + std::to_string(eval_every_) + " is invalid; expected >= 0 (0: no evaluation)");
  if (eval_episodes_ < 1 || eval_episodes_ > 100000) {
    throw std::invalid_argument("LoopOptions: eval_episodes = " + std::to_string(eval_episodes_) + " is invalid; expected a value in [1, 100000]");
  }
}

namespace {

// options.eval_episodes_ greedy episodes; the first reset of the run's evaluation env is seeded.
void evaluate(Env& env, Agent& agent, const LoopOptions& options, int64_t after_episode, bool first,
              std::vector<EvaluationMetrics>& out) {
  for (int64_t i = 0; i < options.eval_episodes_; ++i) {
    Eigen::VectorXf obs = first && i == 0 ? env.reset(options.eval_env_seed_) : env.reset();
    EvaluationMetrics m;
    m.after_episode = after_episode;
    m.index = i;
    while (true) {
      StepResult r;
      try {
        r = env.step(agent.act_greedy(obs));
      } catch (const DivergenceError& e) {
        throw DivergenceError(e.quantity(), std::string(e.what()) + " (evaluation after episode " +
                                                std::to_string(after_episode) + ", its episode " + std::to_string(i) + ")");
      }
      m.return_ += r.reward;
      ++m.length;
      obs = r.observation;
      m.terminated = r.terminated;
      m.truncated = r.truncated;
      if (r.done()) break;
    }
    out.push_back(m);
  }
}

TrainResult run_loop(Env& env, Env* eval_env, Agent& agent, const LoopOptions& options, const EpisodeCallback& on_episode);

}  // namespace

std::vector<EpisodeMetrics> train(Env& env, Agent& agent, const LoopOptions& options, const EpisodeCallback& on_episode) {
  options.validate();
  if (options.eval_every_ > 0) {
    throw std::invalid_argument("train: eval_every = " + std::to_string(options.eval_every_) +
                                " needs an evaluation env; expected train_and_evaluate, or eval_every 0");
  }
  return run_loop(env, nullptr, agent, options, on_episode).episodes;
}

TrainResult train_and_evaluate(Env& env, Env& eval_env, Agent& agent, const LoopOptions& options,
                               const EpisodeCallback& on_episode) {
  options.validate();
  if (options.eval_every_ > 0 && !agent.has_greedy()) {
    throw std::invalid_argument("agent '" + agent.name() + "' has no greedy policy (Agent::act_greedy); expected --eval-every 0");
  }
  if (&env == &eval_env) throw std::invalid_argument("train_and_evaluate: the evaluation env must be another instance");
  return run_loop(env, &eval_env, agent, options, on_episode);
}

namespace {

TrainResult run_loop(Env& env, Env* eval_env, Agent& agent, const LoopOptions& options, const EpisodeCallback& on_episode) {
  using clock = std::chrono::steady_clock;
  TrainResult result;
  std::vector<EpisodeMetrics>& all = result.episodes;
  int64_t total_steps = 0;
  for (int64_t ep = 0; ep < options.episodes_; ++ep) {
    const auto start = clock::now();
    agent.begin_episode(ep);
    Eigen::VectorXf obs = ep == 0 ? env.reset(options.env_seed_) : env.reset();
    EpisodeMetrics m;
    m.episode = ep;
    MeanOfEvaluated horizon, model_err, value_err;
    while (true) {
      UpdateInfo u;
      StepResult r;
      try {
        const Action a = agent.act(obs);
        r = env.step(a);
        agent.observe(Transition{obs, a, r.reward, r.observation, r.terminated, r.truncated});
        u = agent.update();
      } catch (const DivergenceError& e) {
        // Where it happened, for the run's failure record.
        throw DivergenceError(e.quantity(), std::string(e.what()) + " (episode " + std::to_string(ep) + ", env step " +
                                                std::to_string(total_steps + 1) + ")");
      }
      horizon.add(u.mean_horizon);
      model_err.add(u.mean_model_error);
      value_err.add(u.mean_value_error);
      m.return_ += r.reward;
      ++m.length;
      ++total_steps;
      obs = r.observation;
      m.terminated = r.terminated;
      m.truncated = r.truncated;
      if (r.done() || (options.max_steps_ > 0 && total_steps >= options.max_steps_)) break;
    }
    m.mean_horizon = horizon.get();
    m.mean_model_error = model_err.get();
    m.mean_value_error = value_err.get();
    m.wall_seconds = std::chrono::duration<double>(clock::now() - start).count();
    m.steps_per_second = m.wall_seconds > 0 ? static_cast<double>(m.length) / m.wall_seconds : 0.0;
    all.push_back(m);
    if (eval_env != nullptr && options.eval_every_ > 0 && (ep + 1) % options.eval_every_ == 0) {
      evaluate(*eval_env, agent, options, ep + 1, result.evaluations.empty(), result.evaluations);
    }
    if (on_episode && !on_episode(m)) break;
    if (options.max_steps_ > 0 && total_steps >= options.max_steps_) break;
  }
  return result;
}

}  // namespace

}  // namespace ar
