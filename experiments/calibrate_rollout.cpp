// calibrate_rollout: trains any registered model-based agent over seeds, snapshots it at chosen
// episodes, and measures each snapshot's uncertainty against the true env (framework/calibration.h,
// docs/calibration.md): per model step the true error of the particle mean against f's variance,
// the paper's stop test against an oracle that knows the true error, and V's variance against
// the true return of the greedy policy.
//
//   calibrate_rollout --agent vlearning --env CartPole-v1 --seeds 5 --at 10,25,50,100
//   calibrate_rollout --agent vlearning --uncertainty ensemble:e=5 --out runs/calibrate_ensemble
//
// Resumable: a killed run resumes from its checkpoint (--checkpoint-every) or restarts; snapshots
// already calibrated are not calibrated again.
#include "experiments/agent_flags.h"
#include "experiments/cli.h"
#include "experiments/sweep_flags.h"
#include "framework/calibration.h"
#include "framework/experiment.h"
#include "framework/io.h"
#include "framework/loop.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "models/training.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace ar {
namespace {

namespace fs = std::filesystem;

std::string calibration_file(const std::string& run_dir, int64_t episode, const std::string& part) {
  return (fs::path(run_dir) / ("calibration_ep" + std::to_string(episode) + "_" + part + ".csv")).string();
}

// The marker of a snapshot whose calibration diverged (its message inside).
std::string calibration_failure(const std::string& run_dir, int64_t episode) {
  return (fs::path(run_dir) / ("calibration_ep" + std::to_string(episode) + "_FAILED")).string();
}

const std::vector<std::string> kParts = {"steps", "rows", "pairs", "bins", "summary"};

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

// Concatenates the per-snapshot files of `part` (their first line is the header) into one.
std::string concatenated(const std::vector<std::string>& files) {
  std::string all;
  for (size_t i = 0; i < files.size(); ++i) {
    const std::string text = read_text(files[i]);
    const size_t nl = text.find('\n');
    all += i == 0 ? text : (nl == std::string::npos ? std::string() : text.substr(nl + 1));
  }
  return all;
}

// Rule and oracle horizon counts over every row of every snapshot, per checkpoint episode:
// "episode,horizon,rule,oracle" lines from the rows files.
std::string horizon_histogram(const std::vector<std::string>& rows_files) {
  std::map<std::pair<int64_t, int64_t>, std::pair<int64_t, int64_t>> counts;
  for (const std::string& f : rows_files) {
    std::istringstream in(read_text(f));
    std::string line;
    std::getline(in, line);  // header: seed,episode,row,evaluated,rule_horizon,oracle_horizon,...
    while (std::getline(in, line)) {
      std::vector<std::string> cells;
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
      if (cells.size() < 6) throw std::runtime_error("'" + f + "': malformed line '" + line + "'");
      const int64_t episode = std::stoll(cells[1]);
      ++counts[{episode, std::stoll(cells[4])}].first;
      ++counts[{episode, std::stoll(cells[5])}].second;
    }
  }
  std::string s = "episode,horizon,rule,oracle\n";
  for (const auto& [key, c] : counts) {
    s += std::to_string(key.first) + "," + std::to_string(key.second) + "," + std::to_string(c.first) + "," +
         std::to_string(c.second) + "\n";
  }
  return s;
}

}  // namespace

int calibrate_rollout_main(int argc, char** argv) {
  CLI::App app{"Measures a model-based agent's uncertainty against the true env at chosen episodes (docs/calibration.md)."};
  std::string strategy = "adaptive", out, log_level = "info", plot_script = executable_data_file("plot_calibration.gp");
  int64_t seeds = 5, first_seed = 0, episodes = 100, jobs = 2;
  std::vector<int64_t> at = {10, 25, 50, 100};
  bool no_plots = false;
  AgentFlags af;
  af.agent_label = "vlearning";
  CalibrationOptions copt;
  SweepFlags sweep;
  LoopFlags loop_flags;
  af.add_agent(app);
  app.add_option("--strategy", strategy, "the rollout strategy the agent trains with (one label)")->capture_default_str();
  af.add_uncertainty(app);
  app.add_option("--seeds", seeds, "seeds")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  app.add_option("--first-seed", first_seed, "seeds are first-seed .. first-seed + seeds - 1")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 53));
  app.add_option("--episodes", episodes, "training episodes per run")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{10000000}));
  app.add_option("--at", at, "comma-separated episode counts after which the agent is snapshotted and calibrated")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--jobs", jobs, "runs in parallel")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{256}));
  af.add_model(app);
  app.add_option("--starts", copt.starts_, "M start states from the replay")->capture_default_str();
  app.add_option("--horizon", copt.horizon_, "H model steps per calibration rollout")->capture_default_str();
  app.add_option("--calibration-particles", copt.particles_, "K of the calibration rollouts (0: --particles)")->capture_default_str();
  app.add_option("--threshold", copt.threshold_, "c of the adaptive test u > c w")->capture_default_str();
  app.add_option("--normalizer", copt.normalizer_, "replay, replay-rownoise or none")->capture_default_str();
  app.add_option("--return-steps", copt.return_steps_, "cap of the true greedy returns")->capture_default_str();
  app.add_option("--bootstrap", copt.bootstrap_, "bootstrap resamples of the rank correlations' intervals")->capture_default_str();
  bool no_resample = false;
  app.add_flag("--no-resample", no_resample,
               "calibration rollouts keep every particle on its own trajectory (no resampling from N(mean, var) "
               "after each step, which the agents' rollouts do)");
  app.add_option("--out", out, "output folder (default: runs/calibrate_<agent>_<env>)");
  sweep.add(app);
  loop_flags.add(app);
  app.add_option("--plot-script", plot_script, "gnuplot script for the figures")->capture_default_str();
  app.add_flag("--no-plots", no_plots, "skip the PNG figures");
  app.add_option("--log-level", log_level, "spdlog level")->capture_default_str();
  af.add_switches(app);
  add_list_rules_flag(app);
  if (const int code = parse_flags(app, argc, argv); code >= 0) return code;
  try {
    configure_logging(log_level);
    configure_threads(1);
    af.resolve(app);
    copt.resample_ = !no_resample;
    copt.validate();
    const std::string label = af.rollout_for(strategy).label();
    if (out.empty()) out = "runs/calibrate_" + af.agent_name + "_" + af.env;
    const Shard shard = sweep.resolve();
    check_plain_path(out, "--out");
    if (!no_plots) check_plot_prerequisites(plot_script, "--plot-script");
    std::sort(at.begin(), at.end());
    // Checked before anything is written: the snapshot episodes, and an agent that snapshots and
    // has models.
    LoopOptions().episodes(episodes).snapshots(at, "x").validate();
    {
      std::unique_ptr<Env> e = make_env(af.env);
      std::unique_ptr<Agent> a = af.make_agent(label, *e, RunRngs(0));
      loop_flags.check(*a);
      if (!a->can_checkpoint() || !a->model_access().available()) {
        throw std::invalid_argument("--agent " + af.agent + " has no snapshots or no models (Agent::serialize, "
                                    "Agent::model_access); expected a model-based agent such as vlearning, dynaq or ddpg");
      }
    }

    std::string at_text;
    for (const int64_t n : at) at_text += (at_text.empty() ? "" : ",") + std::to_string(n);
    std::ostringstream config;
    config << "agent " << af.agent << "\nenv " << af.env << "\nepisodes " << episodes << "\n" << af.config_lines()
           << loop_flags.config_lines() << "calibration at " << at_text << "\ncalibration starts " << copt.starts_ << " horizon " << copt.horizon_ << " particles " << copt.particles_
           << " threshold " << copt.threshold_ << " normalizer " << copt.normalizer_ << " return_steps "
           << copt.return_steps_ << " bootstrap " << copt.bootstrap_ << (copt.resample_ ? "" : " no-resample") << "\n";
    spdlog::info("calibrating {} ({}) on {} at episodes {}", af.agent, label, af.env, at_text);

    SweepOptions options;
    options.comparison.out = out;
    options.comparison.jobs = jobs;
    options.comparison.episodes = episodes;
    options.comparison.evaluations = loop_flags.every > 0;
    options.comparison.shard = shard;
    options.comparison.cost = [&](const RunSpec& spec) { return estimated_run_cost(af.rollout_for(spec.strategy)); };
    options.aggregate_only = sweep.aggregate_only;
    options.config_text = config.str();
    options.config_toml = resolved_config(app, joined(af.sw.config_omissions(), SweepFlags::omissions()));
    options.title = "calibration of " + af.agent + " on " + af.env;
    options.scale = "Scale: " + std::to_string(seeds) + " seeds x " + std::to_string(episodes) + " episodes, " +
                    af.scale_text() + "." + loop_flags.scale_note();
    const auto run = [&](const RunSpec& spec, const EpisodeCallback& on_episode) {
      const std::string dir = run_folder(out, spec);
      std::unique_ptr<Env> e = make_env(af.env);
      const RunRngs rngs(spec.seed);
      std::unique_ptr<Agent> a = af.make_agent(spec.strategy, *e, rngs);
      LoopOptions lo = loop_flags.options(episodes, rngs, run_checkpoint_path(out, spec)).snapshots(at, dir);
      RunResult result = loop_flags.run(*e, [&] { return make_env(af.env); }, *a, lo, on_episode);
      // A run the sweep stopped early has no late snapshots; it is not complete either.
      if (static_cast<int64_t>(result.episodes.size()) != episodes) return result;
      for (const int64_t n : at) {
        // The summary is written last: it marks a complete calibration (FAILED a diverged one).
        if (fs::exists(calibration_file(dir, n, "summary")) || fs::exists(calibration_failure(dir, n))) continue;
        std::unique_ptr<Agent> snapshot = af.make_agent(spec.strategy, *e, rngs);
        load_agent(*snapshot, snapshot_path(dir, n));
        at::Generator gen = make_generator(derive_seed(spec.seed, RngStream::kAnalysis) + static_cast<uint64_t>(n));
        CalibrationResult r;
        try {
          r = calibrate(snapshot->model_access(), [&] { return make_env(af.env); }, copt, gen);
        } catch (const DivergenceError& err) {
          // The snapshot's models diverge over the fixed horizon (the agent's own rollouts may
          // stop before): a result of this snapshot, not a failure of the training run.
          write_file_atomic(calibration_failure(dir, n), std::string(err.what()) + "\n");
          spdlog::warn("seed {} episode {}: calibration diverged: {}", spec.seed, n, err.what());
          continue;
        }
        const std::string keys = std::to_string(spec.seed) + "," + std::to_string(n);
        write_file_atomic(calibration_file(dir, n, "steps"), calibration_steps_csv(r, "seed,episode", keys));
        write_file_atomic(calibration_file(dir, n, "rows"), calibration_rows_csv(r, "seed,episode", keys));
        write_file_atomic(calibration_file(dir, n, "pairs"), calibration_pairs_csv(r, "seed,episode", keys));
        write_file_atomic(calibration_file(dir, n, "bins"), calibration_bins_csv(r, "seed,episode", keys));
        write_file_atomic(calibration_file(dir, n, "summary"), calibration_summary_csv(r, "seed,episode", keys));
        spdlog::info("seed {} episode {}: calibrated {} start states over {} steps", spec.seed, n, r.rows.size(), r.steps.size());
      }
      return result;
    };
    const int code = run_sweep({label}, first_seed, seeds, options, run);
    // Exit 1 (some training runs diverged, or --aggregate-only found some missing): the tables
    // still gather the complete ones.
    if ((code != 0 && code != 1) || !shard.whole()) return code;

    // The sweep's calibration tables: every complete snapshot's files concatenated, and the
    // horizon counts; diverged and missing snapshots are listed.
    std::map<std::string, std::vector<std::string>> files;
    for (int64_t s = first_seed; s < first_seed + seeds; ++s) {
      const std::string dir = run_folder(out, RunSpec{label, static_cast<uint64_t>(s)});
      for (const int64_t n : at) {
        if (fs::exists(calibration_failure(dir, n))) {
          spdlog::warn("seed {} episode {}: calibration diverged ({}); left out of the tables", s, n, calibration_failure(dir, n));
        } else if (!fs::exists(calibration_file(dir, n, "summary"))) {
          spdlog::warn("seed {} episode {}: no calibration (its run did not complete); left out of the tables", s, n);
        } else {
          for (const std::string& part : kParts) files[part].push_back(calibration_file(dir, n, part));
        }
      }
    }
    if (files.empty()) {
      spdlog::error("no complete calibration in {}", out);
      return code == 0 ? 1 : code;
    }
    for (const std::string& part : kParts) {
      write_file_atomic((fs::path(out) / ("calibration_" + part + ".csv")).string(), concatenated(files[part]));
    }
    write_file_atomic((fs::path(out) / "calibration_horizons.csv").string(), horizon_histogram(files["rows"]));
    if (!no_plots) run_gnuplot(plot_script, out);
    spdlog::info("calibration tables in {}/calibration_*.csv", out);
    return code;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  return 0;
}

}  // namespace ar

int main(int argc, char** argv) { return ar::calibrate_rollout_main(argc, argv); }
