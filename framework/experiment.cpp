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

const char* kEpisodeHeader =
    "episode,return,length,mean_horizon,mean_model_error,mean_value_error,wall_seconds,steps_per_s,terminated,truncated";

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

std::string episodes_csv(const std::vector<EpisodeMetrics>& episodes) {
  std::string text = std::string(kEpisodeHeader) + "\n";
  for (const EpisodeMetrics& m : episodes) {
    text += std::to_string(m.episode) + ',' + num(m.return_) + ',' + std::to_string(m.length) + ',' +
            num(m.mean_horizon) + ',' + num(m.mean_model_error) + ',' + num(m.mean_value_error) + ',' +
            num(m.wall_seconds) + ',' + num(m.steps_per_second) + ',' + (m.terminated ? "1" : "0") + ',' +
            (m.truncated ? "1" : "0") + '\n';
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
            ",\"truncated\":" + (m.truncated ? "true" : "false") + "}\n";
  }
  return text;
}

std::vector<EpisodeMetrics> read_episodes_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("read_episodes_csv: cannot open '" + path + "'");
  std::string line;
  if (!std::getline(in, line) || line != kEpisodeHeader) {
    throw std::runtime_error("read_episodes_csv: '" + path + "' line 1 is not the expected header");
  }
  std::vector<EpisodeMetrics> out;
  int64_t line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    const std::vector<std::string> c = split(line);
    try {
      if (c.size() != 10) throw std::invalid_argument("expected 10 cells");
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
      out.push_back(m);
    } catch (const std::exception& e) {
      throw std::runtime_error("read_episodes_csv: '" + path + "' line " + std::to_string(line_no) + " is malformed (" +
                               e.what() + ")");
    }
  }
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

std::string run_failure_path(const std::string& out, const RunSpec& spec) {
  return (std::filesystem::path(out) / spec.strategy / ("seed_" + std::to_string(spec.seed)) / "FAILED").string();
}

std::string run_csv_path(const std::string& out, const RunSpec& spec) {
  return (std::filesystem::path(out) / spec.strategy / ("seed_" + std::to_string(spec.seed)) / "episodes.csv").string();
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
  std::string md = "# " + title + "\n\n" + scale + "\n\n";
  md += "| strategy | runs | mean return (all episodes) | mean return (last 20%) | mean horizon | env steps/s | run s |\n";
  md += "|---|---|---|---|---|---|---|\n";
  for (const std::string& s : strategies) {
    std::vector<double> all, last, horizon, sps;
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
          fmt(wall, 0) + " |\n";
  }
  md += "\n± is the 95% confidence interval across seeds (Student t). Mean horizon: simulated transitions kept per "
        "start state, averaged over learning steps. env steps/s: median over runs, learning included. run s: seconds "
        "summed over the strategy's runs (compute time, not wall time of the parallel experiment).\n";
  const std::string failures = failed_runs_report(runs);
  if (!failures.empty()) md += "\n**Failed runs** (diverged; not in the means above):\n\n" + failures;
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
  static const char* files[] = {"config.txt", "aggregate.csv", "summary.md", "episodes.csv", "episodes.jsonl", "FAILED", "config.toml"};
  for (const char* f : files) {
    const std::string prefix = std::string(f) + ".tmp.";
    if (name.size() == prefix.size() + 6 && name.compare(0, prefix.size(), prefix) == 0) return true;
  }
  return false;
}

// Removes what write_file_atomic leaves when killed between write and rename, in the places a
// comparison writes: <out> and <out>/<strategy>/seed_<n>/. Nothing else is touched (--out may be
// a folder with other files in it).
void remove_stale_temporaries(const std::filesystem::path& out) {
  std::error_code ec;
  auto sweep = [&](const std::filesystem::path& dir) {
    for (auto it = std::filesystem::directory_iterator(dir, ec); !ec && it != std::filesystem::end(it); it.increment(ec)) {
      if (it->is_regular_file(ec) && is_comparison_temporary(it->path().filename().string())) {
        spdlog::warn("removing {}, left by an interrupted write", it->path().string());
        std::filesystem::remove(it->path(), ec);
      }
    }
  };
  sweep(out);
  for (auto s = std::filesystem::directory_iterator(out, ec); !ec && s != std::filesystem::end(s); s.increment(ec)) {
    if (!s->is_directory(ec)) continue;
    for (auto r = std::filesystem::directory_iterator(s->path(), ec); !ec && r != std::filesystem::end(r); r.increment(ec)) {
      if (r->is_directory(ec) && r->path().filename().string().rfind("seed_", 0) == 0) sweep(r->path());
    }
  }
}
}  // namespace

void claim_output_folder(const std::string& out, const std::string& config_text) {
  if (out.empty()) throw std::invalid_argument("--out '' is invalid; expected a folder path");
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec || !std::filesystem::is_directory(out)) {
    throw std::invalid_argument("--out '" + out + "' cannot be created as a folder" + (ec ? ": " + ec.message() : ""));
  }
  // One invocation per folder: the lock lives as long as this process (the descriptor is never
  // closed), and the OS drops it when the process ends however it ends.
  const std::string lock_path = (std::filesystem::path(out) / ".lock").string();
  static std::mutex lock_mu;
  static std::map<std::string, int> held;
  {
    std::lock_guard<std::mutex> guard(lock_mu);
    const std::string key = std::filesystem::weakly_canonical(out).string();
    if (held.count(key) == 0) {
      const int fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
      if (fd < 0) {
        throw std::invalid_argument("--out '" + out + "' is not writable (cannot create " + lock_path +
                                    "): " + std::strerror(errno));
      }
      if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
        ::close(fd);
        throw std::invalid_argument("--out '" + out + "' is in use by another invocation (" + lock_path +
                                    " is locked); wait for it to finish or choose another --out");
      }
      held[key] = fd;
    }
  }
  const std::string path = (std::filesystem::path(out) / "config.txt").string();
  if (std::filesystem::exists(path)) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    if (ss.str() != config_text) {
      throw std::invalid_argument("--out " + out + " holds runs of a different configuration (see " + path +
                                  "); choose another --out or remove it");
    }
    remove_stale_temporaries(out);
    return;
  }
  write_file_atomic(path, config_text);
  remove_stale_temporaries(out);
}

std::string write_comparison_outputs(const std::vector<RunRecord>& records, const std::vector<std::string>& strategies,
                                     const std::string& out, const std::string& title, const std::string& scale) {
  write_file_atomic((std::filesystem::path(out) / "aggregate.csv").string(), aggregate_csv(aggregate(records, strategies)));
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

std::vector<RunRecord> run_comparison(const std::vector<RunSpec>& specs, const ComparisonOptions& options,
                                      const RunFunction& run) {
  if (options.jobs < 1) throw std::invalid_argument("run_comparison: jobs = " + std::to_string(options.jobs) + " is invalid; expected >= 1");
  if (options.episodes < 1) throw std::invalid_argument("run_comparison: episodes = " + std::to_string(options.episodes) + " is invalid; expected >= 1");
  if (!(options.progress_seconds > 0)) throw std::invalid_argument("run_comparison: progress_seconds must be > 0");
  std::vector<RunRecord> records(specs.size());
  std::vector<size_t> todo;
  for (size_t i = 0; i < specs.size(); ++i) {
    records[i].spec = specs[i];
    const std::string path = run_csv_path(options.out, specs[i]);
    const std::string marker = run_failure_path(options.out, specs[i]);
    if (std::filesystem::exists(marker)) {
      // The marker decides, whatever else is in the folder.
      std::ifstream in(marker);
      std::stringstream ss;
      ss << in.rdbuf();
      std::string text = ss.str();
      while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
      records[i].failure = text.empty() ? "diverged (empty FAILED marker)" : text;
      records[i].resumed = true;
      spdlog::warn("{} seed {} failed in an earlier invocation ({}); delete {} to run it again", specs[i].strategy,
                   specs[i].seed, records[i].failure, marker);
      continue;
    }
    if (std::filesystem::exists(path)) {
      try {
        std::vector<EpisodeMetrics> done = read_episodes_csv(path);
        validate_episodes(done, path);
        if (static_cast<int64_t>(done.size()) == options.episodes) {
          records[i].episodes = std::move(done);
          records[i].resumed = true;
          continue;
        }
        spdlog::info("{} has {} of {} episodes: running it again", path, done.size(), options.episodes);
      } catch (const std::runtime_error& e) {
        spdlog::warn("{}: running it again", e.what());
      }
    }
    todo.push_back(i);
  }
  if (todo.size() < specs.size()) {
    spdlog::info("resuming: {} of {} runs already complete in {}", specs.size() - todo.size(), specs.size(), options.out);
  }

  using clock = std::chrono::steady_clock;
  const auto start = clock::now();
  std::atomic<size_t> next{0}, runs_done{0};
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
      try {
        rec.episodes = run(rec.spec, [&](const EpisodeMetrics&) {
          ++episodes_done;
          return !failed.load();
        });
        // A run cut short by another run's failure is incomplete: not written, redone on resume.
        if (static_cast<int64_t>(rec.episodes.size()) != options.episodes) return;
        // The CSV last: its presence is what marks the run done.
        write_file_atomic((std::filesystem::path(run_csv_path(options.out, rec.spec)).parent_path() / "episodes.jsonl").string(),
                          episodes_jsonl(rec.spec, rec.episodes));
        write_file_atomic(run_csv_path(options.out, rec.spec), episodes_csv(rec.episodes));
        ++runs_done;
        spdlog::info("done: {} seed {} ({} episodes)", rec.spec.strategy, rec.spec.seed, rec.episodes.size());
      } catch (const DivergenceError& e) {
        // A diverged run is a result, not a crash: record it and let the others go on.
        rec.episodes.clear();
        rec.failure = e.what();
        try {
          write_file_atomic(run_failure_path(options.out, rec.spec), rec.failure + "\n");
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
    while (runs_done.load() < todo.size() && !failed) {
      cv.wait_for(lock, std::chrono::duration<double>(options.progress_seconds));
      if (runs_done.load() < todo.size() && !failed) progress();
    }
  }
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  if (!todo.empty()) progress();
  return records;
}

}  // namespace ar
