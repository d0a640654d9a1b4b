#pragma once
/// \file
/// Environments by name, so mains and agents never switch on env names themselves. Torch-free;
/// the matching batched termination function is `termination_fn(id)` in envs/termination.h.

#include "envs/env.h"

#include <memory>
#include <string>
#include <vector>

namespace ar {

/// Creates an env by Gymnasium id ("CartPole-v1", "CartPole-v0") or short name ("cartpole" is
/// v1, "cartpole-v0" is v0). Throws std::invalid_argument naming the id and the known ones.
std::unique_ptr<Env> make_env(const std::string& id);

/// The Gymnasium id for a name make_env accepts ("cartpole" -> "CartPole-v1"). Throws
/// std::invalid_argument naming the id and the known ones.
std::string canonical_env_id(const std::string& id);

/// The ids make_env accepts, for help texts and error messages.
std::vector<std::string> known_env_ids();

}  // namespace ar
