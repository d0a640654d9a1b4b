#include "framework/experiment.h"

#include "framework/io.h"
#include "framework/rollout.h"
#include "models/training.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace ar {
namespace {

std::string num(double v) {
  if (std::isnan(v)) return "nan";
  return CsvWriter::cell(v);
}

double parse_num(const std::string& s) {
  if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
  size_t used = 0;
  const double v = std::stod(s, &used);
  if (used != s.size()) throw std::invalid_argument("trailing characters");
  return v;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  return out;
}

// Files written before the diagnostic columns existed have the first 10 columns only (V1), or
// the first 13 (V2, before the probe and novelty columns); they are read with the rest NaN.
const char* kEpisodeHeaderV1 =
    "episode,return,length,mean_horizon,mean_model_error,mean_value_error,wall_seconds,steps_per_s,terminated,truncated";
const std::string kEpisodeHeaderV2 = std::string(kEpisodeHeaderV1) + ",mean_sim_trained,value_divisor,mean_value_variance";
const std::string kEpisodeHeader = kEpisodeHeaderV2 + ",policy_change,mean_novelty,mean_real_novelty";

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

std::string episodes_csv(const std::vector<EpisodeMetrics>& episodes) {
  std::string text = kEpisodeHeader + "\n";
  for (const EpisodeMetrics& m : episodes) {
    text += std::to_string(m.episode) + ',' + num(m.return_) + ',' + std::to_string(m.length) + ',' +
            num(m.mean_horizon) + ',' + num(m.mean_model_error) + ',' + num(m.mean_value_error) + ',' +
            num(m.wall_seconds) + ',' + num(m.steps_per_second) + ',' + (m.terminated ? "1" : "0") + ',' +
            (m.truncated ? "1" : "0") + ',' + num(m.mean_sim_trained) + ',' + num(m.mean_value_divisor) + ',' +
            num(m.mean_value_variance) + ',' + num(m.policy_change) + ',' + num(m.mean_novelty) + ',' +
            num(m.mean_real_novelty) + '\n';
  }
  return text;
}

std::string episodes_jsonl(const RunSpec& run, const std::vector<EpisodeMetrics>& episodes) {
  const auto json_num = [](double v) { return std::isfinite(v) ? CsvWriter::cell(v) : std::string("null"); };
  std::string label;
  for (const char c : run.strategy) {
    if (c == '"' || c == '\\') label += '\\';
    label += c;
  }
  std::string text;
  for (const EpisodeMetrics& m : episodes) {
    text += "{\"strategy\":\"" + label + "\",\"seed\":" + std::to_string(run.seed) +
            ",\"episode\":" + std::to_string(m.episode) + ",\"return\":" + json_num(m.return_) +
            ",\"length\":" + std::to_string(m.length) + ",\"mean_horizon\":" + json_num(m.mean_horizon) +
            ",\"mean_model_error\":" + json_num(m.mean_model_error) +
            ",\"mean_value_error\":" + json_num(m.mean_value_error) + ",\"wall_seconds\":" + json_num(m.wall_seconds) +
            ",\"steps_per_s\":" + json_num(m.steps_per_second) + ",\"terminated\":" + (m.terminated ? "true" : "false") +
            ",\"truncated\":" + (m.truncated ? "true" : "false") +
            ",\"mean_sim_trained\":" + json_num(m.mean_sim_trained) +
            ",\"value_divisor\":" + json_num(m.mean_value_divisor) +
            ",\"mean_value_variance\":" + json_num(m.mean_value_variance) +
            ",\"policy_change\":" + json_num(m.policy_change) + ",\"mean_novelty\":" + json_num(m.mean_novelty) +
            ",\"mean_real_novelty\":" + json_num(m.mean_real_novelty) + "}\n";
  }
  return text;
}

namespace {

// A row the reader rejects for what it holds rather than how it is written.
struct BadRow : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Reads the CSV at `path` whose first line must be one of `headers` (the formats a file may have
// been written in), handing each further line's cells (exactly as many as that header has) and the
// index of the header matched to `row`. Whatever `row` throws is reported as
// "<who>: '<path>' line N: <problem>": a BadRow's text, else "malformed (<what>)".
void for_each_csv_row(const std::string& path, const std::vector<std::string>& headers, const std::string& who,
                      const std::function<void(const std::vector<std::string>&, size_t)>& row) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(who + ": cannot open '" + path + "'");
  std::string line;
  const bool got = static_cast<bool>(std::getline(in, line));
  const auto format = static_cast<size_t>(std::find(headers.begin(), headers.end(), line) - headers.begin());
  if (!got || format == headers.size()) {
    throw std::runtime_error(who + ": '" + path + "' line 1 is not the expected header");
  }
  const size_t cells = split(headers[format]).size();
  int64_t line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    std::string problem;
    try {
      const std::vector<std::string> c = split(line);
      if (c.size() != cells) throw std::invalid_argument("expected " + std::to_string(cells) + " cells");
      row(c, format);
    } catch (const BadRow& e) {
      problem = e.what();
    } catch (const std::exception& e) {
      problem = std::string("malformed (") + e.what() + ")";
    }
    if (!problem.empty()) throw std::runtime_error(who + ": '" + path + "' line " + std::to_string(line_no) + ": " + problem);
  }
}

constexpr const char* kEvaluationHeader = "after_episode,index,return,length,terminated,truncated";

}  // namespace

std::vector<EpisodeMetrics> read_episodes_csv(const std::string& path) {
  std::vector<EpisodeMetrics> out;
  for_each_csv_row(path, {kEpisodeHeader, kEpisodeHeaderV2, kEpisodeHeaderV1}, "read_episodes_csv",
                   [&](const std::vector<std::string>& c, size_t format) {
    EpisodeMetrics m;
    m.episode = std::stoll(c[0]);
    m.return_ = parse_num(c[1]);
    m.length = std::stoll(c[2]);
    m.mean_horizon = parse_num(c[3]);
    m.mean_model_error = parse_num(c[4]);
    m.mean_value_error = parse_num(c[5]);
    m.wall_seconds = parse_num(c[6]);
    m.steps_per_second = parse_num(c[7]);
    m.terminated = c[8] == "1";
    m.truncated = c[9] == "1";
    if (format <= 1) {
      m.mean_sim_trained = parse_num(c[10]);
      m.mean_value_divisor = parse_num(c[11]);
      m.mean_value_variance = parse_num(c[12]);
    }
    if (format == 0) {
      m.policy_change = parse_num(c[13]);
      m.mean_novelty = parse_num(c[14]);
      m.mean_real_novelty = parse_num(c[15]);
    }
    out.push_back(m);
  });
  return out;
}

std::string evaluations_csv(const std::vector<EvaluationMetrics>& evaluations) {
  std::string text = std::string(kEvaluationHeader) + "\n";
  for (const EvaluationMetrics& m : evaluations) {
    text += std::to_string(m.after_episode) + ',' + std::to_string(m.index) + ',' + num(m.return_) + ',' +
            std::to_string(m.length) + ',' + (m.terminated ? "1" : "0") + ',' + (m.truncated ? "1" : "0") + '\n';
  }
  return text;
}

std::vector<EvaluationMetrics> read_evaluations_csv(const std::string& path) {
  std::vector<EvaluationMetrics> out;
  for_each_csv_row(path, {kEvaluationHeader}, "read_evaluations_csv", [&](const std::vector<std::string>& c, size_t) {
    EvaluationMetrics m;
    m.after_episode = std::stoll(c[0]);
    m.index = std::stoll(c[1]);
    m.return_ = parse_num(c[2]);
    m.length = std::stoll(c[3]);
    m.terminated = c[4] == "1";
    m.truncated = c[5] == "1";
    const EvaluationMetrics* prev = out.empty() ? nullptr : &out.back();
    const bool next_index = prev != nullptr && m.after_episode == prev->after_episode && m.index == prev->index + 1;
    const bool new_eval = m.index == 0 && (prev == nullptr || m.after_episode > prev->after_episode);
    if (!std::isfinite(m.return_)) throw BadRow("a non-finite return");
    if (m.length < 1) throw BadRow("length " + std::to_string(m.length));
    if (!next_index && !new_eval) throw BadRow("evaluation ids out of order");
    out.push_back(m);
  });
  return out;
}

void validate_episodes(const std::vector<EpisodeMetrics>& episodes, const std::string& path) {
  for (size_t i = 0; i < episodes.size(); ++i) {
    const EpisodeMetrics& m = episodes[i];
    std::string problem;
    if (m.episode != static_cast<int64_t>(i)) {
      problem = "episode id " + std::to_string(m.episode) + " where " + std::to_string(i) + " was expected";
    } else if (!std::isfinite(m.return_)) {
      problem = "a non-finite return";
    } else if (m.length < 0) {
      problem = "length " + std::to_string(m.length);
    }
    if (!problem.empty()) {
      throw std::runtime_error("'" + path + "' line " + std::to_string(i + 2) + " has " + problem +
                               "; expected episodes 0..n-1 once each with finite returns");
    }
  }
}

std::string run_folder(const std::string& out, const RunSpec& spec) {
  return (std::filesystem::path(out) / spec.strategy / ("seed_" + std::to_string(spec.seed))).string();
}

std::string run_failure_path(const std::string& out, const RunSpec& spec) {
  return (std::filesystem::path(run_folder(out, spec)) / "FAILED").string();
}

std::string run_checkpoint_path(const std::string& out, const RunSpec& spec) {
  return (std::filesystem::path(run_folder(out, spec)) / "checkpoint.pt").string();
}

std::string run_csv_path(const std::string& out, const RunSpec& spec) {
  return (std::filesystem::path(run_folder(out, spec)) / "episodes.csv").string();
}

double t_quantile_975(int64_t df) {
  static const double kTable[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                                  2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                                  2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  if (df < 1) throw std::invalid_argument("t_quantile_975: df = " + std::to_string(df) + " is invalid; expected >= 1");
  if (df <= 30) return kTable[df - 1];
  // Between table rows, the quantile of the smallest df of the bin (never too narrow a CI).
  if (df <= 40) return 2.040;
  if (df <= 60) return 2.020;
  if (df <= 100) return 2.000;
  return 1.984;
}

MeanCi mean_ci(const std::vector<double>& values) {
  MeanCi r;
  double sum = 0, infinite = 0;
  bool any_infinite = false;
  for (double v : values) {
    if (std::isnan(v)) continue;
    ++r.n;
    if (std::isinf(v)) {
      infinite += v;  // inf + -inf = NaN: both signs give NaN
      any_infinite = true;
    } else {
      sum += v;
    }
  }
  if (r.n == 0) return MeanCi{std::nan(""), std::nan(""), 0};
  if (any_infinite) return MeanCi{infinite, std::nan(""), r.n};
  r.mean = sum / static_cast<double>(r.n);
  if (r.n < 2) {
    r.ci95 = std::nan("");
    return r;
  }
  double ss = 0;
  for (double v : values) {
    if (std::isfinite(v)) ss += (v - r.mean) * (v - r.mean);
  }
  const double sd = std::sqrt(ss / static_cast<double>(r.n - 1));
  r.ci95 = t_quantile_975(r.n - 1) * sd / std::sqrt(static_cast<double>(r.n));
  return r;
}

std::vector<AggregateRow> aggregate(const std::vector<RunRecord>& runs, const std::vector<std::string>& strategies) {
  std::vector<AggregateRow> rows;
  for (const std::string& strategy : strategies) {
    std::vector<const RunRecord*> mine;
    size_t longest = 0;
    for (const RunRecord& r : runs) {
      if (r.spec.strategy == strategy) {
        mine.push_back(&r);
        longest = std::max(longest, r.episodes.size());
      }
    }
    for (size_t e = 0; e < longest; ++e) {
      std::vector<double> ret, len, hor, me, ve;
      for (const RunRecord* r : mine) {
        if (e >= r->episodes.size()) continue;
        const EpisodeMetrics& m = r->episodes[e];
        ret.push_back(m.return_);
        len.push_back(static_cast<double>(m.length));
        hor.push_back(m.mean_horizon);
        me.push_back(m.mean_model_error);
        ve.push_back(m.mean_value_error);
      }
      rows.push_back(AggregateRow{strategy, static_cast<int64_t>(e), static_cast<int64_t>(ret.size()), mean_ci(ret),
                                  mean_ci(len), mean_ci(hor), mean_ci(me), mean_ci(ve)});
    }
  }
  return rows;
}

std::vector<EvaluationAggregateRow> aggregate_evaluations(const std::vector<RunRecord>& runs,
                                                          const std::vector<std::string>& strategies) {
  std::vector<EvaluationAggregateRow> rows;
  for (const std::string& strategy : strategies) {
    // after_episode -> each run's mean greedy return of that evaluation.
    std::map<int64_t, std::vector<double>> per_eval;
    for (const RunRecord& r : runs) {
      if (r.spec.strategy != strategy) continue;
      std::map<int64_t, std::pair<double, int64_t>> sums;
      for (const EvaluationMetrics& m : r.evaluations) {
        auto& [sum, n] = sums[m.after_episode];
        sum += m.return_;
        ++n;
      }
      for (const auto& [after, s] : sums) per_eval[after].push_back(s.first / static_cast<double>(s.second));
    }
    for (const auto& [after, means] : per_eval) {
      const MeanCi ci = mean_ci(means);
      rows.push_back(EvaluationAggregateRow{strategy, after, ci.n, ci});
    }
  }
  return rows;
}

std::string evaluations_aggregate_csv(const std::vector<EvaluationAggregateRow>& rows) {
  std::string text = "strategy,after_episode,seeds,greedy_return_mean,greedy_return_ci95\n";
  for (const EvaluationAggregateRow& r : rows) {
    text += r.strategy + ',' + std::to_string(r.after_episode) + ',' + std::to_string(r.seeds) + ',' + num(r.ret.mean) +
            ',' + num(r.ret.ci95) + '\n';
  }
  return text;
}

std::string aggregate_csv(const std::vector<AggregateRow>& rows) {
  std::string text =
      "strategy,episode,seeds,return_mean,return_ci95,length_mean,horizon_mean,horizon_ci95,model_error_mean,"
      "model_error_ci95,value_error_mean,value_error_ci95\n";
  for (const AggregateRow& r : rows) {
    text += r.strategy + ',' + std::to_string(r.episode) + ',' + std::to_string(r.seeds) + ',' + num(r.ret.mean) + ',' +
            num(r.ret.ci95) + ',' + num(r.length.mean) + ',' + num(r.horizon.mean) + ',' + num(r.horizon.ci95) + ',' +
            num(r.model_error.mean) + ',' + num(r.model_error.ci95) + ',' + num(r.value_error.mean) + ',' +
            num(r.value_error.ci95) + '\n';
  }
  return text;
}

std::string summary_markdown(const std::vector<RunRecord>& runs, const std::vector<std::string>& strategies,
                             const std::string& title, const std::string& scale) {
  auto fmt = [](double v, int digits) {
    if (std::isnan(v)) return std::string("n/a");
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return std::string(buf);
  };
  const bool evals = std::any_of(runs.begin(), runs.end(), [](const RunRecord& r) { return !r.evaluations.empty(); });
  std::string md = "# " + title + "\n\n" + scale + "\n\n";
  md += "| strategy | runs | mean return (all episodes) | mean return (last 20%) | mean horizon | env steps/s | run s |";
  md += evals ? " greedy return (last evaluation) | greedy return (all evaluations) |\n" : "\n";
  md += evals ? "|---|---|---|---|---|---|---|---|---|\n" : "|---|---|---|---|---|---|---|\n";
  for (const std::string& s : strategies) {
    std::vector<double> all, last, horizon, sps, eval_last, eval_all;
    double wall = 0;
    int64_t n = 0, failed = 0;
    for (const RunRecord& r : runs) {
      if (r.spec.strategy == s && r.failed()) ++failed;
      if (r.spec.strategy != s || r.episodes.empty()) continue;
      ++n;
      const size_t e = r.episodes.size();
      const size_t tail = std::max<size_t>(1, e / 5);
      double sum = 0, sum_last = 0, steps = 0, secs = 0;
      std::vector<double> h;
      for (size_t i = 0; i < e; ++i) {
        const EpisodeMetrics& m = r.episodes[i];
        sum += m.return_;
        if (i >= e - tail) sum_last += m.return_;
        steps += static_cast<double>(m.length);
        secs += m.wall_seconds;
        h.push_back(m.mean_horizon);
      }
      if (!r.evaluations.empty()) {
        double sum_eval = 0, sum_final = 0;
        int64_t n_final = 0;
        for (const EvaluationMetrics& v : r.evaluations) {
          sum_eval += v.return_;
          if (v.after_episode == r.evaluations.back().after_episode) sum_final += v.return_, ++n_final;
        }
        eval_all.push_back(sum_eval / static_cast<double>(r.evaluations.size()));
        eval_last.push_back(sum_final / static_cast<double>(n_final));
      }
      all.push_back(sum / static_cast<double>(e));
      last.push_back(sum_last / static_cast<double>(tail));
      horizon.push_back(mean_ci(h).mean);
      sps.push_back(secs > 0 ? steps / secs : std::nan(""));
      wall += secs;
    }
    if (n == 0 && failed == 0) continue;
    const MeanCi a = mean_ci(all), l = mean_ci(last), h = mean_ci(horizon);
    md += "| " + s + " | " + std::to_string(n) + (failed ? " + " + std::to_string(failed) + " failed" : "") + " | " + fmt(a.mean, 1) + " ± " + fmt(a.ci95, 1) + " | " +
          fmt(l.mean, 1) + " ± " + fmt(l.ci95, 1) + " | " + fmt(h.mean, 2) + " | " + fmt(median(sps), 1) + " | " +
          fmt(wall, 0) + " |";
    if (evals) {
      const MeanCi vl = mean_ci(eval_last), va = mean_ci(eval_all);
      md += " " + fmt(vl.n ? vl.mean : std::nan(""), 1) + " ± " + fmt(vl.ci95, 1) + " | " +
            fmt(va.n ? va.mean : std::nan(""), 1) + " ± " + fmt(va.ci95, 1) + " |";
    }
    md += "\n";
  }
  md += "\n± is the 95% confidence interval across seeds (Student t). Mean horizon: simulated transitions kept per "
        "start state, averaged over learning steps. env steps/s: median over runs, learning included. run s: seconds "
        "summed over the strategy's runs (compute time, not wall time of the parallel experiment).\n";
  if (evals) {
    md += "Greedy return: the agent's greedy policy (no exploration, no learning) on a separately seeded env "
          "(evaluations.csv per run); per run the mean over the episodes of its last evaluation, or of all, then "
          "mean and 95% CI across seeds.\n";
  }
  const std::string failures = failed_runs_report(runs);
  if (!failures.empty()) md += "\n**Failed runs** (diverged; not in the means above):\n\n" + failures;
  const std::string missing = missing_runs_report(runs);
  if (!missing.empty()) md += "\n**Missing runs** (not complete on disk yet; not in the means above):\n\n" + missing;
  return md;
}

std::vector<std::string> parse_strategy_list(const std::string& text) {
  std::vector<std::string> labels;
  for (const std::string& s : split(text)) {
    if (s.empty()) continue;
    const std::string label = rollout_options_from_label(s).label();
    if (std::find(labels.begin(), labels.end(), label) != labels.end()) {
      throw std::invalid_argument("strategy '" + s + "' is listed twice (as " + label + "); expected each once");
    }
    labels.push_back(label);
  }
  if (labels.empty()) throw std::invalid_argument("the strategy list '" + text + "' is empty; expected e.g. none,fixed1,adaptive");
  return labels;
}

void check_plain_path(const std::string& path, const std::string& what) {
  if (path.find_first_of("'\"`$\\") != std::string::npos) {
    throw std::invalid_argument(what + " '" + path + "' contains a quote, $ or backslash; expected a plain path");
  }
}

namespace {
// Whether `name` is a temporary of write_file_atomic for one of the files a comparison writes:
// "<file>.tmp.XXXXXX" (mkstemp's six characters).
bool is_comparison_temporary(const std::string& name) {
  static const char* files[] = {"config.txt",     "aggregate.csv", "summary.md", "episodes.csv",
                                "episodes.jsonl", "FAILED",        "config.toml", "evaluations.csv",
                                "checkpoint.pt",  "evaluations_aggregate.csv"};
  for (const char* f : files) {
    const std::string prefix = std::string(f) + ".tmp.";
    if (name.size() == prefix.size() + 6 && name.compare(0, prefix.size(), prefix) == 0) return true;
  }
  // calibrate_rollout's: agent_ep<N>.pt snapshots, calibration_ep<N>_*.csv and _FAILED in run
  // folders, calibration_*.csv in the sweep folder.
  if (name.size() > 11 && name.compare(name.size() - 11, 5, ".tmp.") == 0) {
    const std::string base = name.substr(0, name.size() - 11);
    const auto ends = [&](const std::string& tail) {
      return base.size() > tail.size() && base.compare(base.size() - tail.size(), tail.size(), tail) == 0;
    };
    if ((base.rfind("agent_ep", 0) == 0 && ends(".pt")) || (base.rfind("calibration_", 0) == 0 && (ends(".csv") || ends("_FAILED")))) {
      return true;
    }
  }
  return false;
}

// Removes from `dir` what write_file_atomic leaves when killed between write and rename (of the
// files a comparison writes; with `only`, of that file only). Nothing else is touched (--out may
// be a folder with other files in it).
void remove_stale_temporaries_in(const std::filesystem::path& dir, const std::string& only = "") {
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator(dir, ec); !ec && it != std::filesystem::end(it); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (it->is_regular_file(ec) && is_comparison_temporary(name) && (only.empty() || name.rfind(only + ".tmp.", 0) == 0)) {
      spdlog::warn("removing {}, left by an interrupted write", it->path().string());
      std::filesystem::remove(it->path(), ec);
    }
  }
}

// The same in <out> and every <out>/<strategy>/seed_<n>/.
void remove_stale_temporaries(const std::filesystem::path& out) {
  std::error_code ec;
  remove_stale_temporaries_in(out);
  for (auto s = std::filesystem::directory_iterator(out, ec); !ec && s != std::filesystem::end(s); s.increment(ec)) {
    if (!s->is_directory(ec)) continue;
    for (auto r = std::filesystem::directory_iterator(s->path(), ec); !ec && r != std::filesystem::end(r); r.increment(ec)) {
      if (r->is_directory(ec) && r->path().filename().string().rfind("seed_", 0) == 0) remove_stale_temporaries_in(r->path());
    }
  }
}

// An flock on `path` (created if needed) held for the object's life; the OS drops it when the
// process dies however it dies. locked() is false when another holder has it (LOCK_NB); any other
// failure (the file cannot be created, ENOLCK on a file system without locks) throws.
class FileLock {
 public:
  FileLock(const std::string& path, int operation) {
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw std::runtime_error("cannot create " + path + ": " + std::strerror(errno));
    int rc;
    do {
      rc = ::flock(fd_, operation);
    } while (rc != 0 && errno == EINTR);
    if (rc != 0) {
      const int err = errno;
      ::close(fd_);
      fd_ = -1;
      if (err != EWOULDBLOCK) throw std::runtime_error("cannot lock " + path + ": " + std::strerror(err));
    }
  }
  // Gives up ownership of the descriptor (and so the lock, for the life of the process).
  int release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }
  ~FileLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  bool locked() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};
}  // namespace

void claim_output_folder(const std::string& out, const std::string& config_text, FolderAccess access) {
  if (out.empty()) throw std::invalid_argument("--out '' is invalid; expected a folder path");
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec || !std::filesystem::is_directory(out)) {
    throw std::invalid_argument("--out '" + out + "' cannot be created as a folder" + (ec ? ": " + ec.message() : ""));
  }
  // One exclusive invocation, or any number of shared ones (shards), per folder: the lock lives
  // as long as this process (the descriptor is never closed), and the OS drops it when the
  // process ends however it ends.
  const std::string lock_path = (std::filesystem::path(out) / ".lock").string();
  static std::mutex lock_mu;
  static std::map<std::string, FolderAccess> held;
  {
    std::lock_guard<std::mutex> guard(lock_mu);
    const std::string key = std::filesystem::weakly_canonical(out).string();
    const auto it = held.find(key);
    if (it != held.end() && it->second == FolderAccess::kShared && access == FolderAccess::kExclusive) {
      // flock cannot turn a shared lock into an exclusive one atomically (a failed attempt drops it).
      throw std::invalid_argument("--out '" + out + "' is held shared by this process; expected the same access again");
    }
    if (it == held.end()) {
      std::optional<FileLock> lock;
      try {
        lock.emplace(lock_path, (access == FolderAccess::kExclusive ? LOCK_EX : LOCK_SH) | LOCK_NB);
      } catch (const std::runtime_error& e) {
        throw std::invalid_argument("--out '" + out + "' is not writable (" + e.what() + ")");
      }
      if (!lock->locked()) {
        throw std::invalid_argument(
            "--out '" + out + "' is in use by another invocation (" + lock_path + " is locked" +
            (access == FolderAccess::kShared ? " by an invocation that is not a shard" : "") +
            "); wait for it to finish or choose another --out");
      }
      lock->release();  // held until the process exits
      held[key] = access;
    }
  }
  // Shards that start at the same moment check and write config.txt one at a time.
  const std::string config_lock = (std::filesystem::path(out) / ".config.lock").string();
  std::optional<FileLock> guard;
  try {
    guard.emplace(config_lock, LOCK_EX);
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument("--out '" + out + "' is not writable (" + e.what() + ")");
  }
  if (!guard->locked()) throw std::invalid_argument("--out '" + out + "': cannot lock " + config_lock);
  const std::string path = (std::filesystem::path(out) / "config.txt").string();
  if (std::filesystem::exists(path)) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    if (ss.str() != config_text) {
      throw std::invalid_argument("--out " + out + " holds runs of a different configuration (see " + path +
                                  "); choose another --out or remove it");
    }
  } else {
    write_file_atomic(path, config_text);
  }
  // Other shards may be writing into their run folders now: those are swept when claimed.
  if (access == FolderAccess::kShared) {
    remove_stale_temporaries_in(out, "config.txt");
  } else {
    remove_stale_temporaries(out);
  }
}

std::string write_comparison_outputs(const std::vector<RunRecord>& records, const std::vector<std::string>& strategies,
                                     const std::string& out, const std::string& title, const std::string& scale) {
  write_file_atomic((std::filesystem::path(out) / "aggregate.csv").string(), aggregate_csv(aggregate(records, strategies)));
  const std::vector<EvaluationAggregateRow> evaluations = aggregate_evaluations(records, strategies);
  if (!evaluations.empty()) {
    write_file_atomic((std::filesystem::path(out) / "evaluations_aggregate.csv").string(),
                      evaluations_aggregate_csv(evaluations));
  }
  const std::string summary = summary_markdown(records, strategies, title, scale);
  write_file_atomic((std::filesystem::path(out) / "summary.md").string(), summary);
  return summary;
}

void check_plot_prerequisites(const std::string& script, const std::string& what) {
  check_plain_path(script, what);
  if (script.empty() || !std::filesystem::is_regular_file(script) || ::access(script.c_str(), R_OK) != 0) {
    throw std::invalid_argument(what + " '" + script + "' is not a readable file; pass the gnuplot script or --no-plots");
  }
  if (std::system("command -v gnuplot > /dev/null 2>&1") != 0) {
    throw std::invalid_argument("gnuplot is not on PATH; install it (scripts/deps.sh) or pass --no-plots");
  }
}

void run_gnuplot(const std::string& script, const std::string& out) {
  check_plain_path(script, "plot script");
  check_plain_path(out, "--out");
  const std::filesystem::path tmp = std::filesystem::path(out) / ".plots.tmp";
  std::filesystem::remove_all(tmp);
  std::filesystem::create_directories(tmp);
  const std::string cmd = "gnuplot -e \"dir='" + out + "'; outdir='" + tmp.string() + "'\" '" + script + "'";
  if (std::system(cmd.c_str()) != 0) {
    std::filesystem::remove_all(tmp);
    throw std::runtime_error("plotting failed: " + cmd);
  }
  // Each figure appears whole or not at all.
  for (const auto& f : std::filesystem::directory_iterator(tmp)) {
    std::filesystem::rename(f.path(), std::filesystem::path(out) / f.path().filename());
  }
  std::filesystem::remove_all(tmp);
}

std::string failed_runs_report(const std::vector<RunRecord>& records) {
  std::string text;
  for (const RunRecord& r : records) {
    if (r.failed()) text += "- " + r.spec.strategy + " seed " + std::to_string(r.spec.seed) + ": " + r.failure + "\n";
  }
  return text;
}

int report_failures(const std::vector<RunRecord>& records) {
  const std::string failed = failed_runs_report(records);
  if (failed.empty()) return 0;
  spdlog::error("some runs diverged (their folders hold a FAILED marker):\n{}", failed);
  return 1;
}

std::string Shard::label() const { return std::to_string(index) + "/" + std::to_string(count); }

void Shard::validate() const {
  if (count < 1 || count > 100000) {
    throw std::invalid_argument("shard count " + std::to_string(count) + " is invalid; expected a value in [1, 100000]");
  }
  if (index < 0 || index >= count) {
    throw std::invalid_argument("shard " + label() + " is invalid; expected I/N with 0 <= I < N");
  }
}

namespace {
// A non-negative decimal integer of at most 15 digits, or nullopt.
std::optional<int64_t> parse_count(const std::string& s) {
  if (s.empty() || s.size() > 15 || s.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
  return std::stoll(s);
}
}  // namespace

Shard parse_shard(const std::string& text) {
  const size_t slash = text.find('/');
  const auto i = slash == std::string::npos ? std::nullopt : parse_count(text.substr(0, slash));
  const auto n = slash == std::string::npos ? std::nullopt : parse_count(text.substr(slash + 1));
  if (!i || !n) throw std::invalid_argument("--shard '" + text + "' is invalid; expected I/N with 0 <= I < N, e.g. 0/4");
  Shard s{*i, *n};
  s.validate();
  return s;
}

std::optional<Shard> shard_from_slurm(const char* task_id, const char* task_min, const char* task_max,
                                      const char* task_count) {
  if (task_id == nullptr) return std::nullopt;
  const auto text = [](const char* v) { return std::string(v ? v : "(unset)"); };
  const std::string all = "SLURM_ARRAY_TASK_ID = " + text(task_id) + ", _MIN = " + text(task_min) + ", _MAX = " +
                          text(task_max) + ", _COUNT = " + text(task_count);
  // One integer per variable, or the error (plain integers: GCC 12 misreads checked optionals
  // here as possibly uninitialized).
  const auto count = [&](const char* v) {
    const std::optional<int64_t> c = v ? parse_count(v) : std::nullopt;
    if (!c) throw std::invalid_argument(all + " give no shard; expected the four integers of a job array (or pass --shard I/N)");
    return c.value();
  };
  const int64_t id = count(task_id), lo = count(task_min), hi = count(task_max), n = count(task_count);
  // Ids MIN..MAX one apart: otherwise (a step, --array=0-62:2, or a list) ID - MIN is no index.
  if (hi < lo || hi - lo + 1 != n || id < lo || id > hi) {
    throw std::invalid_argument(all + " is not an array of consecutive ids (MAX - MIN + 1 = COUNT, MIN <= ID <= MAX); "
                                "expected --array=A-B without a step, or --shard I/N");
  }
  Shard s{id - lo, n};
  s.validate();
  return s;
}

double estimated_run_cost(const RolloutOptions& rollout) {
  return 1.0 + 0.6 * static_cast<double>(Rollout(rollout).rule().max_horizon());
}

std::vector<size_t> shard_runs(const std::vector<RunSpec>& specs, const Shard& shard,
                               const std::function<double(const RunSpec&)>& cost) {
  shard.validate();
  std::vector<size_t> order(specs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::vector<double> c(specs.size());
  for (size_t i = 0; i < specs.size(); ++i) {
    c[i] = cost(specs[i]);
    if (!(c[i] > 0) || !std::isfinite(c[i])) {
      throw std::invalid_argument("shard_runs: the cost of " + specs[i].strategy + " seed " + std::to_string(specs[i].seed) +
                                  " is " + std::to_string(c[i]) + "; expected a finite value > 0");
    }
  }
  if (shard.whole()) {
    // Seed by seed, so that a stopped sweep leaves every strategy within one seed of the others,
    // and within a seed dearest first, so that the sweep ends on its cheapest runs.
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return specs[a].seed != specs[b].seed ? specs[a].seed < specs[b].seed : c[a] > c[b];
    });
    return order;
  }
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return c[a] > c[b]; });
  std::vector<double> load(static_cast<size_t>(shard.count), 0.0);
  std::vector<size_t> mine;
  for (size_t i : order) {
    const size_t to = static_cast<size_t>(std::min_element(load.begin(), load.end()) - load.begin());
    load[to] += c[i];
    if (static_cast<int64_t>(to) == shard.index) mine.push_back(i);
  }
  return mine;
}

namespace {

enum class OnDisk { kComplete, kFailed, kAbsent };

// evaluations.csv next to a run's episodes.csv.
std::string evaluations_path(const std::string& episodes_csv_path) {
  return (std::filesystem::path(episodes_csv_path).parent_path() / "evaluations.csv").string();
}

// What the run folder of `rec.spec` holds, as a resume reads it: a FAILED marker (its text into
// rec.failure), a complete validated CSV (its episodes into rec.episodes), or neither (a CSV that
// is short or does not validate counts as absent, with a log line).
OnDisk load_run(RunRecord& rec, const ComparisonOptions& options, bool log) {
  const std::string path = run_csv_path(options.out, rec.spec);
  const std::string marker = run_failure_path(options.out, rec.spec);
  if (std::filesystem::exists(marker)) {
    // The marker decides, whatever else is in the folder.
    std::ifstream in(marker);
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
    rec.failure = text.empty() ? "diverged (empty FAILED marker)" : text;
    rec.resumed = true;
    if (log) {
      spdlog::warn("{} seed {} failed in an earlier invocation ({}); delete {} to run it again", rec.spec.strategy,
                   rec.spec.seed, rec.failure, marker);
    }
    return OnDisk::kFailed;
  }
  if (std::filesystem::exists(path)) {
    try {
      std::vector<EpisodeMetrics> done = read_episodes_csv(path);
      validate_episodes(done, path);
      if (static_cast<int64_t>(done.size()) == options.episodes) {
        if (options.evaluations) rec.evaluations = read_evaluations_csv(evaluations_path(path));
        rec.episodes = std::move(done);
        rec.resumed = true;
        return OnDisk::kComplete;
      }
      if (log) spdlog::info("{} has {} of {} episodes: running it again", path, done.size(), options.episodes);
    } catch (const std::runtime_error& e) {
      if (log) spdlog::warn("{}: running it again", e.what());
    }
  }
  return OnDisk::kAbsent;
}

void check_comparison_options(const ComparisonOptions& options) {
  if (options.jobs < 1) throw std::invalid_argument("run_comparison: jobs = " + std::to_string(options.jobs) + " is invalid; expected >= 1");
  if (options.episodes < 1) throw std::invalid_argument("run_comparison: episodes = " + std::to_string(options.episodes) + " is invalid; expected >= 1");
  if (!(options.progress_seconds > 0)) throw std::invalid_argument("run_comparison: progress_seconds must be > 0");
  options.shard.validate();
}

}  // namespace

std::vector<RunRecord> collect_comparison(const std::vector<RunSpec>& specs, const ComparisonOptions& options) {
  check_comparison_options(options);
  std::vector<RunRecord> records(specs.size());
  for (size_t i = 0; i < specs.size(); ++i) {
    records[i].spec = specs[i];
    records[i].missing = load_run(records[i], options, /*log=*/false) == OnDisk::kAbsent;
  }
  return records;
}

std::string missing_runs_report(const std::vector<RunRecord>& records) {
  std::string text;
  for (const RunRecord& r : records) {
    if (r.missing) text += "- " + r.spec.strategy + " seed " + std::to_string(r.spec.seed) + "\n";
  }
  return text;
}

std::vector<RunRecord> run_comparison(const std::vector<RunSpec>& specs, const ComparisonOptions& options,
                                      const RunFunction& run) {
  check_comparison_options(options);
  // Unset, a whole sweep keeps the order of specs (its labels need not name rules); shards need
  // an estimate to partition by.
  std::function<double(const RunSpec&)> cost = options.cost;
  if (!cost && options.shard.whole()) cost = [](const RunSpec&) { return 1.0; };
  if (!cost) cost = [](const RunSpec& s) { return estimated_run_cost(rollout_options_from_label(s.strategy)); };
  const std::vector<size_t> share = shard_runs(specs, options.shard, cost);
  std::vector<RunRecord> records(specs.size());
  for (size_t i = 0; i < specs.size(); ++i) records[i].spec = specs[i];
  // This shard's runs in partition order, then (when sharded) the other shards' runs, dearest
  // first (the owner's next run is the one a stealer shortens the sweep most by taking); a run
  // is taken only if nobody has claimed it by then.
  std::vector<size_t> todo;
  std::vector<bool> mine(specs.size(), false);
  for (size_t i : share) mine[i] = true;
  size_t already = 0;
  for (size_t i : share) {
    if (load_run(records[i], options, /*log=*/true) == OnDisk::kAbsent) {
      todo.push_back(i);
    } else {
      ++already;
    }
  }
  if (!options.shard.whole()) {
    std::vector<size_t> others;
    std::vector<double> c(specs.size());
    for (size_t k = 0; k < specs.size(); ++k) {
      if (!mine[k] && load_run(records[k], options, /*log=*/false) == OnDisk::kAbsent) {
        others.push_back(k);
        c[k] = cost(specs[k]);
      }
    }
    std::stable_sort(others.begin(), others.end(), [&](size_t a, size_t b) { return c[a] > c[b]; });
    todo.insert(todo.end(), others.begin(), others.end());
    spdlog::info("shard {}: {} of {} runs are this shard's ({} already on disk); then any unclaimed run of the others",
                 options.shard.label(), share.size(), specs.size(), already);
  } else if (already > 0) {
    spdlog::info("resuming: {} of {} runs already complete in {}", already, specs.size(), options.out);
  }

  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  std::atomic<size_t> next{0}, runs_done{0}, runs_skipped{0};
  std::atomic<int64_t> episodes_done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex mu;
  std::condition_variable cv;
  const int64_t total_episodes = static_cast<int64_t>(todo.size()) * options.episodes;

  auto progress = [&] {
    const double elapsed = std::chrono::duration<double>(clock::now() - start).count();
    const int64_t e = episodes_done.load();
    const double eta = e > 0 ? elapsed * static_cast<double>(total_episodes - e) / static_cast<double>(e) : std::nan("");
    spdlog::info("progress: runs {}/{}, episodes {}/{}, elapsed {:.0f} s, ETA {:.0f} s (by episodes done)",
                 runs_done.load(), todo.size(), e, total_episodes, elapsed, eta);
  };

  auto worker = [&] {
    while (!failed) {
      const size_t slot = next.fetch_add(1);
      if (slot >= todo.size()) return;
      RunRecord& rec = records[todo[slot]];
      const std::filesystem::path folder = std::filesystem::path(run_csv_path(options.out, rec.spec)).parent_path();
      // Held until the run's files (or its FAILED marker) are written. A whole sweep owns the
      // folder exclusively and needs no claims.
      std::optional<FileLock> claim;
      try {
        if (!options.shard.whole()) {
          std::filesystem::create_directories(folder);
          claim.emplace((folder / ".claim").string(), LOCK_EX | LOCK_NB);
          // Claimed by another process, or finished by one since the scan: not this one's to run.
          if (!claim->locked() || load_run(rec, options, /*log=*/false) != OnDisk::kAbsent) {
            rec.missing = !claim->locked();
            ++runs_skipped;
            cv.notify_all();
            continue;
          }
          remove_stale_temporaries_in(folder);
        }
        RunResult result = run(rec.spec, [&](const EpisodeMetrics&) {
          ++episodes_done;
          return !failed.load();
        });
        rec.episodes = std::move(result.episodes);
        rec.evaluations = std::move(result.evaluations);
        // A run cut short by another run's failure is incomplete: not written, redone on resume.
        if (static_cast<int64_t>(rec.episodes.size()) != options.episodes) return;
        // The CSV last: its presence is what marks the run done.
        if (options.evaluations) {
          write_file_atomic(evaluations_path(run_csv_path(options.out, rec.spec)), evaluations_csv(rec.evaluations));
        }
        write_file_atomic((folder / "episodes.jsonl").string(), episodes_jsonl(rec.spec, rec.episodes));
        write_file_atomic(run_csv_path(options.out, rec.spec), episodes_csv(rec.episodes));
        // The run is complete on disk: its checkpoint (if it took any) has served.
        std::error_code ec;
        std::filesystem::remove(run_checkpoint_path(options.out, rec.spec), ec);
        ++runs_done;
        spdlog::info("done: {} seed {} ({} episodes)", rec.spec.strategy, rec.spec.seed, rec.episodes.size());
      } catch (const DivergenceError& e) {
        // A diverged run is a result, not a crash: record it and let the others go on.
        rec.episodes.clear();
        rec.failure = e.what();
        try {
          write_file_atomic(run_failure_path(options.out, rec.spec), rec.failure + "\n");
          std::error_code ec;
          std::filesystem::remove(run_checkpoint_path(options.out, rec.spec), ec);
        } catch (...) {
          std::lock_guard<std::mutex> lock(mu);
          if (!error) error = std::current_exception();
          failed = true;
        }
        ++runs_done;
        spdlog::error("FAILED: {} seed {}: {}", rec.spec.strategy, rec.spec.seed, rec.failure);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!error) error = std::current_exception();
        failed = true;
      }
      cv.notify_all();
    }
  };

  std::vector<std::thread> threads;
  const int64_t n_threads = std::min<int64_t>(options.jobs, static_cast<int64_t>(todo.size()));
  try {
    for (int64_t i = 0; i < n_threads; ++i) threads.emplace_back(worker);
  } catch (...) {
    // Joinable threads must not be destroyed: stop the started ones, then report.
    failed = true;
    for (std::thread& t : threads) t.join();
    throw;
  }
  {
    std::unique_lock<std::mutex> lock(mu);
    while (runs_done.load() + runs_skipped.load() < todo.size() && !failed) {
      cv.wait_for(lock, std::chrono::duration<double>(options.progress_seconds));
      if (runs_done.load() + runs_skipped.load() < todo.size() && !failed) progress();
    }
  }
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  if (!todo.empty()) progress();
  // Other shards' runs: whatever they have finished by now counts; the rest is missing here.
  for (size_t i = 0; i < records.size(); ++i) {
    RunRecord& r = records[i];
    if (r.episodes.empty() && !r.failed()) r.missing = load_run(r, options, /*log=*/false) == OnDisk::kAbsent;
  }
  return records;
}

int run_sweep(const std::vector<std::string>& strategies, int64_t first_seed, int64_t seeds, const SweepOptions& options,
              const RunFunction& run) {
  const ComparisonOptions& c = options.comparison;
  check_comparison_options(c);
  if (seeds < 1 || first_seed < 0 || first_seed > std::numeric_limits<int64_t>::max() - seeds) {
    throw std::invalid_argument("run_sweep: first seed " + std::to_string(first_seed) + " and " + std::to_string(seeds) +
                                " seeds are invalid; expected seeds >= 1 and 0 <= first seed <= INT64_MAX - seeds");
  }
  const bool shard = !c.shard.whole();
  if (shard && options.aggregate_only) {
    throw std::invalid_argument("--shard " + c.shard.label() + " and --aggregate-only exclude each other; expected one of them");
  }
  std::vector<RunSpec> specs;
  for (int64_t s = 0; s < seeds; ++s) {
    for (const std::string& strategy : strategies) specs.push_back({strategy, static_cast<uint64_t>(first_seed + s)});
  }
  // Aggregating a folder that holds no sweep is a mistyped --out, not an empty result.
  if (options.aggregate_only && !std::filesystem::exists(std::filesystem::path(c.out) / "config.txt")) {
    throw std::invalid_argument("--aggregate-only: --out '" + c.out + "' holds no sweep (no config.txt); expected the "
                                "folder of the sweep to aggregate");
  }
  claim_output_folder(c.out, options.config_text,
                      shard || options.aggregate_only ? FolderAccess::kShared : FolderAccess::kExclusive);
  if (!options.config_toml.empty()) write_file_atomic(c.out + "/config.toml", options.config_toml);
  spdlog::info("{}", options.scale);
  const std::vector<RunRecord> records = options.aggregate_only ? collect_comparison(specs, c) : run_comparison(specs, c, run);
  if (shard) {
    // A shard answers for the runs it ran: other shards' diverged runs are theirs (and the
    // aggregation's) to report.
    std::vector<RunRecord> ran_here;
    size_t missing = 0;
    for (const RunRecord& r : records) {
      if (r.missing) ++missing;
      if (r.failed() && !r.resumed) ran_here.push_back(r);
    }
    spdlog::info("shard {}: {} of {} runs complete or failed, {} with other shards; once every shard is done, run the "
                 "same command with --aggregate-only instead of --shard", c.shard.label(), records.size() - missing,
                 records.size(), missing);
    return report_failures(ran_here);
  }
  int code = report_failures(records);
  const std::string summary = write_comparison_outputs(records, strategies, c.out, options.title, options.scale);
  spdlog::info("wrote {}/aggregate.csv and {}/summary.md{}", c.out, c.out,
               options.comparison.evaluations ? " (and evaluations_aggregate.csv)" : "");
  std::printf("%s", summary.c_str());
  if (!options.plot_script.empty()) {
    run_gnuplot(options.plot_script, c.out);
    spdlog::info("wrote the figures of {} into {}", options.plot_script, c.out);
  }
  const std::string missing = missing_runs_report(records);
  if (!missing.empty()) {
    spdlog::error("runs are missing (not complete in {}; the outputs cover the others):\n{}", c.out, missing);
    code = 1;
  }
  return code;
}

}  // namespace ar
