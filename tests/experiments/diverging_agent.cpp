// A test agent that diverges on purpose, run through compare_agents by
// tests/experiments/hostile_inputs.py: under the strategy fixed1 its update throws a
// DivergenceError at env step `at`; under any other strategy it acts at random and learns
// nothing. The sweep must record the fixed1 runs as failed, finish the others and exit 1.
#include "agents/registry.h"
#include "experiments/compare_agents_main.h"
#include "framework/seeding.h"
#include "models/training.h"

#include <memory>

namespace {

class DivergingAgent final : public ar::Agent {
 public:
  DivergingAgent(int64_t at, bool diverge, int64_t actions, const ar::RunRngs& rngs)
      : at_(at), diverge_(diverge), actions_(actions), rngs_(rngs) {}
  std::string name() const override { return "diverging"; }
  void begin_episode(int64_t) override {}
  ar::Action act(const Eigen::VectorXf&) override { return ar::Action::discrete(ar::uniform_int(rngs_.exploration, actions_)); }
  void observe(const ar::Transition&) override {}
  ar::UpdateInfo update() override {
    if (diverge_ && ++steps_ == at_) throw ar::DivergenceError("test loss", "test loss is nan at optimizer step 1");
    return ar::UpdateInfo{};
  }

 private:
  int64_t at_;
  bool diverge_;
  int64_t actions_, steps_ = 0;
  ar::RunRngs rngs_;
};

[[maybe_unused]] const bool registered = ar::agent_registry().add(
    {"diverging", "diverges at env step `at` under the strategy fixed1 (a test agent)",
     {{"at", "30", "env step of the divergence"}},
     [](const ar::Params& p, const ar::AgentContext& c) -> std::unique_ptr<ar::Agent> {
       return std::make_unique<DivergingAgent>(p.integer("at", 1, 1000000), c.rollout.label() == "fixed1", c.actions.n,
                                               c.rngs);
     }});

}  // namespace

int main(int argc, char** argv) { return ar::compare_agents_main(argc, argv); }
