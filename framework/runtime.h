#pragma once
/// \file
/// Process-level runtime settings for mains and tests: thread counts and logging.

#include <cstdint>
#include <string>

namespace ar {

/// Sets torch's intra-op threads, torch's inter-op threads (only before any parallel work has
/// started; ignored after) and OpenBLAS's own pool to `threads`. torch::set_num_threads alone
/// does not reach OpenBLAS, whose pool otherwise spins up one thread per core. Also calls
/// configure_allocator() and kernels::configure_isa() (AR_KERNEL_ISA, models/kernels/isa.h),
/// so call it first in main(). Throws std::invalid_argument on threads < 1 or a bad AR_KERNEL_ISA.
void configure_threads(int threads);

/// Keeps freed heap memory in the process instead of returning it to the kernel (glibc mallopt:
/// mmap threshold 256 MiB, trim threshold 512 MiB, top pad 64 MiB). Tensors of a few hundred KiB
/// are allocated and freed at every step; with glibc's defaults each of them can come back as
/// fresh pages, and the page faults were 17% of a V-learning run's time (docs/performance.md).
/// Peak RSS grows by at most the largest working set, not per step. Also makes libtorch's CPU
/// tensors come from a caching allocator (size classes, four per power of two up to 4 MiB, each
/// freed block kept for the next request of its class): a Dyna-Q step allocates ~100 small
/// tensors and malloc/free were ~15% of its time. Values are unaffected; only where the bytes
/// live changes. Call once, at the start of main(); configure_threads() calls it.
void configure_allocator();

/// Counters of the caching allocator on the calling thread since it started (tests and
/// benchmarks): each thread has its own free lists and counts.
struct CpuAllocatorStats {
  int64_t allocations = 0;   ///< requests of a non-empty block
  int64_t reused = 0;        ///< of them, served from a free list
  int64_t cached_bytes = 0;  ///< bytes waiting in the free lists now
};
CpuAllocatorStats cpu_allocator_stats();

/// The instruction-set levels one process computes with; results are bit-identical across
/// machines only where all three agree (README, "Reproducibility").
struct ComputeBackends {
  std::string kernels;  ///< this framework's kernel builds: "avx512", "avx2" or "generic"
  std::string torch;    ///< libtorch's, as at::show_config() names it ("AVX2", "AVX512", "NO AVX")
  std::string blas;     ///< OpenBLAS's core ("Haswell", "Zen", ...), "unknown" for another BLAS
};

/// The levels in use now; call after configure_threads() (which applies AR_KERNEL_ISA).
ComputeBackends compute_backends();
/// "kernels avx2, libtorch AVX2, OpenBLAS Haswell": the line the mains log at info level.
std::string to_string(const ComputeBackends& b);

/// Sets spdlog's default logger level ("trace", "debug", "info", "warn", "error", "off") and
/// the pattern used by all mains. Throws std::invalid_argument on an unknown level.
void configure_logging(const std::string& level);

}  // namespace ar
