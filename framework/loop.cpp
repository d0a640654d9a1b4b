#include "framework/loop.h"

#include "models/state.h"
#include "models/training.h"

#include <spdlog/spdlog.h>
#include <torch/types.h>

#include <chrono>
#include <filesystem>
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
  if (checkpoint_every_ < 0) {
    throw std::invalid_argument("LoopOptions: checkpoint_every = " + std::to_string(checkpoint_every_) + " is invalid; expected >= 0 (0: no checkpoints)");
  }
  if (checkpoint_every_ > 0 && checkpoint_path_.empty()) {
    throw std::invalid_argument("LoopOptions: checkpoint_every = " + std::to_string(checkpoint_every_) + " needs a checkpoint_path; expected one, or checkpoint_every 0");
  }
  for (size_t i = 0; i < snapshot_episodes_.size(); ++i) {
    const int64_t n = snapshot_episodes_[i];
    if (n < 1 || n > episodes_) {
      throw std::invalid_argument("LoopOptions: snapshot episode " + std::to_string(n) + " is invalid; expected a value in [1, " +
                                  std::to_string(episodes_) + "] (the episodes)");
    }
    for (size_t j = 0; j < i; ++j) {
      if (snapshot_episodes_[j] == n) {
        throw std::invalid_argument("LoopOptions: snapshot episode " + std::to_string(n) + " is given twice; expected each once");
      }
    }
  }
  if (!snapshot_episodes_.empty() && snapshot_dir_.empty()) {
    throw std::invalid_argument("LoopOptions: snapshot episodes need a snapshot_dir; expected one, or no snapshots");
  }
  if (probe_states_ < 0 || probe_states_ > 100000) {
    throw std::invalid_argument("LoopOptions: probe_states = " + std::to_string(probe_states_) +
                                " is invalid; expected a value in [0, 100000] (0: no policy-change probes)");
  }
}

namespace {
uint64_t splitmix64(uint64_t& x) {
  uint64_t z = (x += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}
}  // namespace

std::vector<Eigen::VectorXf> probe_states(Env& env, int64_t count, uint64_t seed) {
  if (count < 1) throw std::invalid_argument("probe_states: count = " + std::to_string(count) + " is invalid; expected >= 1");
  const ActionSpace& space = env.action_space();
  uint64_t stream = seed;
  std::vector<Eigen::VectorXf> out;
  out.reserve(static_cast<size_t>(count));
  out.push_back(env.reset(seed));
  while (static_cast<int64_t>(out.size()) < count) {
    Action a;
    if (space.is_discrete()) {
      a = Action::discrete(static_cast<int64_t>(splitmix64(stream) % static_cast<uint64_t>(space.n)));
    } else {
      Eigen::VectorXd v(space.dim);
      for (int64_t i = 0; i < space.dim; ++i) {
        const double u = static_cast<double>(splitmix64(stream) >> 11) * 0x1.0p-53;
        v[i] = space.low[i] + u * (space.high[i] - space.low[i]);
      }
      a = Action::continuous(std::move(v));
    }
    const StepResult r = env.step(a);
    out.push_back(r.done() ? env.reset() : r.observation);
  }
  return out;
}

double policy_change(const std::vector<Action>& before, const std::vector<Action>& after, const ActionSpace& space) {
  if (before.size() != after.size() || before.empty()) {
    throw std::invalid_argument("policy_change: " + std::to_string(before.size()) + " and " + std::to_string(after.size()) +
                                " actions; expected the same number, at least 1");
  }
  double sum = 0;
  int64_t terms = 0;
  for (size_t i = 0; i < before.size(); ++i) {
    const Action& a = before[i];
    const Action& b = after[i];
    if (a.is_discrete() != space.is_discrete() || b.is_discrete() != space.is_discrete() ||
        (!space.is_discrete() && (a.value.size() != space.dim || b.value.size() != space.dim))) {
      throw std::invalid_argument("policy_change: action " + std::to_string(i) + " (" + a.to_string() + " then " +
                                  b.to_string() + ") does not fit the action space");
    }
    if (space.is_discrete()) {
      sum += a.index != b.index ? 1.0 : 0.0;
      ++terms;
    } else {
      for (int64_t d = 0; d < space.dim; ++d, ++terms) {
        sum += std::abs(a.value[d] - b.value[d]) / (space.high[d] - space.low[d]);
      }
    }
  }
  return sum / static_cast<double>(terms);
}

std::string snapshot_path(const std::string& dir, int64_t episodes) {
  return (std::filesystem::path(dir) / ("agent_ep" + std::to_string(episodes) + ".pt")).string();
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

// Where a run stands between two episodes: what a checkpoint holds besides the agent and envs.
struct LoopState {
  int64_t next_episode = 0, total_steps = 0;
  TrainResult result;
};

// Checkpoints before the probe and novelty diagnostics stored 13 episode columns; they are read
// with those three NaN.
constexpr int64_t kEpisodeColumns = 16, kEpisodeColumnsV2 = 13, kEvaluationColumns = 6;

// Metrics as float64 rows (exact: counts stay below 2^53).
torch::Tensor pack(const std::vector<EpisodeMetrics>& episodes) {
  auto t = torch::empty({static_cast<int64_t>(episodes.size()), kEpisodeColumns}, torch::kFloat64);
  double* p = t.data_ptr<double>();
  for (const EpisodeMetrics& m : episodes) {
    const double row[kEpisodeColumns] = {static_cast<double>(m.episode), m.return_, static_cast<double>(m.length),
                                         m.mean_horizon, m.mean_model_error, m.mean_value_error, m.wall_seconds,
                                         m.steps_per_second, m.terminated ? 1.0 : 0.0, m.truncated ? 1.0 : 0.0,
                                         m.mean_sim_trained, m.mean_value_divisor, m.mean_value_variance,
                                         m.policy_change, m.mean_novelty, m.mean_real_novelty};
    p = std::copy(row, row + kEpisodeColumns, p);
  }
  return t;
}

torch::Tensor pack(const std::vector<EvaluationMetrics>& evaluations) {
  auto t = torch::empty({static_cast<int64_t>(evaluations.size()), kEvaluationColumns}, torch::kFloat64);
  double* p = t.data_ptr<double>();
  for (const EvaluationMetrics& m : evaluations) {
    const double row[kEvaluationColumns] = {static_cast<double>(m.after_episode), static_cast<double>(m.index), m.return_,
                                            static_cast<double>(m.length), m.terminated ? 1.0 : 0.0, m.truncated ? 1.0 : 0.0};
    p = std::copy(row, row + kEvaluationColumns, p);
  }
  return t;
}

void unpack(const torch::Tensor& t, std::vector<EpisodeMetrics>& out) {
  out.clear();
  const double* p = t.data_ptr<double>();
  const int64_t columns = t.size(1);
  for (int64_t i = 0; i < t.size(0); ++i, p += columns) {
    EpisodeMetrics m;
    m.episode = static_cast<int64_t>(p[0]);
    m.return_ = p[1];
    m.length = static_cast<int64_t>(p[2]);
    m.mean_horizon = p[3], m.mean_model_error = p[4], m.mean_value_error = p[5];
    m.wall_seconds = p[6], m.steps_per_second = p[7];
    m.terminated = p[8] != 0.0, m.truncated = p[9] != 0.0;
    m.mean_sim_trained = p[10], m.mean_value_divisor = p[11], m.mean_value_variance = p[12];
    if (columns > kEpisodeColumnsV2) m.policy_change = p[13], m.mean_novelty = p[14], m.mean_real_novelty = p[15];
    out.push_back(m);
  }
}

void unpack(const torch::Tensor& t, std::vector<EvaluationMetrics>& out) {
  out.clear();
  const double* p = t.data_ptr<double>();
  for (int64_t i = 0; i < t.size(0); ++i, p += kEvaluationColumns) {
    EvaluationMetrics m;
    m.after_episode = static_cast<int64_t>(p[0]);
    m.index = static_cast<int64_t>(p[1]);
    m.return_ = p[2];
    m.length = static_cast<int64_t>(p[3]);
    m.terminated = p[4] != 0.0, m.truncated = p[5] != 0.0;
    out.push_back(m);
  }
}

// A metrics table: saving stores `rows`; verifying checks the width (`columns`, or
// `older_columns` when that is not 0); loading unpacks it.
template <typename Metrics>
void metrics(StateArchive& archive, const std::string& key, std::vector<Metrics>& rows, int64_t columns,
             int64_t older_columns = 0) {
  torch::Tensor t = archive.saving() ? pack(rows) : torch::Tensor();
  archive.replace(key, t);
  if (archive.loading()) {
    const bool width = t.defined() && t.dim() == 2 && (t.size(1) == columns || (older_columns > 0 && t.size(1) == older_columns));
    if (!width || t.scalar_type() != torch::kFloat64) {
      throw std::runtime_error("checkpoint '" + archive.path() + "': " + key + " is not a table of " +
                               std::to_string(columns) +
                               (older_columns > 0 ? " (or, from an earlier version, " + std::to_string(older_columns) + ")" : std::string()) +
                               " float64 columns" +
                               (t.defined() && t.dim() == 2 ? " (it has " + std::to_string(t.size(1)) +
                                                                  "; a checkpoint of an older version: finish its run with "
                                                                  "that version, or remove the file to start the run again)"
                                                            : std::string()));
    }
    unpack(t, rows);
  }
}

// The loop's part of a checkpoint (everything but the agent), for saving, verifying and loading
// alike; the engines travel as text so that loading them changes no env yet.
void visit_loop(StateArchive& archive, LoopState& state, std::string& engine, std::string* eval_engine,
                const LoopOptions& options, const std::string& env_id) {
  archive.expect("format", "adaptive-rollout run checkpoint 1");
  archive.expect("env", env_id);
  archive.expect("env_seed", std::to_string(options.env_seed_));
  archive.expect("max_steps", std::to_string(options.max_steps_));
  archive.expect("evaluation", eval_engine == nullptr || options.eval_every_ == 0
                                   ? std::string("off")
                                   : std::to_string(options.eval_every_) + "x" + std::to_string(options.eval_episodes_) +
                                         " seed " + std::to_string(options.eval_env_seed_));
  archive.value("next_episode", state.next_episode);
  archive.value("total_steps", state.total_steps);
  metrics(archive, "episodes", state.result.episodes, kEpisodeColumns, kEpisodeColumnsV2);
  metrics(archive, "evaluations", state.result.evaluations, kEvaluationColumns);
  archive.text("env_engine", engine);
  if (eval_engine != nullptr) archive.text("eval_env_engine", *eval_engine);
}

// Restores `state`, the envs and the agent from options.checkpoint_path_. Everything is checked
// before anything changes: every key, dtype and shape (a verifying pass over the whole file),
// then the loop's own values read into locals and checked, and only then the agent loaded and
// the engines set. A mismatch throws std::runtime_error naming the file with nothing changed.
LoopState resume(Env& env, Env* eval_env, Agent& agent, const LoopOptions& options) {
  const std::string& path = options.checkpoint_path_;
  StateArchive archive = StateArchive::read(path);
  LoopState state;
  std::string engine, eval_engine;
  std::string* eval_engine_ptr = eval_env != nullptr ? &eval_engine : nullptr;
  visit_loop(archive, state, engine, eval_engine_ptr, options, env.id());
  archive.object("agent", agent);
  archive.check_all_visited();

  archive.set_mode(StateArchive::Mode::kLoad);
  visit_loop(archive, state, engine, eval_engine_ptr, options, env.id());
  const int64_t restored = static_cast<int64_t>(state.result.episodes.size());
  if (state.next_episode != restored || state.next_episode >= options.episodes_ || state.total_steps < 0) {
    throw std::runtime_error("checkpoint '" + path + "' resumes at episode " + std::to_string(state.next_episode) +
                             " with " + std::to_string(restored) + " episodes stored; expected one before the last of " +
                             std::to_string(options.episodes_) + " episodes, with every earlier episode stored");
  }
  if (!valid_engine_state(engine) || (eval_env != nullptr && !valid_engine_state(eval_engine))) {
    throw std::runtime_error("checkpoint '" + path + "' holds an env engine state that does not parse");
  }
  archive.object("agent", agent);
  archive.check_all_visited();
  env.set_engine_state(engine);
  if (eval_env != nullptr) eval_env->set_engine_state(eval_engine);
  return state;
}

void save_checkpoint(const LoopState& state, Env& env, Env* eval_env, Agent& agent, const LoopOptions& options) {
  StateArchive archive;
  LoopState copy = state;  // visiting takes non-const references; saving only reads them
  std::string engine = env.engine_state();
  std::string eval_engine = eval_env != nullptr ? eval_env->engine_state() : std::string();
  visit_loop(archive, copy, engine, eval_env != nullptr ? &eval_engine : nullptr, options, env.id());
  archive.object("agent", agent);
  archive.save(options.checkpoint_path_);
}

}  // namespace

bool has_checkpoint(const LoopOptions& options) {
  std::error_code ec;
  return !options.checkpoint_path_.empty() && std::filesystem::exists(options.checkpoint_path_, ec);
}

void save_agent(Agent& agent, const std::string& path) {
  if (!agent.can_checkpoint()) throw std::logic_error("agent '" + agent.name() + "' cannot checkpoint (Agent::serialize)");
  StateArchive archive;
  archive.object("agent", agent);
  archive.save(path);
}

void load_agent(Agent& agent, const std::string& path) {
  if (!agent.can_checkpoint()) throw std::logic_error("agent '" + agent.name() + "' cannot checkpoint (Agent::serialize)");
  StateArchive archive = StateArchive::read(path);
  archive.object("agent", agent);
  archive.check_all_visited("agent.");
  archive.set_mode(StateArchive::Mode::kLoad);
  archive.object("agent", agent);
}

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
  const bool resuming = has_checkpoint(options);
  if (options.probe_states_ > 0 && !agent.has_greedy_probe()) {
    throw std::invalid_argument("agent '" + agent.name() + "' has no greedy probe (Agent::greedy_probe); expected probe_states 0");
  }
  if (!options.snapshot_episodes_.empty() && !agent.can_checkpoint()) {
    throw std::invalid_argument("agent '" + agent.name() + "' cannot checkpoint (Agent::serialize); expected no agent snapshots");
  }
  if ((options.checkpoint_every_ > 0 || resuming) && !agent.can_checkpoint()) {
    throw std::invalid_argument("agent '" + agent.name() + "' cannot checkpoint (Agent::serialize); expected --checkpoint-every 0" +
                                (resuming ? " and no checkpoint at '" + options.checkpoint_path_ + "'" : std::string()));
  }
  if ((options.checkpoint_every_ > 0 || !options.snapshot_episodes_.empty()) && !resuming) {
    // Serialize once into memory now, so a part that cannot checkpoint (a user's uncertainty
    // source) fails before the first step instead of at the first checkpoint, episodes later.
    // Saving only reads the agent (a serialize() contract); the copy is small before training.
    StateArchive probe;
    probe.object("agent", agent);
  }
  // Probe states come from the training env before its state is set for the run: episode 0
  // resets it with env_seed_, a resumed run restores its engine from the checkpoint.
  const std::vector<Eigen::VectorXf> probes =
      options.probe_states_ > 0 ? probe_states(env, options.probe_states_, options.probe_seed_) : std::vector<Eigen::VectorXf>{};
  LoopState state = resuming ? resume(env, eval_env, agent, options) : LoopState();
  // A resumed agent is the one that ended the checkpoint's last episode, and greedy_probe is a
  // function of its parameters: these are the actions the uninterrupted run had there.
  std::vector<Action> probed = probes.empty() ? std::vector<Action>{} : agent.greedy_probe(probes, options.probe_seed_);
  if (resuming) {
    spdlog::info("resuming from checkpoint {} at episode {} ({} env steps done)", options.checkpoint_path_,
                 state.next_episode, state.total_steps);
  }
  TrainResult& result = state.result;
  std::vector<EpisodeMetrics>& all = result.episodes;
  int64_t& total_steps = state.total_steps;
  bool stopped = false;  // by on_episode: the run is not complete
  for (int64_t ep = state.next_episode; ep < options.episodes_; ++ep) {
    const auto start = clock::now();
    agent.begin_episode(ep);
    Eigen::VectorXf obs = ep == 0 ? env.reset(options.env_seed_) : env.reset();
    EpisodeMetrics m;
    m.episode = ep;
    MeanOfEvaluated horizon, model_err, value_err, sim_trained, divisor, value_var, novelty, real_novelty;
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
      sim_trained.add(u.sim_trained);
      divisor.add(u.value_divisor);
      value_var.add(u.mean_value_variance);
      novelty.add(u.novelty);
      real_novelty.add(u.real_novelty);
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
    m.mean_sim_trained = sim_trained.get();
    m.mean_value_divisor = divisor.get();
    m.mean_value_variance = value_var.get();
    m.mean_novelty = novelty.get();
    m.mean_real_novelty = real_novelty.get();
    m.wall_seconds = std::chrono::duration<double>(clock::now() - start).count();
    m.steps_per_second = m.wall_seconds > 0 ? static_cast<double>(m.length) / m.wall_seconds : 0.0;
    if (!probes.empty()) {
      std::vector<Action> now = agent.greedy_probe(probes, options.probe_seed_);
      m.policy_change = policy_change(probed, now, env.action_space());
      probed = std::move(now);
    }
    all.push_back(m);
    if (eval_env != nullptr && options.eval_every_ > 0 && (ep + 1) % options.eval_every_ == 0) {
      evaluate(*eval_env, agent, options, ep + 1, result.evaluations.empty(), result.evaluations);
    }
    for (const int64_t n : options.snapshot_episodes_) {
      if (n == ep + 1) save_agent(agent, snapshot_path(options.snapshot_dir_, n));
    }
    if (options.checkpoint_every_ > 0 && (ep + 1) % options.checkpoint_every_ == 0 && ep + 1 < options.episodes_ &&
        !(options.max_steps_ > 0 && total_steps >= options.max_steps_)) {
      state.next_episode = ep + 1;
      save_checkpoint(state, env, eval_env, agent, options);
    }
    if (on_episode && !on_episode(m)) {
      stopped = true;
      break;
    }
    if (options.max_steps_ > 0 && total_steps >= options.max_steps_) break;
  }
  if (!stopped && options.remove_checkpoint_ && !options.checkpoint_path_.empty()) {
    // The run is complete (all episodes or its step budget): a checkpoint left at the path would
    // be resumed by the next run there.
    std::error_code ec;
    std::filesystem::remove(options.checkpoint_path_, ec);
  }
  return std::move(state.result);
}

}  // namespace

}  // namespace ar
