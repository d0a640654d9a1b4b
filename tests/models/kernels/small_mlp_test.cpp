// Both builds of the small-MLP kernel against a plain double-precision reference, on any CPU
// (the AVX2 build only where the CPU has it).
#include "models/kernels/builds.h"
#include "models/kernels/small_mlp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace ar::kernels {
namespace {

struct Case {
  int64_t k, b;
  std::vector<int64_t> widths;  // in, hidden..., out
  bool shared_input, masked;
};

void check_case(const Case& c, decltype(&small_mlp_generic) build, const char* name) {
  std::mt19937 rng(static_cast<unsigned>(c.k * 100 + c.b + c.widths.size()));
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::bernoulli_distribution drop(0.2);
  const auto n_layers = static_cast<int64_t>(c.widths.size()) - 1;
  std::vector<std::vector<float>> w(n_layers), bias(n_layers), masks(n_layers);
  std::vector<DenseLayer> layers;
  for (int64_t l = 0; l < n_layers; ++l) {
    w[l].resize(c.widths[l] * c.widths[l + 1]);
    bias[l].resize(c.widths[l + 1]);
    for (float& v : w[l]) v = u(rng);
    for (float& v : bias[l]) v = u(rng);
    masks[l].resize(c.k * c.widths[l + 1]);
    for (float& m : masks[l]) m = drop(rng) ? 0.0f : 1.25f;
    layers.push_back({w[l].data(), bias[l].data(), c.widths[l], c.widths[l + 1]});
  }
  const int64_t in = c.widths.front(), out_dim = c.widths.back();
  const int64_t x_rows = c.shared_input ? c.b : c.k * c.b;
  std::vector<float> x(x_rows * in);
  for (float& v : x) v = 2 * u(rng);
  std::vector<const float*> mask_ptrs;
  for (const auto& m : masks) mask_ptrs.push_back(m.data());
  std::vector<float> out(c.k * c.b * out_dim, -7.0f);
  build(x.data(), c.k, c.b, c.shared_input ? 0 : c.b * in, layers.data(), n_layers,
        c.masked ? mask_ptrs.data() : nullptr, out.data());
  for (int64_t s = 0; s < c.k; ++s) {
    for (int64_t r = 0; r < c.b; ++r) {
      const float* xr = x.data() + (c.shared_input ? r : s * c.b + r) * in;
      std::vector<double> h(xr, xr + in);
      for (int64_t l = 0; l < n_layers; ++l) {
        std::vector<double> y(c.widths[l + 1]);
        for (int64_t o = 0; o < c.widths[l + 1]; ++o) {
          double z = bias[l][o];
          for (int64_t j = 0; j < c.widths[l]; ++j) z += w[l][o * c.widths[l] + j] * h[j];
          if (l + 1 < n_layers) z = std::tanh(z) * (c.masked ? masks[l][s * c.widths[l + 1] + o] : 1.0);
          y[o] = z;
        }
        h = y;
      }
      for (int64_t o = 0; o < out_dim; ++o) {
        ASSERT_NEAR(out[(s * c.b + r) * out_dim + o], h[o], 1e-5 * (1.0 + std::abs(h[o])))
            << name << " k " << c.k << " b " << c.b << " layers " << n_layers << " shared " << c.shared_input
            << " masked " << c.masked << " at (" << s << ", " << r << ", " << o << ")";
      }
    }
  }
}

TEST(SmallMlp, EveryBuildMatchesAPlainReference) {
  // f's and r's shapes (6 -> 8 -> 8 -> 4, 10 -> 8 -> 8 -> 1), a deeper net of uneven widths, a
  // single linear layer, one sample, and a shared input with and without masks.
  const std::vector<Case> cases = {{10, 32, {6, 8, 8, 4}, true, true},   {10, 32, {6, 8, 8, 4}, false, true},
                                   {3, 5, {10, 8, 8, 1}, false, false},  {4, 3, {3, 5, 7, 9, 2}, true, true},
                                   {2, 4, {3, 2}, false, false},         {1, 7, {4, 16, 3}, true, true},
                                   {5, 2, {6, 8, 8, 4}, true, false},    {10, 32, {9, 32, 32, 6}, true, true},
                                   {10, 33, {4, 8, 8, 3}, false, true},  {3, 9, {5, 24, 40, 56}, false, true},
                                   {2, 5, {7, 48, 63, 64}, true, false}, {2, 3, {3, 65, 2}, false, false}};
  for (const Case& c : cases) {
    check_case(c, small_mlp_generic, "generic");
    if (cpu_has_avx2_fma()) check_case(c, small_mlp_avx2, "avx2");
  }
}

// One linear layer of every width the vector paths take (4 to 64, padded to a multiple of 8
// above 4), bit for bit against the chain bias + x_0 w_0 + x_1 w_1 + ... in float: the avx2
// build contracts each step into one multiply-add, the generic build rounds the product and the
// sum separately. Eight rows: whole groups of the kernels' row blocking (the rows after the last
// group take the scalar loop, whose rounding is the compiler's).
__attribute__((optimize("fp-contract=off"))) float plain_step(float acc, float x, float w) { return acc + x * w; }

TEST(SmallMlp, VectorPathsSumInOrder) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const int64_t in = 9, rows = 8;
  for (int64_t out = 4; out <= 64; ++out) {
    std::vector<float> w(out * in), bias(out), x(rows * in);
    for (float& v : w) v = u(rng);
    for (float& v : bias) v = u(rng);
    for (float& v : x) v = u(rng);
    const DenseLayer layer{w.data(), bias.data(), in, out};
    for (const bool fma : {false, true}) {
      if (fma && !cpu_has_avx2_fma()) continue;
      std::vector<float> y(rows * out, -7.0f);
      (fma ? small_mlp_avx2 : small_mlp_generic)(x.data(), 1, rows, 0, &layer, 1, nullptr, y.data());
      for (int64_t r = 0; r < rows; ++r) {
        for (int64_t o = 0; o < out; ++o) {
          float z = bias[o];
          for (int64_t j = 0; j < in; ++j) {
            z = fma ? std::fma(x[r * in + j], w[o * in + j], z) : plain_step(z, x[r * in + j], w[o * in + j]);
          }
          ASSERT_EQ(y[r * out + o], z) << (fma ? "avx2" : "generic") << " width " << out << " at (" << r << ", " << o << ")";
        }
      }
    }
  }
}

}  // namespace
}  // namespace ar::kernels
