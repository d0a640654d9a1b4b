#pragma once
// The V-learning flags shared by paper_cartpole and bench_vlearning: both mains take the same
// option names with the same defaults, so a figure from one is reproducible with the other.

#include "agents/vlearning.h"
#include "framework/horizon_rules.h"
#include "framework/particles.h"
#include "framework/rollout.h"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

namespace ar {

// The rollout numbers that a strategy label (docs/rollout-rules.md) does not carry.
struct RolloutFlags {
  int64_t particles, max_horizon, normalize_every, normalize_samples;
  double normalize_decay;

  explicit RolloutFlags(const RolloutOptions& o = RolloutOptions())
      : particles(o.particles_),
        max_horizon(o.max_horizon_),
        normalize_every(o.normalize_every_),
        normalize_samples(o.normalize_samples_),
        normalize_decay(o.normalize_decay_) {}

  // The options of `label` with these numbers; throws std::invalid_argument on a bad label or value.
  RolloutOptions options_for(const std::string& label) const {
    RolloutOptions o = RolloutOptions()
                           .strategy(label)
                           .particles(particles)
                           .max_horizon(max_horizon)
                           .normalize_every(normalize_every)
                           .normalize_samples(normalize_samples)
                           .normalize_decay(normalize_decay);
    o.validate();
    return o;
  }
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

// Adds --particles, --max-horizon, --normalize-every, --normalize-samples and a flag for every
// open hyperparameter of VLearningConfig, writing into `r` and `c`.
inline void add_vlearning_flags(CLI::App& app, VLearningConfig& c, RolloutFlags& r, const std::string& refit_help) {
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
  app.add_option("--refit-dynamics-every", c.refit_dynamics_every, refit_help)->capture_default_str();
}

}  // namespace ar
