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
  std::string agent_label = "dynaq", env_id, strategies_text = "none,fixed1,fixed3,adaptive,adaptive-unnorm";
  std::string out, log_level = "info", plot_script = executable_data_file("plot_returns.gp"), uncertainty = "dropout",
              value_uncertainty = "dropout";
  int64_t seeds = 2, first_seed = 0, episodes = 0, jobs = 2, particles = 10, max_horizon = 20;
  const int64_t default_hidden = ModelLearnerConfig{}.hidden;
  int64_t model_hidden = default_hidden;
  bool no_plots = false;
  SwitchFlags sw;
  SweepFlags sweep;
  LoopFlags loop_flags;
  sw.terminal_aware_q = "";  // the agent's own unless given (V-learning's only)
  std::string agents_help = "agent label name[:key=value]...; registered:\n" + agent_registry().describe();
  app.add_option("--agent", agent_label, agents_help)->capture_default_str();
  app.add_option("--env", env_id, "default: CartPole-v1 for discrete-action agents, Pendulum-v1 for ddpg");
  app.add_option("--strategies", strategies_text, strategies_help())->capture_default_str();
  app.add_option("--value-uncertainty", value_uncertainty,
                 "V's, Q's or the critic's uncertainty source: dropout or ensemble[:e=5][:boot=1]")
      ->capture_default_str();
  app.add_option("--uncertainty", uncertainty, "f's uncertainty source: dropout or ensemble[:e=5][:ts=inf|1]")
      ->capture_default_str();
  app.add_option("--seeds", seeds, "seeds per strategy")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  app.add_option("--first-seed", first_seed, "seeds are first-seed .. first-seed + seeds - 1")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 53));
  app.add_option("--episodes", episodes, "episodes per run (default: 100, 60 for ddpg; docs/results.md)")
      ->check(CLI::Range(int64_t{1}, int64_t{10000000}));
  app.add_option("--jobs", jobs, "runs in parallel")->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{256}));
  app.add_option("--particles", particles, "K")->capture_default_str();
  app.add_option("--max-horizon", max_horizon, "default cap of rules with a cap key")->capture_default_str();
  app.add_option("--model-hidden", model_hidden, "hidden width of f and r (the paper's CartPole models: 8)")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{4096}));
  app.add_option("--out", out, "output folder (default: runs/compare_<agent>_<env>)");
  sweep.add(app);
  loop_flags.add(app);
  app.add_option("--plot-script", plot_script, "gnuplot script for the curves")->capture_default_str();
  app.add_flag("--no-plots", no_plots, "skip the PNG curves");
  app.add_option("--log-level", log_level, "spdlog level")->capture_default_str();
  sw.add(app, "env steps between refits of f's normalizers (0: never, f sees raw inputs)");
  add_list_rules_flag(app);
  if (const int code = parse_flags(app, argc, argv); code >= 0) return code;
  try {
    configure_logging(log_level);
    configure_threads(1);
    const std::string agent_name = agent_registry().params(agent_label).name();
    sw.resolve(app, agent_name == "vlearning");
    // terminal_aware_q is V-learning's (its Q is built from V): the flag, or the preset, becomes
    // its label key unless the label gives the key itself (then the label wins over the preset).
    const bool taq_flag = app.count("--terminal-aware-q") > 0;
    if (agent_name == "vlearning" && agent_registry().params(agent_label).given("terminal_aware_q")) {
      if (taq_flag) {
        throw std::invalid_argument("--terminal-aware-q " + sw.terminal_aware_q + " and the agent key terminal_aware_q of '" +
                                    agent_label + "' are both given; expected one of them");
      }
    } else if (agent_name == "vlearning" && sw.terminal_aware_q == "off") {
      agent_label += ":terminal_aware_q=0";
    } else if (agent_name != "vlearning" && taq_flag) {
      throw std::invalid_argument("--terminal-aware-q is V-learning's (Q built from V); agent '" + agent_name +
                                  "' learns its Q or critic directly; expected --agent vlearning");
    }
    const std::string agent = canonical_agent(agent_label);
    const bool ddpg = agent_name == "ddpg";
    if (env_id.empty()) env_id = ddpg ? "Pendulum-v1" : "CartPole-v1";
    // Budgets from docs/results.md: Dyna-Q learns CartPole and Acrobot within 100 episodes, DDPG
    // reaches about -200 on Pendulum within 60.
    if (episodes == 0) episodes = ddpg ? 60 : 100;
    const std::string env = canonical_env_id(env_id);
    if ((agent_name == "ddpg" || agent_name == "dynaq" || agent_name == "vlearning") &&
        make_env(env)->action_space().is_discrete() == ddpg) {
      throw std::invalid_argument("--env " + env + " has " + (ddpg ? "discrete" : "continuous") + " actions; --agent " +
                                  agent_name + " needs " + (ddpg ? "continuous" : "discrete") + " ones");
    }
    if (out.empty()) out = "runs/compare_" + agent_name + "_" + env;
    const Shard shard = sweep.resolve();
    check_plain_path(out, "--out");
    if (!no_plots) check_plot_prerequisites(plot_script, "--plot-script");
    const std::string uncertainty_label = canonical_uncertainty(uncertainty);
    const std::string value_label = canonical_value_uncertainty(value_uncertainty);
    const std::vector<std::string> strategies = parse_strategy_list(strategies_text);
    const auto rollout_for = [&](const std::string& s) {
      RolloutOptions r = RolloutOptions()
                             .strategy(s)
                             .particles(particles)
                             .max_horizon(max_horizon)
                             .termination(sw.termination)
                             .sim_update(sw.sim_update);
      r.validate();
      return r;
    };
    const auto make_agent = [&](const std::string& strategy, const Env& e, const RunRngs& rngs) {
      AgentContext c{e.observation_space(), e.action_space(), termination_fn(env), rngs, rollout_for(strategy),
                     uncertainty_label, model_hidden, value_label, sw.refit_dynamics_every};
      return agent_registry().make(agent, c);
    };
    // Every agent, strategy and value is checked before anything is written: build each once.
    for (const std::string& s : strategies) {
      std::unique_ptr<Env> e = make_env(env);
      loop_flags.check(*make_agent(s, *e, RunRngs(0)));
    }

    std::ostringstream config;
    // Written only where they differ from the defaults, so folders made before these existed resume.
    config << "agent " << agent << "\nenv " << env << "\nepisodes " << episodes
           << "\nparticles " << particles << "\nmax_horizon " << max_horizon << "\n";
    if (model_hidden != default_hidden) config << "model_hidden " << model_hidden << "\n";
    if (uncertainty_label != "dropout") config << "uncertainty " << uncertainty_label << "\n";
    if (value_label != "dropout") config << "value_uncertainty " << value_label << "\n";
    config << sw.config_lines(/*skip_vlearning=*/false) << loop_flags.config_lines();
    const std::string scale = "Scale: " + std::to_string(seeds) + " seeds x " + std::to_string(episodes) +
                              " episodes per strategy, " + env + ", K = " + std::to_string(particles) +
                              ", uncertainty " + uncertainty_label + ", value uncertainty " + value_label +
                              ", preset " + sw.preset + " (rollout termination " + sw.termination + ", refit every " +
                              std::to_string(sw.refit_dynamics_every) + ", sim update " + sw.sim_update + ").";
    spdlog::info("{} on {}", agent, env);

    SweepOptions options;
    options.comparison.out = out;
    options.comparison.jobs = jobs;
    options.comparison.episodes = episodes;
    options.comparison.evaluations = loop_flags.every > 0;
    options.comparison.shard = shard;
    options.comparison.cost = [&](const RunSpec& spec) { return estimated_run_cost(rollout_for(spec.strategy)); };
    options.aggregate_only = sweep.aggregate_only;
    options.config_text = config.str();
    options.config_toml = resolved_config(app, joined(sw.config_omissions(), SweepFlags::omissions()));
    options.title = agent + " on " + env;
    options.scale = scale + loop_flags.scale_note();
    if (!no_plots) options.plot_script = plot_script;
    const auto run = [&](const RunSpec& spec, const EpisodeCallback& on_episode) {
      std::unique_ptr<Env> e = make_env(env);
      const RunRngs rngs(spec.seed);
      std::unique_ptr<Agent> a = make_agent(spec.strategy, *e, rngs);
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
