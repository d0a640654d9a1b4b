// compare_agents: Dyna-Q or DDPG with every rollout strategy over seeds, with the outputs of
// paper_cartpole (per-run CSVs, aggregate.csv with CIs, summary.md, PNG curves).
//
//   compare_agents --agent dynaq --env CartPole-v1
//   compare_agents --agent dynaq --env Acrobot-v1
//   compare_agents --agent ddpg  --env Pendulum-v1
#include "agents/ddpg.h"
#include "agents/dynaq.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/experiment.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "experiments/cli.h"

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <sstream>

#ifndef AR_RETURNS_PLOT_SCRIPT
#define AR_RETURNS_PLOT_SCRIPT ""
#endif

int main(int argc, char** argv) {
  CLI::App app{"Compares rollout strategies for the Dyna-Q or the DDPG agent."};
  std::string agent_name = "dynaq", env_id, strategies_text = "none,fixed1,fixed3,adaptive,adaptive-unnorm";
  std::string out, log_level = "info", plot_script = AR_RETURNS_PLOT_SCRIPT;
  int64_t seeds = 2, episodes = 0, jobs = 2, particles = 10, max_horizon = 20;
  int64_t model_hidden = ar::ModelLearnerConfig{}.hidden;
  bool no_plots = false;
  app.add_option("--agent", agent_name, "dynaq or ddpg")->capture_default_str()->check(CLI::IsMember({"dynaq", "ddpg"}));
  app.add_option("--env", env_id, "default: CartPole-v1 for dynaq, Pendulum-v1 for ddpg");
  app.add_option("--strategies", strategies_text, "none, fixed<H>, adaptive, adaptive-unnorm")->capture_default_str();
  app.add_option("--seeds", seeds, "seeds per strategy")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--episodes", episodes, "episodes per run (default: 100 dynaq, 60 ddpg; docs/results.md)")->check(CLI::PositiveNumber);
  app.add_option("--jobs", jobs, "runs in parallel")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--particles", particles, "K")->capture_default_str();
  app.add_option("--max-horizon", max_horizon, "cap of adaptive rollouts")->capture_default_str();
  app.add_option("--model-hidden", model_hidden, "hidden width of f and r (the paper's CartPole models: 8)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--out", out, "output folder (default: runs/compare_<agent>_<env>)");
  app.add_option("--plot-script", plot_script, "gnuplot script for the curves")->capture_default_str();
  app.add_flag("--no-plots", no_plots, "skip the PNG curves");
  app.add_option("--log-level", log_level, "spdlog level")->capture_default_str();
  if (const int code = ar::parse_flags(app, argc, argv); code >= 0) return code;
  try {
    ar::configure_logging(log_level);
    ar::configure_threads(1);
    const bool ddpg = agent_name == "ddpg";
    if (env_id.empty()) env_id = ddpg ? "Pendulum-v1" : "CartPole-v1";
    // Budgets from docs/results.md: Dyna-Q learns CartPole and Acrobot within 100 episodes, DDPG
    // reaches about -200 on Pendulum within 60.
    if (episodes == 0) episodes = ddpg ? 60 : 100;
    const std::string env = ar::canonical_env_id(env_id);
    if (ar::make_env(env)->action_space().is_discrete() == ddpg) {
      throw std::invalid_argument("--env " + env + " has " + (ddpg ? "discrete" : "continuous") + " actions; --agent " +
                                  agent_name + " needs " + (ddpg ? "continuous" : "discrete") + " ones");
    }
    if (out.empty()) out = "runs/compare_" + agent_name + "_" + env;
    ar::check_plain_path(out, "--out");
    if (!no_plots && !std::filesystem::exists(plot_script)) {
      throw std::invalid_argument("--plot-script '" + plot_script + "' does not exist; pass it or --no-plots");
    }
    const std::vector<std::string> strategies = ar::parse_strategy_list(strategies_text);
    const auto rollout_for = [&](const std::string& s) {
      ar::RolloutOptions r = ar::rollout_options_from_label(s).particles(particles).max_horizon(max_horizon);
      r.validate();
      return r;
    };
    for (const std::string& s : strategies) rollout_for(s);

    std::ostringstream config;
    config << "agent " << agent_name << "\nenv " << env << "\nepisodes " << episodes << "\nparticles " << particles
           << "\nmax_horizon " << max_horizon << "\n";
    // Written only when it differs from the default, so folders made before the flag existed resume.
    if (model_hidden != ar::ModelLearnerConfig{}.hidden) config << "model_hidden " << model_hidden << "\n";
    ar::claim_output_folder(out, config.str());
    const std::string scale = "Scale: " + std::to_string(seeds) + " seeds x " + std::to_string(episodes) +
                              " episodes per strategy, " + env + ", K = " + std::to_string(particles) + ".";
    spdlog::info("{} on {}; {}", agent_name, env, scale);

    std::vector<ar::RunSpec> specs;
    for (int64_t s = 0; s < seeds; ++s)
      for (const std::string& strategy : strategies) specs.push_back({strategy, static_cast<uint64_t>(s)});
    ar::ComparisonOptions options;
    options.out = out;
    options.jobs = jobs;
    options.episodes = episodes;
    const auto run = [&](const ar::RunSpec& spec, const ar::EpisodeCallback& on_episode) {
      std::unique_ptr<ar::Env> e = ar::make_env(env);
      const ar::RunRngs rngs(spec.seed);
      const ar::LoopOptions loop = ar::LoopOptions().episodes(episodes).env_seed(rngs.env_seed);
      if (ddpg) {
        ar::DdpgConfig c;
        c.rollout = rollout_for(spec.strategy);
        c.model.hidden = model_hidden;
        ar::DdpgAgent agent(c, e->observation_space(), e->action_space(), ar::termination_fn(env), rngs);
        return ar::train(*e, agent, loop, on_episode);
      }
      ar::DynaQConfig c;
      c.rollout = rollout_for(spec.strategy);
      c.model.hidden = model_hidden;
      ar::DynaQAgent agent(c, e->observation_space(), e->action_space(), ar::termination_fn(env), rngs);
      return ar::train(*e, agent, loop, on_episode);
    };
    const auto records = ar::run_comparison(specs, options, run);
    std::printf("%s", ar::write_comparison_outputs(records, strategies, out, agent_name + " on " + env, scale).c_str());
    if (!no_plots) {
      ar::run_gnuplot(plot_script, out);
      spdlog::info("wrote {}/returns.png and {}/horizons.png", out, out);
    }
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  return 0;
}
