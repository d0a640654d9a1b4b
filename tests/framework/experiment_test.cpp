// Comparison runner: CSV round trip, confidence intervals, aggregation, resume.
#include "framework/experiment.h"
#include "models/training.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

namespace ar {
namespace {

namespace fs = std::filesystem;

std::vector<EpisodeMetrics> fake_episodes(int64_t n, double base) {
  std::vector<EpisodeMetrics> out;
  for (int64_t e = 0; e < n; ++e) {
    EpisodeMetrics m;
    m.episode = e;
    m.return_ = base + static_cast<double>(e);
    m.length = static_cast<int64_t>(m.return_);
    m.mean_horizon = e == 0 ? std::nan("") : 2.5;
    m.mean_model_error = 0.125;
    m.mean_value_error = 1.0 / 3.0;
    m.wall_seconds = 0.5;
    m.steps_per_second = m.length / 0.5;
    m.terminated = e % 2 == 0;
    m.truncated = !m.terminated;
    out.push_back(m);
  }
  return out;
}

class ExperimentTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ar_experiment_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ExperimentTest, EpisodeCsvRoundTripsExactlyIncludingNaN) {
  const auto episodes = fake_episodes(4, 10.0);
  const fs::path p = dir_ / "e.csv";
  fs::create_directories(dir_);
  std::ofstream(p) << episodes_csv(episodes);
  const auto back = read_episodes_csv(p.string());
  ASSERT_EQ(back.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(back[i].return_, episodes[i].return_);
    EXPECT_EQ(back[i].length, episodes[i].length);
    EXPECT_EQ(back[i].mean_value_error, episodes[i].mean_value_error);
    EXPECT_EQ(back[i].terminated, episodes[i].terminated);
  }
  EXPECT_TRUE(std::isnan(back[0].mean_horizon));
}

TEST(EpisodesJsonl, OneObjectPerEpisodeWithNullForNonFiniteValues) {
  auto episodes = fake_episodes(2, 10.0);
  episodes[1].mean_value_error = std::numeric_limits<double>::infinity();
  const std::string text = episodes_jsonl({"adaptive:c=0.5", 3}, episodes);
  EXPECT_EQ(text,
            "{\"strategy\":\"adaptive:c=0.5\",\"seed\":3,\"episode\":0,\"return\":10,\"length\":10,"
            "\"mean_horizon\":null,\"mean_model_error\":0.125,\"mean_value_error\":0.33333333333333331,"
            "\"wall_seconds\":0.5,\"steps_per_s\":20,\"terminated\":true,\"truncated\":false}\n"
            "{\"strategy\":\"adaptive:c=0.5\",\"seed\":3,\"episode\":1,\"return\":11,\"length\":11,"
            "\"mean_horizon\":2.5,\"mean_model_error\":0.125,\"mean_value_error\":null,"
            "\"wall_seconds\":0.5,\"steps_per_s\":22,\"terminated\":false,\"truncated\":true}\n");
  EXPECT_NE(episodes_jsonl({"a\"b", 0}, episodes).find("\"a\\\"b\""), std::string::npos) << "quotes are escaped";
}

TEST_F(ExperimentTest, MalformedOrMissingCsvIsReportedWithPathAndLine) {
  fs::create_directories(dir_);
  const fs::path p = dir_ / "bad.csv";
  std::ofstream(p) << episodes_csv(fake_episodes(2, 1.0)) << "3,x,1,1,1,1,1,1,0,0\n";
  try {
    read_episodes_csv(p.string());
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 4"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_episodes_csv((dir_ / "missing.csv").string()), std::runtime_error);
}

TEST(MeanCi, UsesTheStudentTQuantile) {
  const MeanCi r = mean_ci({1.0, 2.0, 3.0});
  EXPECT_DOUBLE_EQ(r.mean, 2.0);
  EXPECT_NEAR(r.ci95, 4.303 / std::sqrt(3.0), 1e-9);
  EXPECT_EQ(r.n, 3);
  const MeanCi one = mean_ci({5.0, std::nan("")});
  EXPECT_EQ(one.n, 1);
  EXPECT_TRUE(std::isnan(one.ci95));
  EXPECT_DOUBLE_EQ(t_quantile_975(31), 2.040);
  EXPECT_DOUBLE_EQ(t_quantile_975(1000), 1.984);
  EXPECT_THROW(t_quantile_975(0), std::invalid_argument);
}

TEST(Aggregate, AveragesAcrossSeedsPerStrategyAndEpisode) {
  std::vector<RunRecord> runs = {{{"a", 0}, fake_episodes(3, 10.0), false, ""},
                                 {{"a", 1}, fake_episodes(3, 20.0), false, ""},
                                 {{"b", 0}, fake_episodes(2, 0.0), false, ""}};
  const auto rows = aggregate(runs, {"b", "a"});
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[0].strategy, "b");
  EXPECT_EQ(rows[2].strategy, "a");
  EXPECT_DOUBLE_EQ(rows[2].ret.mean, 15.0);
  EXPECT_NEAR(rows[2].ret.ci95, 12.706 * std::sqrt(50.0) / std::sqrt(2.0), 1e-9);
  EXPECT_EQ(rows[2].seeds, 2);
  EXPECT_TRUE(std::isnan(rows[2].horizon.mean));  // episode 0 has no horizon
  EXPECT_DOUBLE_EQ(rows[3].horizon.mean, 2.5);
  const std::string csv = aggregate_csv(rows);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "strategy,episode,seeds,return_mean,return_ci95,length_mean,horizon_mean,horizon_ci95,model_error_mean,"
            "model_error_ci95,value_error_mean,value_error_ci95");
  const std::string md = summary_markdown(runs, {"a", "b"}, "T", "scale line");
  EXPECT_NE(md.find("| a | 2 | 16.0 ±"), std::string::npos) << md;
  EXPECT_NE(md.find("scale line"), std::string::npos);
}

TEST_F(ExperimentTest, ResumesCompletedRunsAndRedoesPartialOnes) {
  const std::vector<RunSpec> specs = {{"x", 0}, {"x", 1}, {"y", 0}};
  ComparisonOptions o;
  o.out = dir_.string();
  o.jobs = 2;
  o.episodes = 3;
  o.progress_seconds = 0.05;
  std::atomic<int> calls{0};
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback& cb) {
    ++calls;
    auto eps = fake_episodes(3, static_cast<double>(s.seed));
    for (const auto& m : eps) cb(m);
    return eps;
  };
  const auto first = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 3);
  for (const auto& r : first) EXPECT_FALSE(r.resumed);
  for (const auto& s : specs) EXPECT_TRUE(fs::exists(run_csv_path(o.out, s)));
  // A run cut short on disk (2 of 3 episodes) is redone; the others are reused.
  std::ofstream(run_csv_path(o.out, specs[1])) << episodes_csv(fake_episodes(2, 1.0));
  const auto second = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 4);
  EXPECT_TRUE(second[0].resumed);
  EXPECT_FALSE(second[1].resumed);
  EXPECT_EQ(second[1].episodes.size(), 3u);
  EXPECT_EQ(second[2].episodes[1].return_, first[2].episodes[1].return_);
}

TEST_F(ExperimentTest, ADivergedRunIsRecordedAsFailedAndTheOthersGoOn) {
  ComparisonOptions o;
  o.out = dir_.string();
  o.jobs = 2;
  o.episodes = 3;
  o.progress_seconds = 0.05;
  std::atomic<int> calls{0};
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback& cb) {
    ++calls;
    if (s.strategy == "y" && s.seed == 1) throw DivergenceError("V loss", "V loss is inf (episode 1, env step 40)");
    auto eps = fake_episodes(3, static_cast<double>(s.seed));
    for (const auto& m : eps) cb(m);
    return eps;
  };
  const std::vector<RunSpec> specs = {{"x", 0}, {"x", 1}, {"y", 0}, {"y", 1}};
  const auto records = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 4);
  for (size_t i = 0; i < 3; ++i) EXPECT_FALSE(records[i].failed()) << i;
  ASSERT_TRUE(records[3].failed());
  EXPECT_TRUE(records[3].episodes.empty());
  EXPECT_NE(records[3].failure.find("V loss is inf"), std::string::npos);
  EXPECT_TRUE(fs::exists(run_failure_path(o.out, specs[3])));
  EXPECT_FALSE(fs::exists(run_csv_path(o.out, specs[3])));
  const std::string report = failed_runs_report(records);
  EXPECT_EQ(report, "- y seed 1: V loss is inf (episode 1, env step 40)\n");
  // The summary counts it and lists it; the means come from the completed runs only.
  const std::string md = summary_markdown(records, {"x", "y"}, "t", "s");
  EXPECT_NE(md.find("| y | 1 + 1 failed |"), std::string::npos) << md;
  EXPECT_NE(md.find("**Failed runs**"), std::string::npos) << md;
  // A resume keeps it failed and runs nothing.
  const auto again = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 4);
  EXPECT_TRUE(again[3].failed());
  EXPECT_EQ(again[3].failure, records[3].failure);
}

TEST_F(ExperimentTest, ResumeRedoesRunsWhoseCsvDoesNotValidate) {
  ComparisonOptions o;
  o.out = dir_.string();
  o.jobs = 1;
  o.episodes = 3;
  std::atomic<int> calls{0};
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback& cb) {
    ++calls;
    auto eps = fake_episodes(3, static_cast<double>(s.seed));
    for (const auto& m : eps) cb(m);
    return eps;
  };
  const std::vector<RunSpec> specs = {{"x", 0}, {"x", 1}, {"x", 2}};
  run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 3);
  // Duplicate episode ids in one, an infinite return in another: both redone; the third reused.
  auto dup = fake_episodes(3, 0.0);
  dup[2].episode = 1;
  std::ofstream(run_csv_path(o.out, specs[0])) << episodes_csv(dup);
  auto inf = fake_episodes(3, 1.0);
  inf[1].return_ = std::numeric_limits<double>::infinity();
  std::ofstream(run_csv_path(o.out, specs[1])) << episodes_csv(inf);
  const auto again = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 5);
  EXPECT_FALSE(again[0].resumed);
  EXPECT_FALSE(again[1].resumed);
  EXPECT_TRUE(again[2].resumed);
  EXPECT_EQ(read_episodes_csv(run_csv_path(o.out, specs[0]))[2].episode, 2);
  EXPECT_THROW(validate_episodes(dup, "p"), std::runtime_error);
  EXPECT_THROW(validate_episodes(inf, "p"), std::runtime_error);
  EXPECT_NO_THROW(validate_episodes(fake_episodes(3, 0.0), "p"));
}

TEST_F(ExperimentTest, ClaimingAFolderLocksItAndRemovesStaleTemporaries) {
  const fs::path run_dir = dir_ / "x" / "seed_0";
  fs::create_directories(run_dir);
  std::ofstream(run_dir / "episodes.csv.tmp.AbC123") << "half a file";
  std::ofstream(dir_ / "summary.md.tmp.XyZ789") << "half";
  std::ofstream(dir_ / "notes.tmp.txt") << "the user's";        // not ours: kept
  std::ofstream(run_dir / "episodes.csv.tmp.toolong1") << "x";  // not mkstemp's pattern: kept
  claim_output_folder(dir_.string(), "config A\n");
  EXPECT_FALSE(fs::exists(run_dir / "episodes.csv.tmp.AbC123"));
  EXPECT_FALSE(fs::exists(dir_ / "summary.md.tmp.XyZ789"));
  EXPECT_TRUE(fs::exists(dir_ / "notes.tmp.txt"));
  EXPECT_TRUE(fs::exists(run_dir / "episodes.csv.tmp.toolong1"));
  // A configuration mismatch is refused before anything is removed.
  std::ofstream(run_dir / "episodes.csv.tmp.QqQqQq") << "half";
  EXPECT_THROW(claim_output_folder(dir_.string(), "config B\n"), std::invalid_argument);
  EXPECT_TRUE(fs::exists(run_dir / "episodes.csv.tmp.QqQqQq"));
  EXPECT_TRUE(fs::exists(dir_ / ".lock"));
  // The same process may claim it again (a main that resumes); a different config may not.
  EXPECT_NO_THROW(claim_output_folder(dir_.string(), "config A\n"));
  EXPECT_FALSE(fs::exists(run_dir / "episodes.csv.tmp.QqQqQq"));
  EXPECT_THROW(claim_output_folder("", "config A\n"), std::invalid_argument);
  // Another process on the same folder: tests/experiments/hostile_inputs.py starts two at once.
}

TEST(MeanCi, SkipsNotEvaluatedEntriesButNeverDropsAnInfinity) {
  const double inf = std::numeric_limits<double>::infinity();
  const MeanCi a = mean_ci({1.0, std::nan(""), 3.0});
  EXPECT_DOUBLE_EQ(a.mean, 2.0);
  EXPECT_EQ(a.n, 2);
  const MeanCi b = mean_ci({1.0, inf, 3.0});
  EXPECT_EQ(b.mean, inf);
  EXPECT_EQ(b.n, 3);
  EXPECT_TRUE(std::isnan(b.ci95));
  EXPECT_TRUE(std::isnan(mean_ci({inf, -inf}).mean));
}

TEST_F(ExperimentTest, AFailingRunIsRethrownAndFinishedRunsStayOnDisk) {
  ComparisonOptions o;
  o.out = dir_.string();
  o.jobs = 1;
  o.episodes = 2;
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback&) {
    if (s.seed == 1) throw std::runtime_error("boom");
    return fake_episodes(2, 0.0);
  };
  EXPECT_THROW(run_comparison({{"x", 0}, {"x", 1}}, o, run), std::runtime_error);
  EXPECT_TRUE(fs::exists(run_csv_path(o.out, {"x", 0})));
  EXPECT_FALSE(fs::exists(run_csv_path(o.out, {"x", 1})));
}

}  // namespace
}  // namespace ar
