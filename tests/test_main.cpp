// gtest main for every test executable: tests run single-threaded, like the experiment mains,
// so that results (and timings) do not depend on the core count.
#include "framework/runtime.h"

#include <gtest/gtest.h>

int main(int argc, char** argv) {
  ar::configure_threads(1);
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
