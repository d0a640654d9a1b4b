#include "envs/replay_input.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  if (!s.empty() && s.back() == ',') out.emplace_back();
  return out;
}

double parse_finite(const std::string& text, const std::string& what) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) {
    throw std::invalid_argument(what + " '" + text + "' is not a finite number");
  }
  return v;
}

}  // namespace

Eigen::VectorXd parse_replay_state(const Env& env, const std::string& text) {
  const std::vector<std::string> items = split(text);
  if (static_cast<int64_t>(items.size()) != env.state_dim()) {
    throw std::invalid_argument("--state has " + std::to_string(items.size()) + " values; " + env.id() + " expects " +
                                std::to_string(env.state_dim()));
  }
  Eigen::VectorXd state(env.state_dim());
  for (size_t i = 0; i < items.size(); ++i) {
    state[static_cast<Eigen::Index>(i)] = parse_finite(items[i], "--state value " + std::to_string(i + 1));
  }
  return state;
}

std::vector<Action> parse_replay_actions(const Env& env, const std::string& text) {
  std::vector<Action> actions;
  const ActionSpace& space = env.action_space();
  const std::vector<std::string> items = split(text);
  for (size_t i = 0; i < items.size(); ++i) {
    const std::string& t = items[i];
    if (space.is_discrete()) {
      char* end = nullptr;
      errno = 0;
      const long long v = std::strtoll(t.c_str(), &end, 10);
      if (t.empty() || end != t.c_str() + t.size() || errno == ERANGE || v < 0 || v >= space.n) {
        throw std::invalid_argument("unknown action '" + t + "' at position " + std::to_string(i + 1) + "; " + env.id() +
                                    " expects an integer in [0, " + std::to_string(space.n - 1) + "]");
      }
      actions.push_back(Action::discrete(v));
    } else {
      if (space.dim != 1) {
        throw std::invalid_argument(env.id() + " has " + std::to_string(space.dim) +
                                    "-dimensional actions; env_replay reads one number per action");
      }
      actions.push_back(Action::continuous(Eigen::VectorXd::Constant(1, parse_finite(t, "action " + std::to_string(i + 1)))));
    }
  }
  return actions;
}

std::vector<ReplayStep> replay_env(Env& env, const Eigen::VectorXd& state, const std::vector<Action>& actions) {
  env.reset_to_state(state);
  std::vector<ReplayStep> steps;
  for (size_t i = 0; i < actions.size(); ++i) {
    ReplayStep s;
    s.result = env.step(actions[i]);
    s.state = env.state();
    if (!s.state.allFinite() || !std::isfinite(s.result.reward)) {
      std::ostringstream os;
      os.precision(17);
      os << "step " << i + 1 << " from --state leaves the finite range (state";
      for (Eigen::Index j = 0; j < s.state.size(); ++j) os << (j ? "," : " ") << s.state[j];
      os << ", reward " << s.result.reward << "); expected a state whose trajectory stays finite";
      throw std::invalid_argument(os.str());
    }
    const bool done = s.result.done();
    steps.push_back(std::move(s));
    if (done) break;
  }
  return steps;
}

}  // namespace ar
