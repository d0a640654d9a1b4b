#include "framework/runtime.h"

#include "models/kernels/isa.h"
#include "models/training.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <malloc.h>

#include <stdexcept>

// Provided by OpenBLAS when it is the BLAS torch loaded; weak so that another BLAS still links.
extern "C" void openblas_set_num_threads(int) __attribute__((weak));
extern "C" char* openblas_get_corename() __attribute__((weak));

namespace ar {

void configure_allocator() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  mallopt(M_TOP_PAD, 64 << 20);
}

void configure_threads(int threads) {
  if (threads < 1) {
    throw std::invalid_argument("configure_threads: threads = " + std::to_string(threads) +
                                " is invalid; expected >= 1");
  }
  ar::kernels::configure_isa();
  configure_allocator();
  torch::set_num_threads(threads);
  try {
    torch::set_num_interop_threads(threads);
  } catch (const c10::Error&) {
    // Already set, or parallel work already ran: torch allows this call once only.
  }
  if (openblas_set_num_threads != nullptr) openblas_set_num_threads(threads);
}

ComputeBackends compute_backends() {
  ComputeBackends b;
  b.kernels = ar::kernels::active_isa();
  b.torch = torch_cpu_capability();
  const char* core = openblas_get_corename != nullptr ? openblas_get_corename() : nullptr;
  b.blas = core != nullptr ? core : "unknown";
  return b;
}

void configure_logging(const std::string& level) {
  const spdlog::level::level_enum l = spdlog::level::from_str(level);
  if (l == spdlog::level::off && level != "off") {
    throw std::invalid_argument("configure_logging: level '" + level +
                                "' is invalid; expected trace, debug, info, warn, error or off");
  }
  spdlog::set_level(l);
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  // Progress lines must reach a redirected log file as they happen, not when a buffer fills.
  spdlog::flush_on(spdlog::level::info);
}

}  // namespace ar
