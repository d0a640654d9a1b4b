// Fuzzes env_replay's inputs ("STATE|ACTIONS" per corpus line) on every env: the parsers and,
// when both parse, the checked replay of up to 50 actions.
#include "envs/registry.h"
#include "envs/replay_input.h"
#include "tests/fuzz/fuzz_main.h"

#include <memory>

int main(int argc, char** argv) {
  const std::vector<std::string> envs = {"cartpole", "cartpole-v0", "acrobot", "mountaincar", "pendulum"};
  size_t next = 0;
  return ar::fuzz::run(argc, argv, "0123456789.,-+eEinfa|x ", [&](const std::string& s) {
    std::unique_ptr<ar::Env> env = ar::make_env(envs[next++ % envs.size()]);
    const size_t bar = s.find('|');
    const std::string state_text = s.substr(0, bar);
    const std::string actions_text = bar == std::string::npos ? "" : s.substr(bar + 1);
    const Eigen::VectorXd state = ar::parse_replay_state(*env, state_text);
    std::vector<ar::Action> actions = ar::parse_replay_actions(*env, actions_text);
    if (actions.size() > 50) actions.resize(50);
    ar::replay_env(*env, state, actions);
  });
}
