#include "agents/agent_util.h"

#include "framework/replay.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ar {

template <typename T>
void ConfigChecker::fail(const char* field, const T& v, const std::string& expected) const {
  std::ostringstream os;
  os << owner_ << ": " << field << " = " << v << " is invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

ConfigChecker& ConfigChecker::positive(const char* field, int64_t v) {
  if (v < 1) fail(field, v, ">= 1");
  return *this;
}
ConfigChecker& ConfigChecker::non_negative(const char* field, int64_t v) {
  if (v < 0) fail(field, v, ">= 0");
  return *this;
}
ConfigChecker& ConfigChecker::positive_real(const char* field, double v) {
  if (!(v > 0) || !std::isfinite(v)) fail(field, v, "a finite value > 0");
  return *this;
}
ConfigChecker& ConfigChecker::learning_rate(const char* field, double v) {
  // Adam steps move each parameter by about lr: above 1 a tanh network only saturates.
  if (!(v > 0 && v <= 1)) fail(field, v, "a learning rate in (0, 1]");
  return *this;
}
ConfigChecker& ConfigChecker::probability(const char* field, double v) {
  if (!(v >= 0 && v < 1)) fail(field, v, "a value in [0, 1)");
  return *this;
}
ConfigChecker& ConfigChecker::unit(const char* field, double v) {
  if (!(v >= 0 && v <= 1)) fail(field, v, "a value in [0, 1]");
  return *this;
}
ConfigChecker& ConfigChecker::decay(const char* field, double v) {
  if (!(v > 0 && v <= 1)) fail(field, v, "a value in (0, 1]");
  return *this;
}
ConfigChecker& ConfigChecker::at_least(const char* field, int64_t v, int64_t min, const char* min_name) {
  if (v < min) fail(field, v, std::string(">= ") + min_name + " (" + std::to_string(min) + ")");
  return *this;
}

void check_finite(const torch::Tensor& t, const std::string& quantity) {
  if (torch::isfinite(t).all().item<bool>()) return;
  // One line: the message goes into FAILED markers and the summary's list.
  const torch::Tensor head = t.flatten().narrow(0, 0, std::min<int64_t>(t.numel(), 4)).to(torch::kDouble).contiguous();
  std::ostringstream os;
  os << quantity << " are not finite (";
  for (int64_t i = 0; i < head.numel(); ++i) os << (i ? ", " : "") << head.data_ptr<double>()[i];
  os << (t.numel() > 4 ? ", ..." : "") << "); the run diverged";
  throw DivergenceError(quantity, os.str());
}

double MemoryEstimate::bytes() const {
  const double f = 4.0;  // float32
  double total = f * static_cast<double>(capacity) * (2.0 * state_dim + action_dim + 3.0);
  for (const auto& [width, layers, copies] : nets) {
    const double w = static_cast<double>(width), in = static_cast<double>(state_dim + action_dim + 1);
    const double params = in * w + static_cast<double>(std::max<int64_t>(layers - 1, 0)) * w * w + 2.0 * w;
    total += f * 4.0 * params * static_cast<double>(copies);
    total += f * 2.0 * static_cast<double>(particles) * static_cast<double>(rows) * w * static_cast<double>(layers + 1);
  }
  return total;
}

void MemoryEstimate::check(const std::string& who, double limit_gib) const {
  const double gib = bytes() / (1024.0 * 1024.0 * 1024.0);
  if (gib <= limit_gib) return;
  std::ostringstream os;
  os.precision(3);
  os << who << ": the configuration needs about " << gib << " GiB (K = " << particles << ", " << rows
     << " rows per evaluation, replay capacity " << capacity << ", network widths";
  for (const auto& n : nets) os << " " << n[0];
  os << "); expected at most " << limit_gib << " GiB";
  throw std::invalid_argument(os.str());
}

void check_sim_update(const RolloutOptions& rollout, int64_t rollout_samples, const std::string& owner) {
  const SimUpdate u = parse_sim_update(rollout.sim_update_);
  if (u.mode == SimUpdate::Mode::kMin && u.min_count > rollout_samples) {
    throw std::invalid_argument(owner + ": sim_update " + u.label + " is invalid with rollout_samples = " +
                                std::to_string(rollout_samples) + "; expected min:n=N with N <= rollout_samples");
  }
}

torch::Tensor observation_tensor(const Eigen::VectorXf& o) {
  return torch::from_blob(const_cast<float*>(o.data()), {1, o.size()}, torch::kFloat32).clone();
}

torch::Tensor observation_batch(const std::vector<Eigen::VectorXf>& observations) {
  if (observations.empty()) throw std::invalid_argument("observation_batch: no observations; expected at least one");
  const auto d = observations.front().size();
  torch::Tensor out = torch::empty({static_cast<int64_t>(observations.size()), d}, torch::kFloat32);
  float* p = out.data_ptr<float>();
  for (size_t i = 0; i < observations.size(); ++i, p += d) {
    if (observations[i].size() != d) {
      throw std::invalid_argument("observation_batch: observation " + std::to_string(i) + " has " +
                                  std::to_string(observations[i].size()) + " values; expected " + std::to_string(d));
    }
    std::copy(observations[i].data(), observations[i].data() + d, p);
  }
  return out;
}

void summarize_rollout(const RolloutResult& sim, const torch::Tensor& active, UpdateInfo& info) {
  auto finite_mean = [](const torch::Tensor& t) {
    // Rules that record no errors leave them all NaN: that common case needs no torch ops.
    if (t.scalar_type() == torch::kFloat32 && t.is_contiguous()) {
      const float* p = t.data_ptr<float>();
      bool any = false;
      for (int64_t i = 0; i < t.numel() && !any; ++i) any = std::isfinite(p[i]);
      if (!any) return std::nan("");
    }
    const torch::Tensor f = t.masked_select(torch::isfinite(t));
    return f.numel() ? f.to(torch::kDouble).mean().item<double>() : std::nan("");
  };
  if (sim.horizon.scalar_type() == torch::kLong && active.scalar_type() == torch::kBool && sim.horizon.is_contiguous() &&
      active.is_contiguous() && sim.horizon.sizes() == active.sizes()) {
    // The horizons are integers: their sum is exact in int64, and sum / count is what torch's
    // mean (a sum, then a division) gives.
    const int64_t* h = sim.horizon.data_ptr<int64_t>();
    const bool* a = active.data_ptr<bool>();
    int64_t sum = 0, count = 0;
    for (int64_t i = 0; i < active.numel(); ++i) {
      if (a[i]) {
        sum += h[i];
        ++count;
      }
    }
    info.mean_horizon = count ? static_cast<double>(sum) / static_cast<double>(count) : 0.0;
  } else {
    const torch::Tensor h = sim.horizon.masked_select(active);
    info.mean_horizon = h.numel() ? h.to(torch::kDouble).mean().item<double>() : 0.0;
  }
  info.mean_model_error = finite_mean(sim.model_error);
  info.mean_value_error = finite_mean(sim.value_error);
  info.simulated = sim.size();
}

DynaPhaseSeconds& dyna_phase_seconds() {
  thread_local DynaPhaseSeconds seconds;
  return seconds;
}

namespace {

// Adds the seconds since the previous lap (or construction) to `into`.
class PhaseClock {
 public:
  PhaseClock() : last_(std::chrono::steady_clock::now()) {}
  void lap(double& into) {
    const auto now = std::chrono::steady_clock::now();
    into += std::chrono::duration<double>(now - last_).count();
    last_ = now;
  }

 private:
  std::chrono::steady_clock::time_point last_;
};

// The value divisor and the raw value variance of a step whose rollout recorded value
// variances (UpdateInfo's diagnostics).
void record_value_divisor(const Rollout& rollout, UpdateInfo& info) {
  if (!std::isfinite(info.mean_value_error)) return;
  // Normalizers divide by a scalar: 1 / norm.value(1) recovers it without knowing which one
  // (in float64, so that the divisor is not rounded to float32 on the way).
  info.value_divisor = 1.0 / rollout.normalizer().value(torch::ones({1}, torch::kFloat64)).item<double>();
  info.mean_value_variance = info.mean_value_error * info.value_divisor;
}

}  // namespace

torch::Tensor pick_rows(int64_t n, int64_t k, at::Generator& gen) {
  return torch::randperm(n, gen, torch::kLong).narrow(0, 0, std::min(n, k));
}

void learn_from_rollout(Rollout& rollout, const TransitionBatch& real, const RolloutModels& models,
                        int64_t n_rollout, at::Generator& rollout_gen, at::Generator& pick_gen,
                        const std::function<void(const TransitionBatch&)>& train, UpdateInfo& info,
                        const ReplayBuffer* replay) {
  if (rollout.rule().max_horizon() == 0) {
    info.mean_horizon = 0.0;
    return;
  }
  DynaPhaseSeconds& phases = dyna_phase_seconds();
  PhaseClock clock;
  const torch::Tensor active = real.terminated.logical_not();
  const RolloutResult sim = rollout.run(real.next_states, active, models, rollout_gen);
  summarize_rollout(sim, active, info);
  record_value_divisor(rollout, info);
  info.sim_trained = 0.0;
  clock.lap(phases.rollout);
  if (sim.size() == 0) return;
  const torch::Tensor pick = pick_rows(sim.size(), n_rollout, pick_gen);
  const int64_t m = pick.size(0);
  const SimUpdate& update = rollout.sim_update();
  if (update.mode == SimUpdate::Mode::kMin && m < update.min_count) return;
  info.sim_trained = static_cast<double>(m);
  const int64_t reference = rollout.options().novelty_reference_;
  if (replay != nullptr && reference > 0) {
    // Read-only: no generator is drawn, so the run is the same with the diagnostic off.
    info.novelty = nearest_replay_distance(*replay, sim.next_states.index_select(0, pick), reference).mean().item<double>();
    const torch::Tensor real_next = real.next_states.index({active});
    if (real_next.size(0) > 0) {
      info.real_novelty = nearest_replay_distance(*replay, real_next, reference).mean().item<double>();
    }
  }
  const double weight = update.weight(m, n_rollout);
  const torch::Tensor terminal = sim.terminal.index_select(0, pick);
  train(TransitionBatch{sim.states.index_select(0, pick), sim.actions.index_select(0, pick),
                        sim.rewards.index_select(0, pick), sim.next_states.index_select(0, pick), terminal,
                        torch::zeros_like(terminal), weight});
  clock.lap(phases.simulated);
}

void check_target_hook(const Rollout& rollout, bool agent_has_hook, const std::string& agent) {
  if (rollout.rule().expands_targets() && !agent_has_hook) {
    throw std::invalid_argument("strategy '" + rollout.label() + "' expands value targets, which agent '" + agent +
                                "' does not support; expected an agent with a target hook (vlearning, dynaq, ddpg)");
  }
}

UpdateInfo dyna_update(int64_t env_step, const DynaParts& p, const std::function<void(const TransitionBatch&)>& train_real,
                       const std::function<void(const TransitionBatch&)>& train_simulated, const TargetHook& targets) {
  UpdateInfo info;
  if (p.replay.size() < std::max({p.learning_starts, p.batch, int64_t{2}})) return info;
  info.learned = true;
  DynaPhaseSeconds& phases = dyna_phase_seconds();
  PhaseClock clock;
  p.model.maybe_refit(env_step, p.replay);
  p.rollout.on_env_step(env_step, p.replay, p.models, p.rngs.replay);
  clock.lap(phases.refresh);
  // Algorithm 3, lines 9-12: the models and the agent's own networks on N real transitions.
  const TransitionBatch b = p.replay.sample(p.batch, p.rngs.replay);
  p.model.train(b, p.replay, p.rngs.dropout);
  clock.lap(phases.model);
  if (p.rollout.rule().expands_targets()) {
    if (!targets.train) check_target_hook(p.rollout, false, "this agent");
    // STEVE: the rollout from s' only shapes the real batch's targets.
    const torch::Tensor active = b.terminated.logical_not();
    const RolloutResult sim = p.rollout.run(b.next_states, active, p.models, p.rngs.dropout);
    summarize_rollout(sim, active, info);
    record_value_divisor(p.rollout, info);
    const torch::Tensor depth = sim.expansion.depth.masked_select(active);
    info.mean_horizon = depth.numel() ? depth.to(torch::kDouble).mean().item<double>() : 0.0;
    clock.lap(phases.rollout);
    targets.train(b, expanded_targets(b.rewards, b.terminated, sim.expansion, targets.gamma));
    clock.lap(phases.real);
    return info;
  }
  train_real(b);
  clock.lap(phases.real);
  // Lines 13-19: roll out from the sampled s', train on N_rollout simulated transitions.
  learn_from_rollout(p.rollout, b, p.models, p.rollout_samples, p.rngs.dropout, p.rngs.replay, train_simulated, info,
                     &p.replay);
  return info;
}

std::unique_ptr<Rollout> make_agent_rollout(const RolloutOptions& options, std::unique_ptr<Rollout> given) {
  if (given) return given;
  return std::make_unique<Rollout>(options);
}

}  // namespace ar
