// Fuzzes the label grammar: strategy labels and lists, f's and V's uncertainty labels, agent
// labels. Bad input must be a std::invalid_argument, never another exception or a crash.
#include "agents/registry.h"
#include "framework/experiment.h"
#include "framework/horizon_rules.h"
#include "framework/particles.h"
#include "tests/fuzz/fuzz_main.h"

int main(int argc, char** argv) {
  return ar::fuzz::run(argc, argv, "abcdefghijklmnopqrstuvwxyz-_:=,.0123456789e+E ", [](const std::string& s) {
    const auto guarded = [](auto&& f) {
      try {
        f();
      } catch (const std::invalid_argument&) {
      }
    };
    guarded([&] { ar::canonical_strategy(s); });
    guarded([&] { ar::RolloutOptions().strategy(s).validate(); });
    guarded([&] { ar::parse_strategy_list(s); });
    guarded([&] { ar::canonical_uncertainty(s); });
    guarded([&] { ar::canonical_value_uncertainty(s); });
    guarded([&] { ar::value_source_spec(s); });
    ar::canonical_agent(s);
  });
}
