// StateArchive: every kind of value round-trips exactly, verification changes nothing and names
// what does not match, and an Adam restored from a checkpoint continues bit for bit.
#include "models/mlp.h"
#include "models/state.h"
#include "models/training.h"
#include "framework/seeding.h"
#include "tests/support/temp_dir.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

namespace ar {
namespace {

namespace fs = std::filesystem;

// One directory for the process, removed at its exit.
std::string temp_path(const std::string& name) {
  static const test_support::TempDir dir("ar_state_test");
  return dir.file(name);
}

// Everything one archive can hold, with a serialize() of its own as the classes have.
struct Everything {
  torch::Tensor kept = torch::zeros({2, 3});
  torch::Tensor replaced;  // undefined
  torch::Tensor ring = torch::zeros({5, 2});
  int64_t rows = 0, count = 0;
  uint64_t seed = 0;
  double x = 0.0, nan = 0.0;
  bool flag = false;
  std::string name;
  at::Generator gen = make_generator(1);
  void serialize(StateArchive& a) {
    StateArchive::Scope s(a, "all");
    a.tensor("kept", kept);
    a.replace("replaced", replaced);
    a.rows("ring", ring, rows);
    a.value("count", count);
    a.value("seed", seed);
    a.value("x", x);
    a.value("nan", nan);
    a.value("flag", flag);
    a.text("name", name);
    a.expect("kind", "everything");
    a.generator("gen", gen);
  }
};

Everything filled() {
  Everything e;
  e.kept = torch::arange(6, torch::kFloat32).reshape({2, 3}) / 7;
  e.replaced = torch::tensor({1.5, -2.0}, torch::kFloat64);
  e.ring.narrow(0, 0, 3).copy_(torch::arange(6, torch::kFloat32).reshape({3, 2}));
  e.rows = 3;
  e.count = -42;
  e.seed = 0xFFFFFFFFFFFFFFFFULL;
  e.x = 0.1 + 0.2;
  e.nan = std::numeric_limits<double>::quiet_NaN();
  e.flag = true;
  e.name = std::string("a\nb\0c", 5);
  for (int i = 0; i < 7; ++i) torch::randn({3}, e.gen);  // move the generator, normal cache included
  return e;
}

TEST(StateArchive, EveryKindRoundTripsExactlyAndKeptTensorsKeepTheirStorage) {
  Everything saved = filled();
  StateArchive out;
  saved.serialize(out);
  const std::string path = temp_path("all.pt");
  out.save(path);

  Everything loaded;
  const void* storage = loaded.kept.data_ptr();
  StateArchive in = StateArchive::read(path);
  in.set_mode(StateArchive::Mode::kLoad);
  loaded.serialize(in);
  in.check_all_visited();

  EXPECT_EQ(loaded.kept.data_ptr(), storage);
  EXPECT_TRUE(torch::equal(loaded.kept, saved.kept));
  EXPECT_TRUE(torch::equal(loaded.replaced, saved.replaced));
  EXPECT_EQ(loaded.rows, 3);
  EXPECT_TRUE(torch::equal(loaded.ring.narrow(0, 0, 3), saved.ring.narrow(0, 0, 3)));
  EXPECT_TRUE(torch::equal(loaded.ring.narrow(0, 3, 2), torch::zeros({2, 2})));
  EXPECT_EQ(loaded.count, -42);
  EXPECT_EQ(loaded.seed, saved.seed);
  EXPECT_EQ(loaded.x, saved.x);  // bit for bit, not approximately
  EXPECT_TRUE(std::isnan(loaded.nan));
  EXPECT_TRUE(loaded.flag);
  EXPECT_EQ(loaded.name, saved.name);
  // Both generators continue with the same draws, normal cache included.
  EXPECT_TRUE(torch::equal(torch::randn({5}, loaded.gen), torch::randn({5}, saved.gen)));
}

TEST(StateArchive, AnUndefinedTensorComesBackUndefined) {
  Everything saved = filled();
  saved.replaced = torch::Tensor();
  StateArchive out;
  saved.serialize(out);
  const std::string path = temp_path("undefined.pt");
  out.save(path);
  Everything loaded = filled();
  StateArchive in = StateArchive::read(path);
  in.set_mode(StateArchive::Mode::kLoad);
  loaded.serialize(in);
  EXPECT_FALSE(loaded.replaced.defined());
}

TEST(StateArchive, VerifyingChangesNothingAndNamesTheKeyThatDiffers) {
  Everything saved = filled();
  StateArchive out;
  saved.serialize(out);
  const std::string path = temp_path("verify.pt");
  out.save(path);

  Everything fresh;
  StateArchive in = StateArchive::read(path);
  fresh.serialize(in);  // kVerify
  EXPECT_EQ(fresh.count, 0);
  EXPECT_EQ(fresh.rows, 0);
  EXPECT_FALSE(fresh.replaced.defined());
  EXPECT_TRUE(torch::equal(fresh.kept, torch::zeros({2, 3})));

  Everything wrong;
  wrong.kept = torch::zeros({3, 2});
  StateArchive again = StateArchive::read(path);
  try {
    wrong.serialize(again);
    FAIL() << "a shape mismatch was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("all.kept"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("[3, 2]"), std::string::npos) << e.what();
  }
}

TEST(StateArchive, AnExpectedTextThatDiffersIsAnError) {
  StateArchive out;
  out.expect("agent", "vlearning");
  const std::string path = temp_path("expect.pt");
  out.save(path);
  StateArchive in = StateArchive::read(path);
  EXPECT_THROW(in.expect("agent", "dynaq"), std::runtime_error);
  StateArchive ok = StateArchive::read(path);
  EXPECT_NO_THROW(ok.expect("agent", "vlearning"));
}

TEST(StateArchive, KeysNobodyVisitedAndMissingKeysAreErrors) {
  StateArchive out;
  int64_t a = 1, b = 2;
  out.value("a", a);
  out.value("b", b);
  const std::string path = temp_path("extra.pt");
  out.save(path);
  StateArchive in = StateArchive::read(path);
  in.value("a", a);
  try {
    in.check_all_visited();
    FAIL() << "an unvisited key was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(" b"), std::string::npos) << e.what();
  }
  int64_t c = 0;
  EXPECT_THROW(in.value("c", c), std::runtime_error);
}

TEST(StateArchive, ARowsTensorLongerThanTheRingIsAnError) {
  StateArchive out;
  torch::Tensor big = torch::zeros({6, 2});
  int64_t rows = 6;
  out.rows("ring", big, rows);
  const std::string path = temp_path("rows.pt");
  out.save(path);
  StateArchive in = StateArchive::read(path);
  torch::Tensor small = torch::zeros({5, 2});
  int64_t n = 0;
  EXPECT_THROW(in.rows("ring", small, n), std::runtime_error);
}

TEST(StateArchive, AFileThatIsNoArchiveIsAnErrorNamingIt) {
  const std::string path = temp_path("garbage.pt");
  std::ofstream(path) << "not a checkpoint";
  try {
    StateArchive::read(path);
    FAIL() << "garbage was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  EXPECT_THROW(StateArchive::read(temp_path("absent.pt")), std::runtime_error);
}

TEST(StateArchive, SavingLeavesNoTemporaryFile) {
  const fs::path dir = fs::path(temp_path("atomic")).parent_path() / "atomic_dir";
  fs::create_directories(dir);
  StateArchive out;
  int64_t v = 3;
  out.value("v", v);
  out.save((dir / "c.pt").string());
  out.save((dir / "c.pt").string());  // over an existing one
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(e.path().filename(), "c.pt");
  }
  EXPECT_EQ(files, 1);
}

// The pitfall of issue 13: a restored net must keep learning through its (restored) Adam.
TEST(StateArchive, AdamRestoredWithItsNetContinuesBitForBit) {
  const auto make = [](uint64_t seed) {
    at::Generator g = make_generator(seed);
    return Mlp(MlpOptions(3, 1).hidden(8).hidden_layers(2), g);
  };
  const torch::Tensor x = torch::linspace(-1, 1, 12).reshape({4, 3});
  const torch::Tensor y = torch::ones({4, 1});
  const auto steps = [&](Mlp& net, Adam& opt, int n) {
    for (int i = 0; i < n; ++i) optimize(opt, torch::mse_loss(net->forward(x), y));
  };
  Mlp net = make(1);
  Adam opt(*net, 1e-2, "net");
  steps(net, opt, 3);
  StateArchive out;
  out.module("net", *net);
  out.object("opt", opt);
  const std::string path = temp_path("adam.pt");
  out.save(path);
  steps(net, opt, 4);

  Mlp other = make(2);  // other initial weights: everything must come from the file
  Adam other_opt(*other, 1e-2, "net");
  StateArchive in = StateArchive::read(path);
  in.set_mode(StateArchive::Mode::kLoad);
  in.module("net", *other);
  in.object("opt", other_opt);
  in.check_all_visited();
  EXPECT_EQ(other_opt.steps(), 3);
  steps(other, other_opt, 4);
  EXPECT_TRUE(torch::equal(other_opt.flat_parameters(), opt.flat_parameters()));
}

}  // namespace
}  // namespace ar
