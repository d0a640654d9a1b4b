// compare_agents: any registered agent (vlearning, dynaq, ddpg, or a user's own) with every
// rollout strategy over seeds, with the outputs of paper_cartpole (per-run CSVs, aggregate.csv
// with CIs, summary.md, PNG curves).
#include "experiments/compare_agents_main.h"

#include "agents/model_learner.h"
#include "agents/registry.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/experiment.h"
#include "framework/io.h"
#include "framework/particles.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "experiments/agent_flags.h"
#include "experiments/cli.h"
#include "experiments/sweep_flags.h"
#include "experiments/vlearning_flags.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <sstream>

namespace ar {

int compare_agents_main(int argc, char** argv) {
  CLI::App app{"Compares rollout strategies for any registered agent (vlearning, dynaq, ddpg, or your own)."};
  std::string strategies_text = "none,fixed1,fixed3,adaptive,adaptive-unnorm";
  std::string out, log_level = "info", plot_script = executable_data_file("plot_returns.gp");
  int64_t seeds = 2, first_seed = 0, episodes = 0, jobs = 2;
  bool no_plots = false;
  AgentFlags af;
  SweepFlags sweep;
  LoopFlags loop_flags;
  af.add_agent(app);
  app.add_option("--strategies", strategies_text, strategies_help())->capture_default_str();
  af.add_uncertainty(app);
  app.add_option("--seeds", seeds, "seeds per strategy")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  app.add_option("--first-seed", first_seed, "seeds are first-seed .. first-seed + seeds - 1")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 53));
  app.add_option("--episodes", episodes, "episodes per run (default: 100, 60 for ddpg; docs/results.md)")
      ->check(CLI::Range(int64_t{1}, int64_t{10000000}));
  app.add_option("--jobs", jobs, "runs in parallel")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{256}));
  af.add_model(app);
  app.add_option("--out", out, "output folder (default: runs/compare_<agent>_<env>)");
  sweep.add(app);
  loop_flags.add(app);
  app.add_option("--plot-script", plot_script, "gnuplot script for the curves")->capture_default_str();
  app.add_flag("--no-plots", no_plots, "skip the PNG curves");
  app.add_option("--log-level", log_level, "spdlog level")->capture_default_str();
  af.add_switches(app);
  add_list_rules_flag(app);
  if (const int code = parse_flags(app, argc, argv); code >= 0) return code;
  try {
    configure_logging(log_level);
    configure_threads(1);
    spdlog::info("compute: {}", to_string(compute_backends()));
    af.resolve(app);
    af.novelty_reference = loop_flags.novelty_reference;
    const std::string& agent = af.agent;
    const std::string& agent_name = af.agent_name;
    const std::string& env = af.env;
    const bool ddpg = agent_name == "ddpg";
    // Budgets from docs/results.md: Dyna-Q learns CartPole and Acrobot within 100 episodes, DDPG
    // reaches about -200 on Pendulum within 60.
    if (episodes == 0) episodes = ddpg ? 60 : 100;
    if (out.empty()) out = "runs/compare_" + agent_name + "_" + env;
    const Shard shard = sweep.resolve();
    check_plain_path(out, "--out");
    if (!no_plots) check_plot_prerequisites(plot_script, "--plot-script");
    const std::vector<std::string> strategies = parse_strategy_list(strategies_text);
    // Every agent, strategy and value is checked before anything is written: build each once.
    for (const std::string& s : strategies) {
      std::unique_ptr<Env> e = make_env(env);
      loop_flags.check(*af.make_agent(s, *e, RunRngs(0)));
    }

    std::ostringstream config;
    // Written only where they differ from the defaults, so folders made before these existed resume.
    config << "agent " << agent << "\nenv " << env << "\nepisodes " << episodes << "\n"
           << af.config_lines() << loop_flags.config_lines();
    const std::string scale = "Scale: " + std::to_string(seeds) + " seeds x " + std::to_string(episodes) +
                              " episodes per strategy, " + af.scale_text() + ".";
    spdlog::info("{} on {}", agent, env);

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
    options.title = agent + " on " + env;
    options.scale = scale + loop_flags.scale_note();
    if (!no_plots) options.plot_script = plot_script;
    const auto run = [&](const RunSpec& spec, const EpisodeCallback& on_episode) {
      std::unique_ptr<Env> e = make_env(env);
      const RunRngs rngs(spec.seed);
      std::unique_ptr<Agent> a = af.make_agent(spec.strategy, *e, rngs);
      return loop_flags.run(*e, [&] { return make_env(env); }, *a, loop_flags.options(episodes, rngs, ar::run_checkpoint_path(out, spec)), on_episode);
    };
    return run_sweep(strategies, first_seed, seeds, options, run);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  return 0;
}

}  // namespace ar
