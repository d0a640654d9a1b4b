// The caching CPU allocator that configure_threads() installs (the test main calls it).
#include "framework/runtime.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <thread>
#include <vector>

namespace ar {
namespace {

#if defined(__SANITIZE_ADDRESS__)
#define AR_SKIP_UNDER_ASAN() GTEST_SKIP() << "the sanitizer build keeps libtorch's own allocator"
#else
#define AR_SKIP_UNDER_ASAN() (void)0
#endif

TEST(CachingAllocator, AFreedBlockServesTheNextRequestOfItsClass) {
  AR_SKIP_UNDER_ASAN();
  const void* first = nullptr;
  {
    const torch::Tensor t = torch::empty({1000});
    first = t.data_ptr();
    EXPECT_EQ(reinterpret_cast<uintptr_t>(first) % 64, 0u);
  }
  const CpuAllocatorStats before = cpu_allocator_stats();
  // 3990 bytes and 4000 bytes fall in the same class (4096 + 64-byte header rounds to 5120).
  const torch::Tensor again = torch::empty({998});
  const CpuAllocatorStats after = cpu_allocator_stats();
  EXPECT_EQ(again.data_ptr(), first);
  EXPECT_EQ(after.allocations, before.allocations + 1);
  EXPECT_EQ(after.reused, before.reused + 1);
  EXPECT_LT(after.cached_bytes, before.cached_bytes);
}

TEST(CachingAllocator, ClassesEndExactlyAtTheirSizes) {
  AR_SKIP_UNDER_ASAN();
  // The class of 5120 bytes holds requests of 4096 + 64 header + 4 .. 5120 bytes: 1025 to 1264
  // floats. A block freed from the top of the class serves the bottom, and one float more
  // than the top needs the next class (6144 bytes).
  const void* top = nullptr;
  {
    const torch::Tensor t = torch::empty({1264});
    top = t.data_ptr();
  }
  {
    const torch::Tensor bottom = torch::empty({1025});
    EXPECT_EQ(bottom.data_ptr(), top);
  }
  const CpuAllocatorStats before = cpu_allocator_stats();
  const torch::Tensor above = torch::empty({1265});
  EXPECT_NE(above.data_ptr(), top);
  const torch::Tensor again = torch::empty({1264});
  EXPECT_EQ(again.data_ptr(), top);
  EXPECT_EQ(cpu_allocator_stats().allocations, before.allocations + 2);
}

TEST(CachingAllocator, EverySizeHoldsItsValuesAlignedIncludingBlocksPastTheClasses) {
  AR_SKIP_UNDER_ASAN();
  for (const int64_t n : {int64_t{0}, int64_t{1}, int64_t{15}, int64_t{16}, int64_t{17}, int64_t{1000}, int64_t{1} << 20,
                          (int64_t{1} << 21) + 3}) {
    for (int round = 0; round < 2; ++round) {
      const torch::Tensor t = torch::arange(n, torch::kFloat32);
      if (n > 0) {
        EXPECT_EQ(reinterpret_cast<uintptr_t>(t.data_ptr()) % 64, 0u) << n;
      }
      const torch::Tensor u = t * 2;
      EXPECT_TRUE(torch::equal(u / 2, torch::arange(n, torch::kFloat32))) << n;
    }
  }
}

TEST(CachingAllocator, ThreadsAllocatingAndFreeingEachOthersTensorsAgree) {
  AR_SKIP_UNDER_ASAN();
  // Tensors made on one thread and freed on another: every block must come back intact.
  std::vector<std::vector<torch::Tensor>> made(4);
  std::vector<std::thread> threads;
  for (int w = 0; w < 4; ++w) {
    threads.emplace_back([w, &made] {
      for (int i = 0; i < 500; ++i) made[w].push_back(torch::full({1 + (i * 37 + w) % 3000}, static_cast<float>(w)));
    });
  }
  for (auto& t : threads) t.join();
  threads.clear();
  for (int w = 0; w < 4; ++w) {
    threads.emplace_back([w, &made] {
      std::vector<torch::Tensor> mine = std::move(made[(w + 1) % 4]);
      for (const torch::Tensor& t : mine) {
        if (!torch::all(t == static_cast<float>((w + 1) % 4)).item<bool>()) ADD_FAILURE() << "a block was overwritten";
      }
    });
  }
  for (auto& t : threads) t.join();
}

}  // namespace
}  // namespace ar
