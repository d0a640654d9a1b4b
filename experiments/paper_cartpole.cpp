// paper_cartpole: the paper's CartPole experiment (section 5, Figures 1 and 2). V-learning
// (Algorithm 3) with every rollout strategy over S seeds x E episodes, runs in parallel, one
// torch thread each. Writes per-run CSVs, aggregate.csv, summary.md and three PNG figures
// under --out; an interrupted invocation resumes where it stopped.
//
//   paper_cartpole                                  # small default scale (~4 min on 2 cores)
//   paper_cartpole --seeds 20 --episodes 200        # the paper's scale
#include "agents/vlearning.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/experiment.h"
#include "framework/io.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "experiments/cli.h"
#include "experiments/sweep_flags.h"
#include "experiments/vlearning_flags.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

int main(int argc, char** argv) {
  CLI::App app{"The paper's CartPole comparison of rollout strategies with V-learning (Algorithm 3)."};
  std::string strategies_text = "none,fixed1,fixed2,fixed3,fixed5,fixed10,adaptive,adaptive-unnorm";
  std::string env_id = "CartPole-v0", out = "runs/paper_cartpole", log_level = "info";
  std::string plot_script = ar::executable_data_file("plot_paper_cartpole.gp");
  // Small default scale: 2 seeds x 20 episodes took 3 min 49 s on the 2-core machine at commit
  // ac4105b (all 8 strategies, 2 jobs). The paper: --seeds 20 --episodes 200.
  int64_t seeds = 2, episodes = 20, jobs = 2, first_seed = 0;
  bool no_plots = false;
  ar::VLearningConfig c;
  ar::RolloutFlags rf(c.rollout);
  ar::SwitchFlags sw;
  ar::SweepFlags sweep;
  ar::LoopFlags loop_flags;

  app.add_option("--strategies", strategies_text, ar::strategies_help())->capture_default_str();
  app.add_option("--seeds", seeds, "seeds per strategy (paper: 20)")->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  app.add_option("--first-seed", first_seed, "seeds are first-seed .. first-seed + seeds - 1")->capture_default_str()
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 53));
  app.add_option("--episodes", episodes, "episodes per run (paper: 200)")->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{10000000}));
  app.add_option("--env", env_id, "CartPole-v0 (200-step limit, the paper's era) or CartPole-v1 (500)")->capture_default_str();
  app.add_option("--jobs", jobs, "runs in parallel, one torch thread each")->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{256}));
  app.add_option("--out", out, "output folder")->capture_default_str();
  sweep.add(app);
  loop_flags.add(app);
  ar::add_vlearning_flags(app, c, rf, sw, "env steps between refits of f's normalizers (0: never, f sees raw inputs)");
  app.add_option("--plot-script", plot_script, "gnuplot script for the figures")->capture_default_str();
  app.add_flag("--no-plots", no_plots, "skip the PNG figures");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")->capture_default_str();
  if (const int code = ar::parse_flags(app, argc, argv); code >= 0) return code;

  try {
    ar::configure_logging(log_level);
    ar::configure_threads(1);
    spdlog::info("compute: {}", ar::to_string(ar::compute_backends()));
    sw.resolve(app);
    sw.apply(c, rf);
    rf.novelty_reference = loop_flags.novelty_reference;
    // Validate everything before any run starts or any file is written.
    const std::vector<std::string> strategies = ar::parse_strategy_list(strategies_text);
    const auto config_for = [&](const std::string& strategy) {
      ar::VLearningConfig v = c;
      v.rollout = rf.options_for(strategy);
      v.validate();
      return v;
    };
    const std::string canonical_env = ar::canonical_env_id(env_id);
    // Every strategy's agent built once on the env: incompatible envs (continuous actions) and
    // configurations too large for memory fail here, before the folder is touched.
    for (const std::string& s : strategies) {
      std::unique_ptr<ar::Env> env = ar::make_env(canonical_env);
      loop_flags.check(ar::VLearningAgent(config_for(s), env->observation_space(), env->action_space(),
                                    ar::termination_fn(canonical_env), ar::RunRngs(0)));
    }
    const ar::Shard shard = sweep.resolve();
    ar::check_plain_path(out, "--out");
    if (!no_plots) ar::check_plot_prerequisites(plot_script, "--plot-script");
    const std::string scale = "Scale: " + std::to_string(seeds) + " seeds x " + std::to_string(episodes) +
                              " episodes per strategy, " + canonical_env + ", K = " + std::to_string(rf.particles) +
                              ", N = " + std::to_string(c.batch) + ", N_rollout = " + std::to_string(c.rollout_samples) +
                              ", max horizon " + std::to_string(rf.max_horizon) + ", preset " + sw.preset +
                              " (terminal-aware Q " + sw.terminal_aware_q + ", rollout termination " + sw.termination +
                              ", refit every " + std::to_string(sw.refit_dynamics_every) + ", sim update " +
                              sw.sim_update + ").";

    // The folder must hold runs of this configuration only (seed count and strategy list may grow).
    std::ostringstream config;
    config.precision(17);
    config << "env " << canonical_env << "\nepisodes " << episodes << "\nparticles " << rf.particles << "\nmax_horizon "
           << rf.max_horizon << "\nnormalize_every " << rf.normalize_every << "\nnormalize_samples " << rf.normalize_samples
           << "\nmodel_hidden " << c.model_hidden << "\nvalue_hidden " << c.value_hidden << "\nhidden_layers "
           << c.hidden_layers << "\ndropout " << c.dropout << "\nlr " << c.lr << "\nbatch " << c.batch
           << "\nrollout_samples " << c.rollout_samples << "\ngamma " << c.gamma << "\neps " << c.eps_start << " "
           << c.eps_end << " " << c.eps_decay << "\ncapacity " << c.capacity << "\nlearning_starts "
           << c.learning_starts << "\nrefit_dynamics_every " << c.refit_dynamics_every << "\nterminal_aware_q "
           << c.terminal_aware_q << "\nresample " << c.rollout.resample_ << "\n";
    // Written only where they differ from the defaults, so folders made before these existed resume.
    if (ar::canonical_uncertainty(c.uncertainty) != "dropout") config << "uncertainty " << ar::canonical_uncertainty(c.uncertainty) << "\n";
    if (ar::canonical_value_uncertainty(c.value_uncertainty) != "dropout") {
      config << "value_uncertainty " << ar::canonical_value_uncertainty(c.value_uncertainty) << "\n";
    }
    if (rf.normalize_decay != ar::RolloutOptions().normalize_decay_) config << "normalize_decay " << rf.normalize_decay << "\n";
    config << sw.config_lines(/*skip_vlearning=*/true) << loop_flags.config_lines();
    spdlog::info("strategies: {}; {} jobs; output {}{}", strategies_text, jobs, out,
                 shard.whole() ? "" : "; shard " + shard.label());
    ar::SweepOptions options;
    options.comparison.out = out;
    options.comparison.jobs = jobs;
    options.comparison.episodes = episodes;
    options.comparison.evaluations = loop_flags.every > 0;
    options.comparison.shard = shard;
    options.comparison.cost = [&](const ar::RunSpec& spec) { return ar::estimated_run_cost(config_for(spec.strategy).rollout); };
    options.aggregate_only = sweep.aggregate_only;
    options.config_text = config.str();
    options.config_toml = ar::resolved_config(app, ar::joined(sw.config_omissions(), ar::SweepFlags::omissions()));
    options.title = "V-learning on " + canonical_env;
    options.scale = scale + loop_flags.scale_note();
    if (!no_plots) options.plot_script = plot_script;
    const auto run = [&](const ar::RunSpec& spec, const ar::EpisodeCallback& on_episode) {
      std::unique_ptr<ar::Env> env = ar::make_env(canonical_env);
      const ar::RunRngs rngs(spec.seed);
      ar::VLearningAgent agent(config_for(spec.strategy), env->observation_space(), env->action_space(),
                               ar::termination_fn(canonical_env), rngs);
      return loop_flags.run(*env, [&] { return ar::make_env(canonical_env); }, agent, loop_flags.options(episodes, rngs, ar::run_checkpoint_path(out, spec)), on_episode);
    };
    return ar::run_sweep(strategies, first_seed, seeds, options, run);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  return 0;
}
