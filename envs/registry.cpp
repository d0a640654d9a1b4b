#include "envs/registry.h"

#include "envs/cartpole.h"
#include "envs/classic.h"

#include <functional>
#include <stdexcept>

// No torch in this file: env_replay links only what make_env needs and starts in milliseconds
// instead of paying libtorch's ~0.7 s of static initialisation.

namespace ar {
namespace {

struct Entry {
  const char* id;
  std::function<std::unique_ptr<Env>()> make;
};

const std::vector<Entry>& entries() {
  static const std::vector<Entry> kEntries = {
      {"CartPole-v1", [] { return std::make_unique<CartPole>(CartPoleOptions{}.max_episode_steps(500)); }},
      {"CartPole-v0", [] { return std::make_unique<CartPole>(CartPoleOptions{}.max_episode_steps(200)); }},
      {"Acrobot-v1", [] { return std::make_unique<Acrobot>(); }},
      {"MountainCar-v0", [] { return std::make_unique<MountainCar>(); }},
      {"Pendulum-v1", [] { return std::make_unique<Pendulum>(); }},
  };
  return kEntries;
}

std::string alias(const std::string& id) {
  if (id == "cartpole") return "CartPole-v1";
  if (id == "cartpole-v1") return "CartPole-v1";
  if (id == "cartpole-v0") return "CartPole-v0";
  if (id == "acrobot") return "Acrobot-v1";
  if (id == "mountaincar") return "MountainCar-v0";
  if (id == "pendulum") return "Pendulum-v1";
  return id;
}

const Entry& find(const std::string& id) {
  const std::string c = alias(id);
  for (const Entry& e : entries()) {
    if (c == e.id) return e;
  }
  std::string known;
  for (const std::string& k : known_env_ids()) known += (known.empty() ? "" : ", ") + k;
  throw std::invalid_argument("unknown env '" + id + "'; expected one of: " + known);
}

}  // namespace

std::unique_ptr<Env> make_env(const std::string& id) { return find(id).make(); }

std::string canonical_env_id(const std::string& id) { return find(id).id; }

std::vector<std::string> known_env_ids() {
  std::vector<std::string> ids;
  for (const Entry& e : entries()) ids.emplace_back(e.id);
  ids.insert(ids.end(), {"cartpole", "cartpole-v1", "cartpole-v0", "acrobot", "mountaincar", "pendulum"});
  return ids;
}

}  // namespace ar
