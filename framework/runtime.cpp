#include "framework/runtime.h"

#include "models/kernels/isa.h"
#include "models/training.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <c10/core/CPUAllocator.h>

#include <malloc.h>

#include <cstdlib>
#include <stdexcept>
#include <vector>

// Provided by OpenBLAS when it is the BLAS torch loaded; weak so that another BLAS still links.
extern "C" void openblas_set_num_threads(int) __attribute__((weak));
extern "C" char* openblas_get_corename() __attribute__((weak));

namespace ar {

namespace {

// libtorch's CPU tensors through free lists of size classes, four per power of two from 64 bytes
// to 4 MiB (at most 25% rounding); larger blocks go straight to the heap. Each block starts with
// a 64-byte header holding its class, so the data stays 64-byte aligned like libtorch's own
// allocator. A freed block waits in its class's list for the next request of that class.
// The lists are per thread, without a lock: with one process-wide list under a mutex, the two
// runs of `--jobs 2` took the lock and traded the lists' cache lines at every tensor, and the
// paper-scale sweep's runs were 19% slower than the same runs in two processes
// (docs/performance.md, item 24). A block freed on another thread than the one that made it
// joins the freeing thread's lists; a thread's lists are returned to the heap when it exits.
class CachingCpuAllocator final : public c10::Allocator {
 public:
  static constexpr size_t kHeader = 64, kAlign = 64;
  static constexpr int kDirect = -1;

  c10::DataPtr allocate(size_t nbytes) const override {
    if (nbytes == 0) return {nullptr, nullptr, &release, c10::Device(c10::DeviceType::CPU)};
    int cls = size_class(nbytes + kHeader);
    void* block = nullptr;
    Cache* c = cache();
    if (c == nullptr) {
      cls = kDirect;  // the thread is exiting: no list to return the block to later
    } else {
      ++c->stats.allocations;
      if (cls != kDirect && !c->free[cls].empty()) {
        block = c->free[cls].back();
        c->free[cls].pop_back();
        ++c->stats.reused;
        c->stats.cached_bytes -= static_cast<int64_t>(class_bytes(cls));
      }
    }
    if (block == nullptr) {
      const size_t bytes = cls == kDirect ? nbytes + kHeader : class_bytes(cls);
      if (posix_memalign(&block, kAlign, bytes) != 0) {
        throw std::bad_alloc();
      }
      *static_cast<int*>(block) = cls;
    }
    void* data = static_cast<char*>(block) + kHeader;
    return {data, data, &release, c10::Device(c10::DeviceType::CPU)};
  }
  c10::DeleterFnPtr raw_deleter() const override { return &release; }

  static CpuAllocatorStats stats() {
    const Cache* c = cache();
    return c == nullptr ? CpuAllocatorStats{} : c->stats;
  }

 private:
  static constexpr int kClasses = 4 * 17;  // 2^6 .. 2^22 bytes

  struct Cache {
    std::vector<void*> free[kClasses];
    CpuAllocatorStats stats;
    ~Cache() {
      for (auto& list : free) {
        for (void* block : list) std::free(block);
      }
    }
  };
  // Tensors freed after the thread's cache is gone (static destruction, other thread_locals'
  // destructors) go straight to the heap: `gone` is trivially destructible, so it can still be
  // read then.
  static Cache* cache() {
    static thread_local bool gone = false;
    struct Owner {
      Cache cache;
      ~Owner() { gone = true; }
    };
    if (gone) return nullptr;
    static thread_local Owner owner;
    return &owner.cache;
  }
  static size_t class_bytes(int cls) {
    const int octave = cls / 4, quarter = cls % 4;
    return (size_t{64} << octave) + (size_t{16} << octave) * static_cast<size_t>(quarter);
  }
  // The smallest class of at least `bytes`, from the highest set bit of bytes - 1 (a scan
  // over the classes was ~1% of a Dyna-Q step): with 2^e < bytes <= 2^(e+1), the quarter of the
  // octave above 2^e that bytes reaches. Equal to that scan for every size below 2^24 (checked
  // exhaustively when this replaced it).
  static int size_class(size_t bytes) {
    if (bytes <= 64) return 0;
    const int e = 63 - __builtin_clzll(static_cast<unsigned long long>(bytes - 1));
    const size_t quarter = size_t{1} << (e - 2);
    const int cls = 4 * (e - 6) + static_cast<int>((bytes - (size_t{1} << e) + quarter - 1) >> (e - 2));
    return cls < kClasses ? cls : kDirect;
  }
  static void release(void* data) {
    if (data == nullptr) return;
    void* block = static_cast<char*>(data) - kHeader;
    const int cls = *static_cast<int*>(block);
    Cache* c = cls == kDirect ? nullptr : cache();
    if (c == nullptr) {
      std::free(block);
      return;
    }
    c->free[cls].push_back(block);
    c->stats.cached_bytes += static_cast<int64_t>(class_bytes(cls));
  }
};

CachingCpuAllocator& caching_allocator() {
  static CachingCpuAllocator* a = new CachingCpuAllocator();
  return *a;
}

}  // namespace

void configure_allocator() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  mallopt(M_TOP_PAD, 64 << 20);
  // Priority above libtorch's registration (0): later SetCPUAllocator calls of lower priority
  // do not undo it. Tensors allocated before keep their own deleter.
#if !defined(__SANITIZE_ADDRESS__)
  // Under AddressSanitizer libtorch's own allocator stays, so that every free reaches it.
  c10::SetCPUAllocator(&caching_allocator(), /*priority=*/1);
#endif
}

CpuAllocatorStats cpu_allocator_stats() { return CachingCpuAllocator::stats(); }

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

std::string to_string(const ComputeBackends& b) {
  return "kernels " + b.kernels + ", libtorch " + b.torch + ", OpenBLAS " + b.blas;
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
