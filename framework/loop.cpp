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
}

std::vector<EpisodeMetrics> train(Env& env, Agent& agent, const LoopOptions& options, const EpisodeCallback& on_episode) {
  options.validate();
  using clock = std::chrono::steady_clock;
  std::vector<EpisodeMetrics> all;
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
    if (on_episode && !on_episode(m)) break;
    if (options.max_steps_ > 0 && total_steps >= options.max_steps_) break;
  }
  return all;
}

}  // namespace ar
