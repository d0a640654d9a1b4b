// Seeding: derived streams are reproducible and independent.
#include "framework/seeding.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <set>

namespace ar {
namespace {

TEST(Seeding, DerivedSeedsAreReproducibleAndDistinctPerStream) {
  std::set<uint64_t> seen;
  for (uint64_t seed : {0ULL, 1ULL, 2ULL, 12345ULL}) {
    for (RngStream s : {RngStream::kEnv, RngStream::kExploration, RngStream::kModelInit, RngStream::kDropout,
                        RngStream::kReplay}) {
      EXPECT_EQ(derive_seed(seed, s), derive_seed(seed, s));
      seen.insert(derive_seed(seed, s));
    }
  }
  EXPECT_EQ(seen.size(), 20u);
}

TEST(Seeding, SameSeedTwiceGivesIdenticalTensorsFromEveryStream) {
  RunRngs a(7), b(7), c(8);
  auto draw = [](RunRngs& r) {
    return torch::cat({torch::rand({4}, r.exploration), torch::rand({4}, r.model_init), torch::rand({4}, r.dropout),
                       torch::rand({4}, r.replay)});
  };
  const torch::Tensor ta = draw(a), tb = draw(b), tc = draw(c);
  EXPECT_TRUE(torch::equal(ta, tb));
  EXPECT_FALSE(torch::equal(ta, tc));
  EXPECT_EQ(a.env_seed, b.env_seed);
  // The four streams of one run differ from each other.
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) EXPECT_FALSE(torch::equal(ta.narrow(0, 4 * i, 4), ta.narrow(0, 4 * j, 4)));
}

TEST(Seeding, LibraryDrawsLeaveTheGlobalGeneratorAlone) {
  torch::manual_seed(5);
  const torch::Tensor expected = torch::rand({3});
  torch::manual_seed(5);
  RunRngs r(1);
  (void)torch::rand({10}, r.dropout);
  (void)uniform01(r.exploration);
  EXPECT_TRUE(torch::equal(torch::rand({3}), expected));
}

TEST(Seeding, Uniform01AndUniformIntCoverTheirRanges) {
  at::Generator g = make_generator(3);
  double lo = 1, hi = 0, sum = 0;
  int counts[3] = {0, 0, 0};
  const int n = 30000;
  for (int i = 0; i < n; ++i) {
    const double u = uniform01(g);
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    sum += u;
    ++counts[uniform_int(g, 3)];
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, 1.0);
  EXPECT_NEAR(sum / n, 0.5, 0.01);  // sd of the mean 0.0017
  for (int c : counts) EXPECT_NEAR(c, 10000, 400);  // sd 82
  EXPECT_THROW(uniform_int(g, 0), std::invalid_argument);
}

}  // namespace
}  // namespace ar
