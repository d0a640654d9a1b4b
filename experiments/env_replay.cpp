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
// Exit codes: 0 success, 2 bad input (unknown env, wrong-length state, unknown action).
#include "envs/registry.h"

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

namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  if (!s.empty() && s.back() == ',') out.emplace_back();
  return out;
}

double parse_double(const std::string& text, const std::string& what) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) {
    throw std::invalid_argument(what + " '" + text + "' is not a finite number");
  }
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Replays an environment from a given state under given actions (CSV, 17 digits)."};
  std::string env_name = "cartpole", state_text, actions_text;
  app.add_option("--env", env_name, "env: cartpole (CartPole-v1), cartpole-v0, acrobot (Acrobot-v1), mountaincar (MountainCar-v0), pendulum (Pendulum-v1)")
      ->capture_default_str();
  app.add_option("--state", state_text, "comma-separated internal state, e.g. 0.01,-0.02,0.03,0.04")->required();
  app.add_option("--actions", actions_text, "comma-separated actions: discrete indices (1,0,1) or pendulum torques (0.5,-2)")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  try {
    std::unique_ptr<ar::Env> env = ar::make_env(env_name);
    const std::vector<std::string> state_items = split(state_text);
    if (static_cast<int64_t>(state_items.size()) != env->state_dim()) {
      throw std::invalid_argument("--state has " + std::to_string(state_items.size()) + " values; " + env->id() +
                                  " expects " + std::to_string(env->state_dim()));
    }
    Eigen::VectorXd state(env->state_dim());
    for (size_t i = 0; i < state_items.size(); ++i) {
      state[static_cast<Eigen::Index>(i)] = parse_double(state_items[i], "--state value " + std::to_string(i + 1));
    }
    // Parse every action before stepping, so a bad one is reported before any line is printed.
    std::vector<ar::Action> actions;
    const ar::ActionSpace& space = env->action_space();
    const std::vector<std::string> action_items = split(actions_text);
    for (size_t i = 0; i < action_items.size(); ++i) {
      const std::string& t = action_items[i];
      if (space.is_discrete()) {
        char* end = nullptr;
        const long long v = std::strtoll(t.c_str(), &end, 10);
        if (t.empty() || end != t.c_str() + t.size() || v < 0 || v >= space.n) {
          throw std::invalid_argument("unknown action '" + t + "' at position " + std::to_string(i + 1) + "; " +
                                      env->id() + " expects an integer in [0, " + std::to_string(space.n - 1) + "]");
        }
        actions.push_back(ar::Action::discrete(v));
      } else {
        if (space.dim != 1) {
          throw std::invalid_argument(env->id() + " has " + std::to_string(space.dim) +
                                      "-dimensional actions; env_replay reads one number per action");
        }
        actions.push_back(
            ar::Action::continuous(Eigen::VectorXd::Constant(1, parse_double(t, "action " + std::to_string(i + 1)))));
      }
    }

    env->reset_to_state(state);
    std::printf("step");
    for (const std::string& name : env->state_names()) std::printf(",%s", name.c_str());
    std::printf(",reward,terminated,truncated\n");
    for (size_t i = 0; i < actions.size(); ++i) {
      const ar::StepResult r = env->step(actions[i]);
      const Eigen::VectorXd s = env->state();
      std::printf("%zu", i + 1);
      for (Eigen::Index j = 0; j < s.size(); ++j) std::printf(",%.17g", s[j]);
      std::printf(",%.17g,%d,%d\n", r.reward, r.terminated ? 1 : 0, r.truncated ? 1 : 0);
      if (r.done()) break;
    }
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "env_replay: %s\n", e.what());
    return 2;
  }
  return 0;
}
