// Atomic result files.
#include "framework/io.h"
#include "tests/support/temp_dir.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace ar {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class IoTest : public ::testing::Test {
 protected:
  // Each test gets a fresh scratch folder, and dir_ inside it does not exist yet: the code under
  // test must create it.
  test_support::TempDir scratch_{"ar_io_test"};
  const fs::path dir_ = scratch_.path() / "t";
};

TEST_F(IoTest, WritesCreatingParentsAndLeavesNoTemporaryFiles) {
  const fs::path p = dir_ / "a" / "b" / "out.csv";
  write_file_atomic(p.string(), "x,y\n1,2\n");
  EXPECT_EQ(read(p), "x,y\n1,2\n");
  write_file_atomic(p.string(), "replaced\n");
  EXPECT_EQ(read(p), "replaced\n");
  int files = 0;
  for (const auto& e : fs::directory_iterator(p.parent_path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST_F(IoTest, AFailedWriteKeepsTheOldFileAndNamesThePath) {
  const fs::path p = dir_ / "keep.txt";
  write_file_atomic(p.string(), "old\n");
  // A directory where the target should be: the rename fails, the old content survives.
  const fs::path blocked = dir_ / "blocked";
  fs::create_directories(blocked / "child");
  try {
    write_file_atomic(blocked.string(), "new\n");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(blocked.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(blocked));
  EXPECT_EQ(read(p), "old\n");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file();
  EXPECT_EQ(files, 1) << "temporary file left behind";
}

TEST(CsvWriter, FormatsRowsAndRejectsRaggedOnes) {
  CsvWriter w({"a", "b"});
  w.add_row({CsvWriter::cell(0.1), CsvWriter::cell(42LL)});
  EXPECT_EQ(w.text(), "a,b\n0.10000000000000001,42\n");
  EXPECT_THROW(w.add_row({"1"}), std::invalid_argument);
}

TEST(ExecutableDataFile, IsShareAdaptiveRolloutBesideTheExecutablesFolder) {
  const std::string p = executable_data_file("plot_returns.gp");
  ASSERT_FALSE(p.empty()) << "/proc/self/exe is readable on Linux";
  const std::string tail = "/share/adaptive_rollout/plot_returns.gp";
  ASSERT_GE(p.size(), tail.size());
  EXPECT_EQ(p.substr(p.size() - tail.size()), tail) << p;
  // build/tests/framework_tests -> build/share/...: one level up from the executable's folder.
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe");
  EXPECT_EQ(std::filesystem::path(p).parent_path().parent_path().parent_path(), exe.parent_path().parent_path()) << p;
}

}  // namespace
}  // namespace ar
