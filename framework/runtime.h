#pragma once
/// \file
/// Process-level runtime settings for mains and tests: thread counts and logging.

#include <string>

namespace ar {

/// Sets torch's intra-op threads, torch's inter-op threads (only before any parallel work has
/// started; ignored after) and OpenBLAS's own pool to `threads`. torch::set_num_threads alone
/// does not reach OpenBLAS, whose pool otherwise spins up one thread per core.
void configure_threads(int threads);

/// Sets spdlog's default logger level ("trace", "debug", "info", "warn", "error", "off") and
/// the pattern used by all mains. Throws std::invalid_argument on an unknown level.
void configure_logging(const std::string& level);

}  // namespace ar
