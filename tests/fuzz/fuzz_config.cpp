// Fuzzes the config-file reader of the mains (--config FILE, CLI11's TOML reader) with
// paper_cartpole's full flag set and the switches' resolution. An input line is a config file
// with ';' for its line breaks. Bad input must be a std::invalid_argument (a CLI11 parse error is
// turned into one here, as the mains turn it into exit 2), never another exception or a crash.
#include "experiments/cli.h"
#include "experiments/vlearning_flags.h"
#include "framework/experiment.h"
#include "tests/fuzz/fuzz_main.h"

#include <sstream>

namespace {

// The flags of paper_cartpole (its own plus add_vlearning_flags), with their defaults.
struct Flags {
  ar::VLearningConfig c;
  ar::RolloutFlags rf{c.rollout};
  ar::SwitchFlags sw;
  std::string strategies = "none", out = "runs/x";
  int64_t seeds = 2, episodes = 20;
  bool no_plots = false;
  CLI::App app{"fuzz"};

  Flags() {
    app.add_option("--strategies", strategies)->capture_default_str();
    app.add_option("--seeds", seeds)->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{1000000}));
    app.add_option("--episodes", episodes)->capture_default_str()->check(CLI::Range(int64_t{1}, int64_t{10000000}));
    app.add_option("--out", out)->capture_default_str();
    app.add_flag("--no-plots", no_plots);
    ar::add_vlearning_flags(app, c, rf, sw, "refit");
    ar::add_config_flag(app);
  }
  // Parses a config text; CLI11's parse errors become std::invalid_argument (the mains' exit 2).
  void parse(const std::string& text) {
    std::istringstream in(text);
    try {
      app.parse_from_stream(in);
    } catch (const CLI::ParseError& e) {
      throw std::invalid_argument(e.what());
    }
  }
};

}  // namespace

int main(int argc, char** argv) {
  return ar::fuzz::run(argc, argv, "abcdefghijklmnopqrstuvwxyz-_:=,.0123456789e+E []\"';#\\", [](const std::string& s) {
    std::string text = s;
    std::replace(text.begin(), text.end(), ';', '\n');
    Flags f;
    f.parse(text);
    f.sw.resolve(f.app);
    f.sw.apply(f.c, f.rf);
    for (const std::string& label : ar::parse_strategy_list(f.strategies)) {
      f.c.rollout = f.rf.options_for(label);
      f.c.validate();
    }
    // What the mains write back must read back to the same values.
    const std::string written = ar::resolved_config(f.app, f.sw.config_omissions());
    Flags g;
    try {
      g.parse(written);
    } catch (const std::invalid_argument& e) {
      throw std::logic_error(std::string("the resolved config does not read back: ") + e.what() + "\n" + written);
    }
    g.sw.resolve(g.app);
    if (g.strategies != f.strategies || g.seeds != f.seeds || g.episodes != f.episodes || g.out != f.out ||
        g.no_plots != f.no_plots || g.c.lr != f.c.lr || g.rf.particles != f.rf.particles ||
        g.sw.sim_update != f.sw.sim_update || g.sw.preset != f.sw.preset || g.sw.termination != f.sw.termination ||
        g.sw.terminal_aware_q != f.sw.terminal_aware_q || g.sw.refit_dynamics_every != f.sw.refit_dynamics_every) {
      throw std::logic_error("the resolved config reads back to other values:\n" + written);
    }
  });
}
