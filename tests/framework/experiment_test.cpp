// Comparison runner: CSV round trip, confidence intervals, aggregation, resume.
#include "framework/experiment.h"
#include "framework/rollout.h"
#include "models/training.h"
#include "tests/support/temp_dir.h"

#include <gtest/gtest.h>

#include <algorithm>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <map>
#include <mutex>
#include <thread>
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
    m.mean_sim_trained = e == 0 ? std::nan("") : 12.0 + static_cast<double>(e);
    m.mean_value_divisor = 0.75;
    m.mean_value_variance = 0.1;
    m.policy_change = e == 0 ? std::nan("") : 0.25;
    m.mean_novelty = 1.5;
    m.mean_real_novelty = 0.5;
    out.push_back(m);
  }
  return out;
}

// A run function that counts its calls and returns fake_episodes(n, seed), reporting each episode.
RunFunction counting_run(std::atomic<int>& calls, int64_t n) {
  return [&calls, n](const RunSpec& s, const EpisodeCallback& cb) -> RunResult {
    ++calls;
    auto eps = fake_episodes(n, static_cast<double>(s.seed));
    for (const auto& m : eps) cb(m);
    return eps;
  };
}

class ExperimentTest : public ::testing::Test {
 protected:
  // Each test gets a fresh scratch folder, and dir_ inside it does not exist yet: the code under
  // test must create it.
  test_support::TempDir scratch_{"ar_experiment_test"};
  const fs::path dir_ = scratch_.path() / "t";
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
    EXPECT_EQ(back[i].mean_value_divisor, episodes[i].mean_value_divisor);
    EXPECT_EQ(back[i].mean_value_variance, episodes[i].mean_value_variance);
    EXPECT_EQ(back[i].mean_novelty, 1.5);
    EXPECT_EQ(back[i].mean_real_novelty, 0.5);
  }
  EXPECT_TRUE(std::isnan(back[0].policy_change));
  EXPECT_EQ(back[2].policy_change, 0.25);
  EXPECT_TRUE(std::isnan(back[0].mean_horizon));
  EXPECT_TRUE(std::isnan(back[0].mean_sim_trained));
  EXPECT_EQ(back[3].mean_sim_trained, 15.0);
}

TEST_F(ExperimentTest, EpisodeCsvWithoutTheDiagnosticColumnsIsReadWithThemNaN) {
  // The format before the diagnostics: runs completed then are aggregated with the new ones.
  fs::create_directories(dir_);
  const fs::path p = dir_ / "v1.csv";
  std::ofstream(p) << "episode,return,length,mean_horizon,mean_model_error,mean_value_error,wall_seconds,"
                      "steps_per_s,terminated,truncated\n0,21,21,nan,nan,nan,0.5,42,1,0\n1,30,30,2.5,0.125,0.25,0.5,60,1,0\n";
  const auto back = read_episodes_csv(p.string());
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].return_, 30.0);
  EXPECT_EQ(back[1].mean_value_error, 0.25);
  EXPECT_TRUE(back[1].truncated == false && back[1].terminated);
  EXPECT_TRUE(std::isnan(back[1].mean_sim_trained) && std::isnan(back[1].mean_value_divisor) &&
              std::isnan(back[1].mean_value_variance));
  // A v1 header with a v2 row is malformed, named by line.
  std::ofstream(p, std::ios::app) << "2,30,30,2.5,0.125,0.25,0.5,60,1,0,12,1,1\n";
  EXPECT_THROW(read_episodes_csv(p.string()), std::runtime_error);
  // The format before the probe and novelty columns (v2): read with those NaN.
  const fs::path p2 = dir_ / "v2.csv";
  std::ofstream(p2) << "episode,return,length,mean_horizon,mean_model_error,mean_value_error,wall_seconds,"
                       "steps_per_s,terminated,truncated,mean_sim_trained,value_divisor,mean_value_variance\n"
                       "0,21,21,2.5,0.125,0.25,0.5,42,1,0,12,0.75,0.1\n";
  const auto v2 = read_episodes_csv(p2.string());
  ASSERT_EQ(v2.size(), 1u);
  EXPECT_EQ(v2[0].mean_sim_trained, 12.0);
  EXPECT_EQ(v2[0].mean_value_divisor, 0.75);
  EXPECT_TRUE(std::isnan(v2[0].policy_change) && std::isnan(v2[0].mean_novelty) && std::isnan(v2[0].mean_real_novelty));
}

TEST(EpisodesJsonl, OneObjectPerEpisodeWithNullForNonFiniteValues) {
  auto episodes = fake_episodes(2, 10.0);
  episodes[1].mean_value_error = std::numeric_limits<double>::infinity();
  const std::string text = episodes_jsonl({"adaptive:c=0.5", 3}, episodes);
  EXPECT_EQ(text,
            "{\"strategy\":\"adaptive:c=0.5\",\"seed\":3,\"episode\":0,\"return\":10,\"length\":10,"
            "\"mean_horizon\":null,\"mean_model_error\":0.125,\"mean_value_error\":0.33333333333333331,"
            "\"wall_seconds\":0.5,\"steps_per_s\":20,\"terminated\":true,\"truncated\":false,"
            "\"mean_sim_trained\":null,\"value_divisor\":0.75,\"mean_value_variance\":0.10000000000000001,"
            "\"policy_change\":null,\"mean_novelty\":1.5,\"mean_real_novelty\":0.5}\n"
            "{\"strategy\":\"adaptive:c=0.5\",\"seed\":3,\"episode\":1,\"return\":11,\"length\":11,"
            "\"mean_horizon\":2.5,\"mean_model_error\":0.125,\"mean_value_error\":null,"
            "\"wall_seconds\":0.5,\"steps_per_s\":22,\"terminated\":false,\"truncated\":true,"
            "\"mean_sim_trained\":13,\"value_divisor\":0.75,\"mean_value_variance\":0.10000000000000001,"
            "\"policy_change\":0.25,\"mean_novelty\":1.5,\"mean_real_novelty\":0.5}\n");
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
  std::vector<RunRecord> runs(3);
  runs[0].spec = {"a", 0};
  runs[0].episodes = fake_episodes(3, 10.0);
  runs[1].spec = {"a", 1};
  runs[1].episodes = fake_episodes(3, 20.0);
  runs[2].spec = {"b", 0};
  runs[2].episodes = fake_episodes(2, 0.0);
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
  const RunFunction run = counting_run(calls, 3);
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
  const RunFunction run = counting_run(calls, 3);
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
  // calibrate_rollout's: snapshots and calibration tables in run folders, tables in the sweep's.
  std::ofstream(run_dir / "agent_ep25.pt.tmp.a1B2c3") << "half";
  std::ofstream(run_dir / "calibration_ep25_rows.csv.tmp.a1B2c3") << "half";
  std::ofstream(dir_ / "calibration_steps.csv.tmp.a1B2c3") << "half";
  std::ofstream(run_dir / "agent_notes.pt.tmp.a1B2c3") << "the user's";  // not agent_ep: kept
  claim_output_folder(dir_.string(), "config A\n");
  EXPECT_FALSE(fs::exists(run_dir / "episodes.csv.tmp.AbC123"));
  EXPECT_FALSE(fs::exists(dir_ / "summary.md.tmp.XyZ789"));
  EXPECT_FALSE(fs::exists(run_dir / "agent_ep25.pt.tmp.a1B2c3"));
  EXPECT_FALSE(fs::exists(run_dir / "calibration_ep25_rows.csv.tmp.a1B2c3"));
  EXPECT_FALSE(fs::exists(dir_ / "calibration_steps.csv.tmp.a1B2c3"));
  EXPECT_TRUE(fs::exists(run_dir / "agent_notes.pt.tmp.a1B2c3"));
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

TEST(Shard, ParsesIOfNAndRejectsEverythingElse) {
  const Shard s = parse_shard("2/5");
  EXPECT_EQ(s.index, 2);
  EXPECT_EQ(s.count, 5);
  EXPECT_EQ(s.label(), "2/5");
  EXPECT_TRUE(parse_shard("0/1").whole());
  for (const char* bad : {"", "3", "5/5", "-1/4", "1/0", "1/-2", "a/4", "1/4/2", " 1/4", "1/4 ", "0x1/4", "1.5/4", "1/100001"}) {
    try {
      parse_shard(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("expected"), std::string::npos) << e.what();
    }
  }
}

TEST(Shard, FollowsSlurmsArrayVariables) {
  EXPECT_FALSE(shard_from_slurm(nullptr, nullptr, nullptr, nullptr).has_value());  // not an array task
  const auto zero_based = shard_from_slurm("3", "0", "7", "8");                       // --array=0-7
  ASSERT_TRUE(zero_based);
  EXPECT_EQ(zero_based->label(), "3/8");
  const auto one_based = shard_from_slurm("8", "1", "8", "8");  // --array=1-8
  ASSERT_TRUE(one_based);
  EXPECT_EQ(one_based->label(), "7/8");
  EXPECT_TRUE(shard_from_slurm("0", "0", "0", "1")->whole());
  EXPECT_THROW(shard_from_slurm("3", "0", "7", nullptr), std::invalid_argument);  // count unset
  EXPECT_THROW(shard_from_slurm("3", nullptr, "7", "8"), std::invalid_argument);  // min unset
  EXPECT_THROW(shard_from_slurm("2", "0", "62", "32"), std::invalid_argument);    // --array=0-62:2
  EXPECT_THROW(shard_from_slurm("3", "1", "7", "4"), std::invalid_argument);      // --array=1,3,5,7
  EXPECT_THROW(shard_from_slurm("0", "1", "8", "8"), std::invalid_argument);      // id below min
  EXPECT_THROW(shard_from_slurm("9", "1", "8", "8"), std::invalid_argument);      // id above max
  EXPECT_THROW(shard_from_slurm("x", "0", "7", "8"), std::invalid_argument);
  try {
    shard_from_slurm("2", "0", "62", "32");
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("_MAX = 62"), std::string::npos) << e.what();
  }
}

TEST(Shard, RunsArePartitionedOnceEachAndBalancedByCost) {
  // 8 strategies x 20 seeds with costs 1 .. 13 (none .. adaptive-unnorm at the measured ratio).
  std::vector<RunSpec> specs;
  const std::vector<double> costs = {1, 1.6, 2.2, 2.8, 4, 7, 2, 13};
  for (uint64_t seed = 0; seed < 20; ++seed)
    for (size_t k = 0; k < costs.size(); ++k) specs.push_back({"s" + std::to_string(k), seed});
  const auto cost = [&](const RunSpec& r) { return costs[std::stoul(r.strategy.substr(1))]; };
  double total = 0;
  for (const auto& r : specs) total += cost(r);
  for (int64_t n : {1, 2, 3, 7, 16, 200}) {
    std::vector<int> seen(specs.size(), 0);
    double worst = 0;
    for (int64_t i = 0; i < n; ++i) {
      const auto mine = shard_runs(specs, Shard{i, n}, cost);
      EXPECT_EQ(mine, shard_runs(specs, Shard{i, n}, cost)) << "the partition is deterministic";
      double load = 0;
      for (size_t k : mine) {
        ++seen[k];
        load += cost(specs[k]);
      }
      worst = std::max(worst, load);
    }
    for (size_t k = 0; k < specs.size(); ++k) EXPECT_EQ(seen[k], 1) << "spec " << k << " with " << n << " shards";
    // Longest-first greedy: no shard exceeds the mean load by more than the dearest run.
    EXPECT_LE(worst, total / static_cast<double>(n) + 13.0 + 1e-9) << n;
  }
  // The whole sweep: seed by seed, each seed's runs dearest first, ties in the order of specs.
  const std::vector<size_t> by_cost = {7, 5, 4, 3, 2, 6, 1, 0};  // costs 13, 7, 4, 2.8, 2.2, 2, 1.6, 1
  std::vector<size_t> all;
  for (size_t seed = 0; seed < 20; ++seed) {
    for (size_t k : by_cost) all.push_back(seed * costs.size() + k);
  }
  EXPECT_EQ(shard_runs(specs, Shard{}, cost), all);
  // Specs given strategy by strategy still run seed by seed.
  std::vector<RunSpec> by_strategy;
  for (size_t k = 0; k < costs.size(); ++k)
    for (uint64_t seed = 0; seed < 20; ++seed) by_strategy.push_back({"s" + std::to_string(k), seed});
  const auto order = shard_runs(by_strategy, Shard{}, cost);
  ASSERT_EQ(order.size(), by_strategy.size());
  for (size_t i = 0; i < order.size(); ++i) {
    EXPECT_EQ(by_strategy[order[i]].seed, i / costs.size()) << i;
    EXPECT_EQ(by_strategy[order[i]].strategy, "s" + std::to_string(by_cost[i % costs.size()])) << i;
  }
  EXPECT_EQ(specs[all.front()].strategy, "s7");
  EXPECT_EQ(specs[all.front()].seed, 0u);
  EXPECT_EQ(specs[all.back()].strategy, "s0");
  EXPECT_EQ(specs[all.back()].seed, 19u);
  EXPECT_THROW(shard_runs(specs, Shard{0, 2}, [](const RunSpec&) { return 0.0; }), std::invalid_argument);
  // The estimate: one rollout step costs 0.6 of an env step; rules with a cap are bounded by it.
  EXPECT_DOUBLE_EQ(estimated_run_cost(RolloutOptions().strategy("none")), 1.0);
  EXPECT_DOUBLE_EQ(estimated_run_cost(RolloutOptions().strategy("fixed5")), 4.0);
  EXPECT_DOUBLE_EQ(estimated_run_cost(RolloutOptions().strategy("adaptive").max_horizon(10)), 7.0);
}

TEST_F(ExperimentTest, ShardsInOneFolderRunEveryRunOnceAndMatchOneProcess) {
  std::vector<RunSpec> specs;
  for (uint64_t seed = 0; seed < 5; ++seed)
    for (const char* s : {"none", "fixed3", "fixed1"}) specs.push_back({s, seed});
  std::mutex mu;
  std::map<std::pair<std::string, uint64_t>, int> calls;
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback& cb) {
    {
      std::lock_guard<std::mutex> lock(mu);
      ++calls[{s.strategy, s.seed}];
    }
    auto eps = fake_episodes(3, static_cast<double>(s.seed) + static_cast<double>(s.strategy.size()));
    for (const auto& m : eps) cb(m);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return eps;
  };
  ComparisonOptions whole;
  whole.out = (dir_ / "whole").string();
  whole.jobs = 1;
  whole.episodes = 3;
  whole.progress_seconds = 0.05;
  const auto reference = run_comparison(specs, whole, run);
  calls.clear();
  // Three shards at once into one folder: each run exactly once, whoever takes it.
  std::vector<std::vector<RunRecord>> parts(3);
  std::vector<std::thread> shards;
  for (int64_t i = 0; i < 3; ++i) {
    shards.emplace_back([&, i] {
      ComparisonOptions o = whole;
      o.out = (dir_ / "sharded").string();
      o.shard = Shard{i, 3};
      parts[static_cast<size_t>(i)] = run_comparison(specs, o, run);
    });
  }
  for (auto& t : shards) t.join();
  ASSERT_EQ(calls.size(), specs.size());
  for (const auto& [spec, n] : calls) EXPECT_EQ(n, 1) << spec.first << " seed " << spec.second;
  ComparisonOptions merged = whole;
  merged.out = (dir_ / "sharded").string();
  const auto collected = collect_comparison(specs, merged);
  ASSERT_EQ(collected.size(), specs.size());
  for (size_t k = 0; k < specs.size(); ++k) {
    EXPECT_FALSE(collected[k].missing);
    ASSERT_EQ(collected[k].episodes.size(), 3u);
    for (size_t e = 0; e < 3; ++e) EXPECT_EQ(collected[k].episodes[e].return_, reference[k].episodes[e].return_);
    std::ifstream a(run_csv_path(whole.out, specs[k])), b(run_csv_path(merged.out, specs[k]));
    std::stringstream sa, sb;
    sa << a.rdbuf();
    sb << b.rdbuf();
    EXPECT_EQ(sa.str(), sb.str()) << "episodes.csv of " << specs[k].strategy << " seed " << specs[k].seed;
  }
  EXPECT_EQ(aggregate_csv(aggregate(collected, {"none", "fixed3", "fixed1"})),
            aggregate_csv(aggregate(reference, {"none", "fixed3", "fixed1"})));
  EXPECT_EQ(missing_runs_report(collected), "");
}

TEST_F(ExperimentTest, AShardAloneTakesEveryUnclaimedRun) {
  std::vector<RunSpec> specs;
  for (uint64_t seed = 0; seed < 4; ++seed)
    for (const char* s : {"a", "b", "c"}) specs.push_back({s, seed});
  ComparisonOptions o;
  o.out = dir_.string();
  o.episodes = 2;
  o.progress_seconds = 0.05;
  o.shard = Shard{1, 3};
  o.cost = [](const RunSpec& r) { return 1.0 + static_cast<double>(r.seed); };
  std::atomic<int> calls{0};
  const RunFunction run = counting_run(calls, 2);
  const auto records = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 12) << "its own share, then the other shards' runs nobody claimed";
  EXPECT_EQ(missing_runs_report(records), "");
  for (const auto& s : specs) EXPECT_TRUE(fs::exists(run_csv_path(o.out, s)));
}

TEST_F(ExperimentTest, AWholeSweepLeavesNoClaimFiles) {
  ComparisonOptions o;
  o.out = dir_.string();
  o.episodes = 2;
  o.progress_seconds = 0.05;
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback&) { return fake_episodes(2, static_cast<double>(s.seed)); };
  run_comparison({{"x", 0}, {"x", 1}}, o, run);
  for (const auto& e : fs::recursive_directory_iterator(dir_)) EXPECT_NE(e.path().filename(), ".claim") << e.path();
}

TEST_F(ExperimentTest, ASharedFolderIsNotTakenExclusivelyByTheSameProcess) {
  const std::string out = (dir_ / "shared").string();
  claim_output_folder(out, "config A\n", FolderAccess::kShared);
  EXPECT_NO_THROW(claim_output_folder(out, "config A\n", FolderAccess::kShared));
  EXPECT_THROW(claim_output_folder(out, "config A\n", FolderAccess::kExclusive), std::invalid_argument);
  // A shared claim removes no temporary file of a run folder: a shard may be writing it.
  const fs::path run_folder = fs::path(out) / "x" / "seed_0";
  fs::create_directories(run_folder);
  std::ofstream(run_folder / "episodes.csv.tmp.AbC123") << "in flight";
  claim_output_folder(out, "config A\n", FolderAccess::kShared);
  EXPECT_TRUE(fs::exists(run_folder / "episodes.csv.tmp.AbC123"));
}

TEST_F(ExperimentTest, ARunClaimedElsewhereIsSkippedAndReportedMissing) {
  const std::vector<RunSpec> specs = {{"x", 0}, {"x", 1}, {"y", 0}};
  ComparisonOptions o;
  o.out = dir_.string();
  o.episodes = 2;
  o.progress_seconds = 0.05;
  // Claims are a shard's: shard 0 of 2 with every run cheap, so it takes them all if it can.
  o.shard = Shard{0, 2};
  o.cost = [](const RunSpec&) { return 1.0; };
  // Another process's claim on x seed 1 (a separate open file description conflicts like one).
  const fs::path folder = fs::path(run_csv_path(o.out, specs[1])).parent_path();
  fs::create_directories(folder);
  const int fd = ::open((folder / ".claim").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  std::atomic<int> calls{0};
  const RunFunction run = counting_run(calls, 2);
  const auto records = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 2);
  EXPECT_FALSE(records[0].missing);
  EXPECT_TRUE(records[1].missing);
  EXPECT_TRUE(records[1].episodes.empty());
  EXPECT_FALSE(records[2].missing);
  EXPECT_EQ(missing_runs_report(records), "- x seed 1\n");
  const std::string md = summary_markdown(records, {"x", "y"}, "T", "s");
  EXPECT_NE(md.find("**Missing runs**"), std::string::npos) << md;
  EXPECT_NE(md.find("| x | 1 |"), std::string::npos) << md;
  // The claim dies with its holder: the run is then free, and a resume runs only it; a
  // temporary file its holder left is removed by the claimer.
  std::ofstream(folder / "episodes.csv.tmp.XyZ789") << "left by a killed writer";
  ::close(fd);
  const auto again = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 3);
  EXPECT_FALSE(again[1].missing);
  EXPECT_EQ(again[1].episodes.size(), 2u);
  EXPECT_TRUE(again[0].resumed);
  EXPECT_FALSE(fs::exists(folder / "episodes.csv.tmp.XyZ789"));
  // collect_comparison reads without running: everything is complete now.
  const auto collected = collect_comparison(specs, o);
  EXPECT_EQ(missing_runs_report(collected), "");
  EXPECT_EQ(calls.load(), 3);
}

TEST_F(ExperimentTest, EvaluationsAreWrittenResumedAndSummarized) {
  const std::vector<RunSpec> specs = {{"x", 0}, {"x", 1}};
  ComparisonOptions o;
  o.out = dir_.string();
  o.episodes = 4;
  o.evaluations = true;
  o.progress_seconds = 0.05;
  std::atomic<int> calls{0};
  RunFunction run = [&](const RunSpec& s, const EpisodeCallback&) {
    ++calls;
    RunResult r(fake_episodes(4, 0.0));
    for (int64_t after : {2, 4})
      for (int64_t i = 0; i < 2; ++i) {
        EvaluationMetrics m;
        m.after_episode = after;
        m.index = i;
        m.return_ = 100.0 * static_cast<double>(after) + static_cast<double>(s.seed) + 0.5 * static_cast<double>(i);
        m.length = 7;
        m.terminated = true;
        r.evaluations.push_back(m);
      }
    return r;
  };
  const auto first = run_comparison(specs, o, run);
  const std::string path = (fs::path(run_csv_path(o.out, specs[1])).parent_path() / "evaluations.csv").string();
  const auto back = read_evaluations_csv(path);
  ASSERT_EQ(back.size(), 4u);
  EXPECT_EQ(back[3].return_, first[1].evaluations[3].return_);
  EXPECT_EQ(back[3].after_episode, 4);
  // A resume reads them back; a run whose evaluations.csv is gone is run again.
  fs::remove(path);
  const auto second = run_comparison(specs, o, run);
  EXPECT_EQ(calls.load(), 3);
  EXPECT_TRUE(second[0].resumed);
  EXPECT_EQ(second[0].evaluations.size(), 4u);
  // Last evaluation per run: seed 0 (400 + 400.5) / 2 = 400.25, seed 1 401.25: mean 400.75.
  const std::string md = summary_markdown(second, {"x"}, "T", "s");
  EXPECT_NE(md.find("greedy return (last evaluation)"), std::string::npos) << md;
  EXPECT_NE(md.find("| 400.8 ±"), std::string::npos) << md;
  // Per evaluation across seeds: after 2, seeds 0 and 1 average 200.25 and 201.25.
  const auto rows = aggregate_evaluations(second, {"x"});
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].after_episode, 2);
  EXPECT_EQ(rows[0].seeds, 2);
  EXPECT_DOUBLE_EQ(rows[0].ret.mean, 200.75);
  EXPECT_NEAR(rows[0].ret.ci95, 12.706 * std::sqrt(0.5) / std::sqrt(2.0), 1e-9);
  EXPECT_DOUBLE_EQ(rows[1].ret.mean, 400.75);
  EXPECT_EQ(evaluations_aggregate_csv(rows).substr(0, evaluations_aggregate_csv(rows).find('\n')),
            "strategy,after_episode,seeds,greedy_return_mean,greedy_return_ci95");
  write_comparison_outputs(second, {"x"}, o.out, "T", "s");
  EXPECT_TRUE(fs::exists(fs::path(o.out) / "evaluations_aggregate.csv"));
  // Out-of-order or non-finite rows are refused with the line.
  std::ofstream(path) << "after_episode,index,return,length,terminated,truncated\n2,0,1,5,1,0\n2,2,1,5,1,0\n";
  try {
    read_evaluations_csv(path);
    FAIL() << "accepted an index gap";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
  }
  std::ofstream(path) << "after_episode,index,return,length,terminated,truncated\n2,0,inf,5,1,0\n";
  EXPECT_THROW(read_evaluations_csv(path), std::runtime_error);
  // Without evaluations the summary keeps its old columns.
  auto plain = first;
  for (auto& r : plain) r.evaluations.clear();
  EXPECT_EQ(summary_markdown(plain, {"x"}, "T", "s").find("greedy"), std::string::npos);
  EXPECT_TRUE(aggregate_evaluations(plain, {"x"}).empty());
}

}  // namespace
}  // namespace ar
