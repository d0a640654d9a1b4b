// bench_cost_curves: how the cost of one V-learning step grows with the work it is given. From a
// base point (K = 10 particles, V 256 wide, N = 32 start states, fixed horizon H = 5, f with MC
// dropout: E = 1) it sweeps one dimension at a time: K, V's hidden width, N, H and f's ensemble
// size E (E >= 2 is `--uncertainty ensemble:e=E`). At every point it builds an agent on
// CartPole-v1, runs --warm-steps env steps from seed 0 (so the replay, models and normalizers are
// those of a run in progress), then times
//   - the learning step (VLearningAgent::update: f and r, V on the real batch, the rollout, V on
//     the simulated batch), and
//   - the rollout alone (Rollout::run from N replay states, the rule's own K particles; with the
//     steps it ran, its longest row's horizon),
// each as the median over --repeats of the mean time of the calls made in --min-time seconds,
// with the matmul FLOPs of each, nominal (ar::mlp_flop_counter: K dense passes per MC-dropout
// expectation) and executed (ar::mlp_executed_flop_counter: what the code really multiplies),
// and the achieved GFLOP/s of both; the executed rate is the one that compares with the GEMM
// ceiling (a 1024^3 float32 torch::mm, one thread), measured in the same run before the sweep
// and after it. Output: one CSV row per point (--out, written atomically), and on stdout a
// markdown table per dimension with the log-log slopes of time and of FLOPs against the swept
// value (1 = linear growth). experiments/plot_cost_curves.gp draws the PNG.
//
//   bench_cost_curves --out runs/cost_curves.csv
//   bench_cost_curves --rule random-stop:mean=1.31 --horizons 20 --out F.csv   # another rule, cap 20
//   bench_cost_curves --particles 5 --widths 64 --batches 32 --horizons 1 --ensembles 1
//       --repeats 1 --min-time 0 --warm-steps 40 --out /tmp/c.csv      # smoke (one line)
#include "agents/vlearning.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/io.h"
#include "framework/loop.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "models/mlp.h"
#include "experiments/cli.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

namespace {

/// One point of the sweep.
struct Point {
  int64_t particles = 10, value_hidden = 256, batch = 32, horizon = 5, ensemble = 1;
  bool operator<(const Point& o) const {
    return std::tie(particles, value_hidden, batch, horizon, ensemble) <
           std::tie(o.particles, o.value_hidden, o.batch, o.horizon, o.ensemble);
  }
};

/// What was measured at one point.
/// Times in ms per call; FLOPs in MFLOP per call, nominal (ar::mlp_flop_counter) and executed
/// (ar::mlp_executed_flop_counter); MFLOP per ms is GFLOP/s.
struct Cost {
  double learn_ms = 0, learn_mflop = 0, learn_exec_mflop = 0;
  double rollout_ms = 0, rollout_mflop = 0, rollout_exec_mflop = 0, simulated_per_rollout = 0;
  double steps_per_rollout = 0;  ///< rollout steps run (the longest row's horizon), mean over rollouts
};

/// Timing of a repeated call: median over `repeats` of the mean seconds per call, the calls of a
/// repeat made until `min_time` seconds have passed (at least 2), and the nominal and executed
/// FLOPs per call.
struct Timing {
  double seconds = 0, flops = 0, executed_flops = 0;
};

Timing time_calls(const std::function<void()>& call, int64_t repeats, double min_time) {
  std::vector<double> per_call;
  double flops = 0, executed = 0;
  int64_t calls = 0;
  for (int64_t r = 0; r < repeats; ++r) {
    const int64_t flop_start = ar::mlp_flop_counter(), executed_start = ar::mlp_executed_flop_counter();
    const auto start = std::chrono::steady_clock::now();
    int64_t n = 0;
    double elapsed = 0;
    do {
      call();
      ++n;
      elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    } while (n < 2 || elapsed < min_time);
    per_call.push_back(elapsed / static_cast<double>(n));
    flops += static_cast<double>(ar::mlp_flop_counter() - flop_start);
    executed += static_cast<double>(ar::mlp_executed_flop_counter() - executed_start);
    calls += n;
  }
  std::sort(per_call.begin(), per_call.end());
  const size_t m = per_call.size();
  const double median = m % 2 == 1 ? per_call[m / 2] : 0.5 * (per_call[m / 2 - 1] + per_call[m / 2]);
  return {median, flops / static_cast<double>(calls), executed / static_cast<double>(calls)};
}

/// One core's float32 GEMM rate, GFLOP/s: median of `repeats` timings of a 1024^3 torch::mm.
double gemm_ceiling(int64_t repeats, double min_time) {
  constexpr int64_t n = 1024;
  at::Generator g = ar::make_generator(5);
  const torch::Tensor a = torch::randn({n, n}, g), b = torch::randn({n, n}, g);
  torch::Tensor c = torch::empty({n, n});
  const Timing t = time_calls([&] { torch::mm_out(c, a, b); }, repeats, std::max(min_time, 0.05));
  return 2.0 * n * n * n / t.seconds / 1e9;
}

/// The agent configuration of a point (validated). `rule`: "fixed" (the point's H), or any
/// strategy label, whose cap is then the point's H (--rule).
ar::VLearningConfig config_of(const Point& p, const std::string& rule) {
  ar::VLearningConfig c;
  c.value_hidden = p.value_hidden;
  c.batch = p.batch;
  c.uncertainty = p.ensemble == 1 ? "dropout" : "ensemble:e=" + std::to_string(p.ensemble);
  c.rollout = rule == "fixed"
                  ? ar::RolloutOptions().strategy("fixed" + std::to_string(p.horizon)).particles(p.particles)
                  : ar::rollout_options_from_label(rule).particles(p.particles).max_horizon(p.horizon);
  c.validate();
  return c;
}

Cost measure(const Point& p, const std::string& rule, int64_t warm_steps, int64_t repeats, double min_time) {
  std::unique_ptr<ar::Env> env = ar::make_env("CartPole-v1");
  const ar::VLearningConfig c = config_of(p, rule);
  const ar::RunRngs rngs(0);
  ar::VLearningAgent agent(c, env->observation_space(), env->action_space(), ar::termination_fn("CartPole-v1"), rngs);
  // Learning starts at max(learning_starts, N) transitions: warm up past it.
  const int64_t warm = std::max(warm_steps, p.batch + 8);
  ar::train(*env, agent, ar::LoopOptions().episodes(1 << 30).max_steps(warm).env_seed(rngs.env_seed));

  Cost cost;
  const Timing learn = time_calls([&] { agent.update(); }, repeats, min_time);
  cost.learn_ms = learn.seconds * 1e3;
  cost.learn_mflop = learn.flops / 1e6;
  cost.learn_exec_mflop = learn.executed_flops / 1e6;

  at::Generator g = ar::make_generator(3);
  const ar::TransitionBatch batch = agent.replay().sample(p.batch, g);
  const torch::Tensor active = batch.terminated.logical_not();
  int64_t simulated = 0, rollouts = 0, steps = 0;
  const Timing roll = time_calls(
      [&] {
        const ar::RolloutResult r = agent.rollout().run(batch.next_states, active, agent.rollout_models(), g);
        simulated += r.size();
        steps += r.model_error.defined() ? r.model_error.size(0) : 0;
        ++rollouts;
      },
      repeats, min_time);
  cost.rollout_ms = roll.seconds * 1e3;
  cost.rollout_mflop = roll.flops / 1e6;
  cost.rollout_exec_mflop = roll.executed_flops / 1e6;
  cost.simulated_per_rollout = static_cast<double>(simulated) / static_cast<double>(rollouts);
  cost.steps_per_rollout = static_cast<double>(steps) / static_cast<double>(rollouts);
  return cost;
}

/// Least-squares slope of log(y) on log(x) (NaN with fewer than two distinct x).
double log_slope(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = x.size();
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mx += std::log(x[i]), my += std::log(y[i]);
  mx /= static_cast<double>(n), my /= static_cast<double>(n);
  double sxy = 0, sxx = 0;
  for (size_t i = 0; i < n; ++i) {
    sxy += (std::log(x[i]) - mx) * (std::log(y[i]) - my);
    sxx += (std::log(x[i]) - mx) * (std::log(x[i]) - mx);
  }
  return sxx > 0 ? sxy / sxx : std::nan("");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Cost of a V-learning step as K, V's width, N, H and E grow: one CSV row per point."};
  std::vector<int64_t> particles{5, 10, 20, 50, 100}, widths{64, 128, 256, 512, 1024}, batches{32, 64, 128, 256, 512},
      horizons{1, 2, 5, 10, 20}, ensembles{1, 2, 5, 10};
  int64_t repeats = 5, warm_steps = 300;
  double min_time = 0.3;
  std::string out, log_level = "warn", rule = "fixed";
  app.add_option("--particles", particles, "K values (base 10)")->delimiter(',')->capture_default_str()
      ->check(CLI::Range(int64_t{2}, int64_t{1000}));
  app.add_option("--widths", widths, "V hidden widths (base 256)")->delimiter(',')->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{8192}));
  app.add_option("--batches", batches, "N start states = real minibatch (base 32)")->delimiter(',')->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{100000}));
  app.add_option("--horizons", horizons, "fixed horizons H (base 5)")->delimiter(',')->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1000}));
  app.add_option("--ensembles", ensembles, "f's ensemble sizes E; 1 = MC dropout (base 1)")->delimiter(',')
      ->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{64}));
  app.add_option("--repeats", repeats, "timed repeats per point (median)")->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1000}));
  app.add_option("--min-time", min_time, "seconds of calls per repeat (at least 2 calls)")->capture_default_str()
      ->check(CLI::Range(0.0, 600.0));
  app.add_option("--warm-steps", warm_steps, "env steps before timing (at least N + 8)")->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  app.add_option("--rule", rule,
                 "fixed (each point's H), or a strategy label (adaptive, random-stop:mean=1.31, ...) capped at the point's H")
      ->capture_default_str();
  app.add_option("--out", out, "CSV file to write (required)")->required();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")->capture_default_str();
  if (const int code = ar::parse_flags(app, argc, argv); code >= 0) return code;

  try {
    ar::configure_logging(log_level);
    ar::configure_threads(1);
    const std::filesystem::path parent = std::filesystem::absolute(out).parent_path();
    if (!std::filesystem::is_directory(parent)) {
      throw std::invalid_argument("--out '" + out + "': the folder " + parent.string() + " does not exist");
    }

    struct Row {
      std::string dimension;
      int64_t value;
      Point point;
    };
    std::vector<Row> rows;
    for (const int64_t v : particles) rows.push_back({"particles", v, [&] { Point p; p.particles = v; return p; }()});
    for (const int64_t v : widths) rows.push_back({"value_hidden", v, [&] { Point p; p.value_hidden = v; return p; }()});
    for (const int64_t v : batches) rows.push_back({"batch", v, [&] { Point p; p.batch = v; return p; }()});
    for (const int64_t v : horizons) rows.push_back({"horizon", v, [&] { Point p; p.horizon = v; return p; }()});
    for (const int64_t v : ensembles) rows.push_back({"ensemble", v, [&] { Point p; p.ensemble = v; return p; }()});

    // Every point's configuration is checked before anything is timed.
    for (const Row& r : rows) (void)config_of(r.point, rule);
    const double ceiling_before = gemm_ceiling(repeats, min_time);
    std::map<Point, Cost> done;  // the base point recurs in every sweep: measured once
    for (const Row& r : rows) {
      if (done.count(r.point)) continue;
      spdlog::info("measuring {} = {}", r.dimension, r.value);
      done[r.point] = measure(r.point, rule, warm_steps, repeats, min_time);
    }
    const double ceiling_after = gemm_ceiling(repeats, min_time);
    const double ceiling = std::max(ceiling_before, ceiling_after);

    std::ostringstream csv;
    csv.precision(6);
    csv << "dimension,value,particles,value_hidden,batch,horizon,ensemble,learn_ms,learn_mflop,learn_gflops,rollout_ms,"
           "rollout_mflop,rollout_gflops,rollout_exec_gflops_of_ceiling,simulated_per_rollout,gemm_gflops,"
           "learn_exec_mflop,learn_exec_gflops,rollout_exec_mflop,rollout_exec_gflops,steps_per_rollout,rule\n";
    for (const Row& r : rows) {
      const Cost& c = done.at(r.point);
      const Point& p = r.point;
      csv << r.dimension << ',' << r.value << ',' << p.particles << ',' << p.value_hidden << ',' << p.batch << ','
          << p.horizon << ',' << p.ensemble << ',' << c.learn_ms << ',' << c.learn_mflop << ','
          << c.learn_mflop / c.learn_ms << ',' << c.rollout_ms << ',' << c.rollout_mflop << ','
          << c.rollout_mflop / c.rollout_ms << ',' << c.rollout_exec_mflop / c.rollout_ms / ceiling << ','
          << c.simulated_per_rollout << ',' << ceiling << ',' << c.learn_exec_mflop << ','
          << c.learn_exec_mflop / c.learn_ms << ',' << c.rollout_exec_mflop << ',' << c.rollout_exec_mflop / c.rollout_ms
          << ',' << c.steps_per_rollout << ',' << rule << '\n';
    }
    ar::write_file_atomic(out, csv.str());

    std::printf("GEMM ceiling (1024^3 torch::mm, one thread): %.1f GFLOP/s before the sweep, %.1f after\n\n",
                ceiling_before, ceiling_after);
    std::printf("| dimension | values | slope of learn time | of its nominal FLOPs | of its executed FLOPs | slope of rollout "
                "time | of its executed FLOPs | rollout executed GFLOP/s at the last value (of ceiling) |\n");
    std::printf("|---|---|---|---|---|---|---|---|\n");
    for (const char* dim : {"particles", "value_hidden", "batch", "horizon", "ensemble"}) {
      std::vector<double> x, lt, lf, le, rt, re;
      std::string values;
      double last_rate = 0;
      for (const Row& r : rows) {
        if (r.dimension != dim) continue;
        const Cost& c = done.at(r.point);
        x.push_back(static_cast<double>(r.value));
        lt.push_back(c.learn_ms), lf.push_back(c.learn_mflop), le.push_back(c.learn_exec_mflop);
        rt.push_back(c.rollout_ms), re.push_back(c.rollout_exec_mflop);
        values += (values.empty() ? "" : ",") + std::to_string(r.value);
        last_rate = c.rollout_exec_mflop / c.rollout_ms;
      }
      if (x.empty()) continue;
      std::printf("| %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f (%.0f%%) |\n", dim, values.c_str(),
                  log_slope(x, lt), log_slope(x, lf), log_slope(x, le), log_slope(x, rt), log_slope(x, re), last_rate,
                  100.0 * last_rate / ceiling);
    }
    std::printf("\nwritten: %s\n", out.c_str());
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  return 0;
}
