#pragma once
// The V-learning flags shared by paper_cartpole and bench_vlearning: both mains take the same
// option names with the same defaults, so a figure from one is reproducible with the other.

#include "agents/vlearning.h"
#include "framework/horizon_rules.h"
#include "framework/particles.h"
#include "framework/rollout.h"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <vector>
#include <string>

namespace ar {

// The rollout numbers that a strategy label (docs/rollout-rules.md) does not carry.
struct RolloutFlags {
  int64_t particles, max_horizon, normalize_every, normalize_samples;
  double normalize_decay;
  std::string termination, sim_update;
  /// RolloutOptions::novelty_reference_ (the main sets it from LoopFlags::novelty_reference).
  int64_t novelty_reference;

  explicit RolloutFlags(const RolloutOptions& o = RolloutOptions())
      : particles(o.particles_),
        max_horizon(o.max_horizon_),
        normalize_every(o.normalize_every_),
        normalize_samples(o.normalize_samples_),
        normalize_decay(o.normalize_decay_),
        termination(o.termination_),
        sim_update(o.sim_update_),
        novelty_reference(o.novelty_reference_) {}

  // The options of `label` with these numbers; throws std::invalid_argument on a bad label or value.
  RolloutOptions options_for(const std::string& label) const {
    RolloutOptions o = RolloutOptions()
                           .strategy(label)
                           .particles(particles)
                           .max_horizon(max_horizon)
                           .normalize_every(normalize_every)
                           .normalize_samples(normalize_samples)
                           .normalize_decay(normalize_decay)
                           .termination(termination)
                           .sim_update(sim_update)
                           .novelty_reference(novelty_reference);
    o.validate();
    return o;
  }
};

/// The paper-faithful switches of every main (docs/paper-preset.md): --preset, --terminal-aware-q,
/// --rollout-termination, --sim-update, --refit-dynamics-every. A preset sets every switch the
/// command line (or the config file) does not give.
struct SwitchFlags {
  /// One preset's switch values.
  struct Values {
    std::string terminal_aware_q, termination, sim_update;
    int64_t refit_dynamics_every;
  };

  std::string preset = "defaults";
  /// "on"/"off"; compare_agents starts from "" (the agent's own: only V-learning has the switch).
  std::string terminal_aware_q = VLearningConfig{}.terminal_aware_q ? "on" : "off";
  std::string termination = RolloutOptions{}.termination_, sim_update = RolloutOptions{}.sim_update_;
  /// The main's own default (bench_vlearning's is 0, the peer's); set before add().
  int64_t refit_dynamics_every = VLearningConfig{}.refit_dynamics_every;

  /// The values `name` ("defaults": this main's defaults as they stood when add() ran; "paper").
  Values preset_values(const std::string& name) const {
    if (name == "paper") return {"off", "none", "full", 0};
    return defaults_;
  }

  /// Adds the five flags to `app`; the current values become the "defaults" preset.
  void add(CLI::App& app, const std::string& refit_help) {
    defaults_ = {terminal_aware_q, termination, sim_update, refit_dynamics_every};
    app.add_option("--preset", preset,
                   "defaults (this framework's agent) or paper (the paper's reading: --terminal-aware-q off "
                   "--rollout-termination none --refit-dynamics-every 0 --sim-update full; docs/paper-preset.md); "
                   "explicit flags override it")
        ->capture_default_str()
        ->check(CLI::IsMember({"defaults", "paper"}));
    app.add_option("--terminal-aware-q", terminal_aware_q,
                   "V-learning's Q zeroes E[V(s')] at predicted-terminal s' (on) or not (off, the paper's Q)")
        ->capture_default_str()
        ->check(CLI::IsMember({"on", "off"}));
    app.add_option("--rollout-termination", termination,
                   "termination test of imagined states: known (the env's), learned (a classifier), none (never)")
        ->capture_default_str()
        ->check(CLI::IsMember({"known", "learned", "none"}));
    app.add_option("--sim-update", sim_update,
                   "the simulated update: full (always), min:n=N (skip when fewer than N picked), weight (loss x "
                   "picked / N_rollout), scale:x=F (loss x F, F in (0, 1])")
        ->capture_default_str();
    app.add_option("--refit-dynamics-every", refit_dynamics_every, refit_help)
        ->capture_default_str()
        ->check(CLI::Range(int64_t{0}, int64_t{1} << 40));
  }

  /// After parsing: the preset's value for each switch not given; checks --sim-update (throws
  /// std::invalid_argument). `vlearning`: whether the agent has terminal_aware_q (compare_agents'
  /// other agents do not, and the preset leaves that switch alone for them).
  void resolve(const CLI::App& app, bool vlearning = true) {
    const Values v = preset_values(preset);
    if (vlearning && app.count("--terminal-aware-q") == 0 && !v.terminal_aware_q.empty()) terminal_aware_q = v.terminal_aware_q;
    if (app.count("--rollout-termination") == 0) termination = v.termination;
    if (app.count("--refit-dynamics-every") == 0) refit_dynamics_every = v.refit_dynamics_every;
    if (app.count("--sim-update") == 0) sim_update = v.sim_update;
    sim_update = parse_sim_update(sim_update).label;
  }

  /// The config keys resolved_config leaves out: the switches whose value is the preset's own,
  /// so a written config.toml names the preset and only the real overrides (reading it back with
  /// another --preset then changes them all).
  std::vector<std::string> config_omissions() const {
    const Values v = preset_values(preset);
    std::vector<std::string> omit;
    if (terminal_aware_q == v.terminal_aware_q || terminal_aware_q.empty()) omit.push_back("terminal-aware-q");
    if (termination == v.termination) omit.push_back("rollout-termination");
    if (sim_update == parse_sim_update(v.sim_update).label) omit.push_back("sim-update");
    if (refit_dynamics_every == v.refit_dynamics_every) omit.push_back("refit-dynamics-every");
    return omit;
  }

  /// Copies the switches into V-learning's configuration and the rollout flags.
  void apply(VLearningConfig& c, RolloutFlags& r) const {
    c.terminal_aware_q = terminal_aware_q == "on";
    c.refit_dynamics_every = refit_dynamics_every;
    r.termination = termination;
    r.sim_update = sim_update;
  }

  /// The config.txt lines of the switches in effect that differ from the defaults (so folders
  /// made before the switches existed resume); terminal_aware_q and refit are left to the
  /// caller when `skip_vlearning` (paper_cartpole writes them always).
  std::string config_lines(bool skip_vlearning) const {
    std::string s;
    if (!skip_vlearning && refit_dynamics_every != ModelLearnerConfig{}.refit_every) {
      s += "refit_dynamics_every " + std::to_string(refit_dynamics_every) + "\n";
    }
    if (termination != RolloutOptions{}.termination_) s += "rollout_termination " + termination + "\n";
    if (sim_update != RolloutOptions{}.sim_update_) s += "sim_update " + sim_update + "\n";
    return s;
  }

 private:
  Values defaults_;
};

// --list-rules: prints every registered rollout strategy, normalizer and uncertainty source
// with its keys and defaults, then exits 0.
inline void add_list_rules_flag(CLI::App& app) {
  app.add_flag_callback(
      "--list-rules",
      [] {
        std::printf("%sUncertainty sources (--uncertainty):\n%sValue uncertainty sources (--value-uncertainty):\n%s",
                    describe_rules().c_str(), particle_dynamics_registry().describe().c_str(),
                    value_uncertainty_registry().describe().c_str());
        throw CLI::Success();
      },
      "print the registered rollout strategies, normalizers and uncertainty sources, then exit");
}

// The --strategies help text shared by the mains.
inline const char* strategies_help() {
  return "comma-separated strategy labels name[:key=value]... (e.g. fixed5, adaptive:c=0.5, "
         "mbpo:x1=3000:h1=5, random-stop:mean=3, adaptive:norm=running); --list-rules shows them all";
}

// Adds --particles, --max-horizon, --normalize-every, --normalize-samples, a flag for every
// open hyperparameter of VLearningConfig (writing into `r` and `c`) and the switches `sw`
// (copy them in with sw.resolve and sw.apply after parsing).
inline void add_vlearning_flags(CLI::App& app, VLearningConfig& c, RolloutFlags& r, SwitchFlags& sw,
                                const std::string& refit_help) {
  add_list_rules_flag(app);
  app.add_option("--particles", r.particles, "K particles / MC samples")->capture_default_str();
  app.add_option("--max-horizon", r.max_horizon, "cap of adaptive rollouts")->capture_default_str();
  app.add_option("--normalize-every", r.normalize_every, "M: env steps between normalizer refreshes")->capture_default_str();
  app.add_option("--normalize-samples", r.normalize_samples, "replay states for the value normalizer")->capture_default_str();
  app.add_option("--normalize-decay", r.normalize_decay, "decay of the running normalizer (norm=running)")->capture_default_str();
  app.add_option("--uncertainty", c.uncertainty, "f's uncertainty source: dropout or ensemble[:e=5][:ts=inf|1]")
      ->capture_default_str();
  app.add_option("--value-uncertainty", c.value_uncertainty, "V's uncertainty source: dropout or ensemble[:e=5][:boot=1]")
      ->capture_default_str();
  app.add_option("--batch", c.batch, "N real transitions per step")->capture_default_str();
  app.add_option("--rollout-samples", c.rollout_samples, "N_rollout simulated transitions per step")->capture_default_str();
  app.add_option("--gamma", c.gamma, "discount")->capture_default_str();
  app.add_option("--lr", c.lr, "Adam learning rate of f, r, V")->capture_default_str();
  app.add_option("--dropout", c.dropout, "MC-dropout probability of f and V")->capture_default_str();
  app.add_option("--eps-start", c.eps_start, "initial epsilon")->capture_default_str();
  app.add_option("--eps-end", c.eps_end, "final epsilon")->capture_default_str();
  app.add_option("--eps-decay", c.eps_decay, "per-episode epsilon decay")->capture_default_str();
  app.add_option("--capacity", c.capacity, "replay capacity")->capture_default_str();
  sw.add(app, refit_help);
}

}  // namespace ar
