#pragma once
/// \file
/// Running a comparison of strategies over seeds: parallel runs, per-run CSV files that make a
/// stopped experiment resumable, aggregation across seeds with 95% confidence intervals, and a
/// markdown summary. Agent-agnostic: the caller supplies the function that performs one run.

#include "framework/loop.h"

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace ar {

/// One run of a comparison.
struct RunSpec {
  std::string strategy;  ///< label, e.g. "fixed3" (also the folder name)
  uint64_t seed = 0;
};

/// A finished run.
struct RunRecord {
  RunSpec spec;
  std::vector<EpisodeMetrics> episodes;
  /// Whether the record was loaded from an earlier invocation's CSV instead of run now.
  bool resumed = false;
  /// Empty for a completed run; for a run that diverged (DivergenceError), what diverged and
  /// where. Its folder then holds a FAILED marker with this text and no episodes.csv.
  std::string failure;
  bool failed() const { return !failure.empty(); }
};

/// Per-run CSV: episode,return,length,mean_horizon,mean_model_error,mean_value_error,
/// wall_seconds,steps_per_s,terminated,truncated (NaN written as "nan").
std::string episodes_csv(const std::vector<EpisodeMetrics>& episodes);
/// The same rows as JSON lines, one object per episode with the run's strategy and seed
/// ({"strategy":"fixed5","seed":0,"episode":0,"return":21,...,"terminated":true,"truncated":false};
/// non-finite values are null), written as episodes.jsonl next to episodes.csv for pandas/jq.
std::string episodes_jsonl(const RunSpec& run, const std::vector<EpisodeMetrics>& episodes);
/// Parses what episodes_csv wrote. Throws std::runtime_error naming the path and line on a
/// malformed file, and when the file does not exist.
std::vector<EpisodeMetrics> read_episodes_csv(const std::string& path);
/// Checks what a resume reads back: episode ids 0..n-1 in order, each once, and finite returns
/// and lengths. Throws std::runtime_error naming `path`, the line and what is wrong.
void validate_episodes(const std::vector<EpisodeMetrics>& episodes, const std::string& path);

/// `<out>/<strategy>/seed_<seed>/FAILED`: the marker of a diverged run.
std::string run_failure_path(const std::string& out, const RunSpec& spec);

/// `<out>/<strategy>/seed_<seed>/episodes.csv`.
std::string run_csv_path(const std::string& out, const RunSpec& spec);

/// Two-sided 95% Student-t quantile for `df` degrees of freedom (df >= 1): exact to 3 decimals
/// up to 30, then the value at the smallest df of the bins 31-40, 41-60, 61-100, 101+.
double t_quantile_975(int64_t df);

/// Mean and 95% CI half-width (t-based) of the evaluated values: NaN entries ("not evaluated",
/// e.g. no rollout yet) are skipped and not counted in n; an infinity is not dropped: the mean
/// is then that infinity (NaN when both signs occur) and the CI NaN. ci is NaN for n < 2.
struct MeanCi {
  double mean = 0.0, ci95 = 0.0;
  int64_t n = 0;
};
MeanCi mean_ci(const std::vector<double>& values);

/// Per strategy and episode, across seeds.
struct AggregateRow {
  std::string strategy;
  int64_t episode = 0;
  int64_t seeds = 0;
  MeanCi ret, length, horizon, model_error, value_error;
};
/// Rows ordered by `strategies` then episode; an episode appears while at least one run has it.
std::vector<AggregateRow> aggregate(const std::vector<RunRecord>& runs, const std::vector<std::string>& strategies);
/// CSV: strategy,episode,seeds,return_mean,return_ci95,length_mean,horizon_mean,horizon_ci95,
/// model_error_mean,model_error_ci95,value_error_mean,value_error_ci95.
std::string aggregate_csv(const std::vector<AggregateRow>& rows);

/// Markdown table per strategy: runs, mean return over all episodes (mean over seeds of each
/// run's mean, with 95% CI), the same over the last 20% of episodes, mean horizon, env steps/s
/// (median over runs), wall time. `title` and `scale` head the file. Failed runs are counted
/// in the runs column ("2 + 1 failed") and listed below the table; they have no returns.
std::string summary_markdown(const std::vector<RunRecord>& runs, const std::vector<std::string>& strategies,
                             const std::string& title, const std::string& scale);

/// Parses a comma-separated strategy list ("none,fixed1,adaptive") into canonical labels
/// (rollout_options_from_label(s).label()). Throws std::invalid_argument on an unknown label, a
/// duplicate (also "fixed01" next to "fixed1") or an empty list.
std::vector<std::string> parse_strategy_list(const std::string& text);

/// Throws std::invalid_argument when `path` holds a quote, $ or backslash (paths are passed
/// to gnuplot through a shell); `what` names the flag in the message.
void check_plain_path(const std::string& path, const std::string& what);

/// Makes `out` the folder of this configuration, for this process only: takes an exclusive lock
/// on `<out>/.lock` (held until the process exits; a second invocation on the same folder gets
/// std::invalid_argument naming it), then, under the lock, writes `<out>/config.txt` atomically
/// or, when one is there already with different text, throws std::invalid_argument (results of
/// two configurations never mix on resume), and removes temporary files that a killed writer
/// left behind (`*.tmp.*`). An empty `out` or one that cannot be created or written is an
/// std::invalid_argument naming it, before any run starts.
void claim_output_folder(const std::string& out, const std::string& config_text);

/// Writes `<out>/aggregate.csv` and `<out>/summary.md` (atomically); returns the summary.
std::string write_comparison_outputs(const std::vector<RunRecord>& records, const std::vector<std::string>& strategies,
                                     const std::string& out, const std::string& title, const std::string& scale);

/// Runs `gnuplot -e "dir='<out>'; outdir='<tmp>'" <script>` with the figures written into a
/// temporary folder under `out` and renamed into `out` once gnuplot succeeded (a killed plot
/// leaves no half-written PNG); throws std::runtime_error when it fails.
void run_gnuplot(const std::string& script, const std::string& out);
/// Throws std::invalid_argument when gnuplot is not on PATH or `script` is not a readable file
/// with a plain path (checked before any run starts when plots are wanted).
void check_plot_prerequisites(const std::string& script, const std::string& what);

/// Options for run_comparison.
struct ComparisonOptions {
  std::string out;  ///< output folder
  int64_t jobs = 2;  ///< runs in parallel (one thread each)
  /// Expected episodes per run: a CSV with this many rows counts as done and is reused.
  int64_t episodes = 0;
  double progress_seconds = 15.0;  ///< period of the progress log line
};

/// Performs one run; `on_episode` must be called after each episode (progress counting).
using RunFunction = std::function<std::vector<EpisodeMetrics>(const RunSpec&, const EpisodeCallback& on_episode)>;

/// Runs every spec not already complete on disk, `jobs` at a time, writing each run's CSV
/// atomically when it finishes, and logs a progress line (runs done, episodes, ETA). Returns the
/// records in the order of `specs`. A run that diverges (DivergenceError) is recorded as failed
/// (RunRecord::failure, a FAILED marker in its folder) and the others go on; a resume keeps a
/// failed run failed (delete the marker to retry it). A CSV on disk that does not validate
/// (validate_episodes) is run again with a warning. Any other exception in a run stops the
/// other runs at their next episode end (incomplete runs are not written; a resume redoes them)
/// and is rethrown; completed runs' files stay on disk.
std::vector<RunRecord> run_comparison(const std::vector<RunSpec>& specs, const ComparisonOptions& options,
                                      const RunFunction& run);

/// The failed runs of `records`, one line each ("adaptive seed 3: V loss is inf ..."), empty when
/// none failed. Mains print it and exit 1 after writing their outputs.
std::string failed_runs_report(const std::vector<RunRecord>& records);

/// A main's exit code after its outputs are written: 0 when every run finished; otherwise logs
/// failed_runs_report as an error and returns 1.
int report_failures(const std::vector<RunRecord>& records);

}  // namespace ar
