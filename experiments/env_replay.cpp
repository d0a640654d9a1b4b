// env_replay: prints the trajectory of an env from a given state under given actions, one CSV
// line per step with 17 significant digits, stopping at the end of the episode. For comparing
// against other implementations of the same env.
//
//   env_replay --env cartpole --state 0.01,-0.02,0.03,0.04 --actions 1,0,1,1,0
//   env_replay --env pendulum --state 3.0,0.5 --actions 1.5,-2,0.25     (torques)
//
// States are the env's internal state: cartpole x,x_dot,theta,theta_dot; acrobot
// theta1,theta2,dtheta1,dtheta2; mountaincar position,velocity; pendulum theta,theta_dot.
//
// Exit codes: 0 success, 2 bad input (unknown env, wrong-length state, unknown action, a state
// whose trajectory leaves the finite range).
#include "envs/registry.h"
#include "envs/replay_input.h"
#include "experiments/cli.h"

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  CLI::App app{"Replays an environment from a given state under given actions (CSV, 17 digits)."};
  std::string env_name = "cartpole", state_text, actions_text;
  app.add_option("--env", env_name, "env: cartpole (CartPole-v1), cartpole-v0, acrobot (Acrobot-v1), mountaincar (MountainCar-v0), pendulum (Pendulum-v1)")
      ->capture_default_str();
  app.add_option("--state", state_text, "comma-separated internal state, e.g. 0.01,-0.02,0.03,0.04")->required();
  app.add_option("--actions", actions_text, "comma-separated actions: discrete indices (1,0,1) or pendulum torques (0.5,-2)")->required();
  try {
    ar::add_config_flag(app);
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  try {
    std::unique_ptr<ar::Env> env = ar::make_env(env_name);
    // Everything parsed and simulated before the first line is printed: bad input, or a state
    // whose trajectory overflows, prints only the error.
    const Eigen::VectorXd state = ar::parse_replay_state(*env, state_text);
    const std::vector<ar::Action> actions = ar::parse_replay_actions(*env, actions_text);
    const std::vector<ar::ReplayStep> steps = ar::replay_env(*env, state, actions);
    std::printf("step");
    for (const std::string& name : env->state_names()) std::printf(",%s", name.c_str());
    std::printf(",reward,terminated,truncated\n");
    for (size_t i = 0; i < steps.size(); ++i) {
      const ar::ReplayStep& s = steps[i];
      std::printf("%zu", i + 1);
      for (Eigen::Index j = 0; j < s.state.size(); ++j) std::printf(",%.17g", s.state[j]);
      std::printf(",%.17g,%d,%d\n", s.result.reward, s.result.terminated ? 1 : 0, s.result.truncated ? 1 : 0);
    }
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "env_replay: %s\n", e.what());
    return 2;
  }
  return 0;
}
