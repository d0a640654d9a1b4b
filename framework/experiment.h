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

// Only named here (estimated_run_cost): framework/rollout.h defines it.
struct RolloutOptions;

/// One run of a comparison.
struct RunSpec {
  std::string strategy;  ///< label, e.g. "fixed3" (also the folder name)
  uint64_t seed = 0;
};

/// A finished run.
struct RunRecord {
  RunSpec spec;
  std::vector<EpisodeMetrics> episodes;
  /// Greedy evaluation episodes (train_and_evaluate), empty when the sweep does not evaluate;
  /// on disk as evaluations.csv next to episodes.csv.
  std::vector<EvaluationMetrics> evaluations;
  /// Whether the record was loaded from an earlier invocation's CSV instead of run now.
  bool resumed = false;
  /// Empty for a completed run; for a run that diverged (DivergenceError), what diverged and
  /// where. Its folder then holds a FAILED marker with this text and no episodes.csv.
  std::string failure;
  bool failed() const { return !failure.empty(); }
  /// Neither complete nor failed on disk, and not run by this invocation: another shard's run
  /// (run_comparison with a shard), or one that no shard has finished yet (collect_comparison).
  bool missing = false;
};

/// One slice of a sweep for a job array: shard `index` of `count`, 0 <= index < count.
struct Shard {
  int64_t index = 0, count = 1;
  /// Whether this is the whole sweep (count == 1).
  bool whole() const { return count == 1; }
  /// "I/N".
  std::string label() const;
  /// Throws std::invalid_argument naming the values unless 1 <= count <= 100000 and 0 <= index < count.
  void validate() const;
};
/// Parses "I/N" (0-based I). Throws std::invalid_argument naming the text and what was expected.
Shard parse_shard(const std::string& text);
/// The shard a Slurm job array task is: index SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of
/// SLURM_ARRAY_TASK_COUNT. The arguments are those variables' values and SLURM_ARRAY_TASK_MAX's
/// (nullptr when unset); returns nullopt when the task id is unset (not an array task). Throws
/// std::invalid_argument when any of the four is missing or not an integer, or the ids are not
/// consecutive (MAX - MIN + 1 != COUNT: a step, --array=0-62:2, or a list): pass --shard then.
std::optional<Shard> shard_from_slurm(const char* task_id, const char* task_min, const char* task_max,
                                      const char* task_count);

/// A run's estimated cost relative to a run without rollouts: 1 + 0.6 x the maximum horizon of
/// the rule `rollout` builds. The factor is the measured cost of one rollout step
/// relative to an env step with its learning (docs/performance.md: none 1180, fixed5 288 env
/// steps/s). Rules that stop early (adaptive, macura, ...) cost less than this bound; the
/// claims of run_comparison even out what the estimate gets wrong when shards run at once.
double estimated_run_cost(const RolloutOptions& rollout);
/// The indices of `specs` that shard `shard` runs, in the order it runs them: a greedy
/// longest-first partition by `cost` (each spec, dearest first, goes to the shard with the least
/// total so far; ties by position and shard index), so every shard computes the same partition
/// on its own. The whole sweep (count 1) is every index seed by seed (ascending), each seed's
/// runs dearest first (ties by position): a stopped sweep leaves every strategy within one seed
/// of the others, and with several jobs the sweep ends on its cheapest runs, so no job idles
/// long while another finishes an expensive one (a run's result does not depend on when it runs).
std::vector<size_t> shard_runs(const std::vector<RunSpec>& specs, const Shard& shard,
                               const std::function<double(const RunSpec&)>& cost);

/// Per-run CSV: episode,return,length,mean_horizon,mean_model_error,mean_value_error,
/// wall_seconds,steps_per_s,terminated,truncated,mean_sim_trained,value_divisor,
/// mean_value_variance,policy_change,mean_novelty,mean_real_novelty (NaN written as "nan").
/// read_episodes_csv also reads the files of earlier versions, of the first ten columns only
/// (before the diagnostics) or the first thirteen (before the probe and novelty columns), with
/// the missing columns NaN.
std::string episodes_csv(const std::vector<EpisodeMetrics>& episodes);
/// The same rows as JSON lines, one object per episode with the run's strategy and seed
/// ({"strategy":"fixed5","seed":0,"episode":0,"return":21,...,"terminated":true,"truncated":false};
/// non-finite values are null), written as episodes.jsonl next to episodes.csv for pandas/jq.
std::string episodes_jsonl(const RunSpec& run, const std::vector<EpisodeMetrics>& episodes);
/// Per-run evaluation CSV: after_episode,index,return,length,terminated,truncated.
std::string evaluations_csv(const std::vector<EvaluationMetrics>& evaluations);
/// Parses what evaluations_csv wrote and checks it (finite returns, lengths >= 1, after_episode
/// increasing by evaluation, index 0..M-1 within each). Throws std::runtime_error naming the path
/// and line.
std::vector<EvaluationMetrics> read_evaluations_csv(const std::string& path);

/// Parses what episodes_csv wrote. Throws std::runtime_error naming the path and line on a
/// malformed file, and when the file does not exist.
std::vector<EpisodeMetrics> read_episodes_csv(const std::string& path);
/// Checks what a resume reads back: episode ids 0..n-1 in order, each once, and finite returns
/// and lengths. Throws std::runtime_error naming `path`, the line and what is wrong.
void validate_episodes(const std::vector<EpisodeMetrics>& episodes, const std::string& path);

/// `<out>/<strategy>/seed_<seed>`: a run's folder, which holds its episodes.csv and what else
/// the run writes (checkpoint, FAILED marker, an experiment's own files such as snapshots).
std::string run_folder(const std::string& out, const RunSpec& spec);

/// `<out>/<strategy>/seed_<seed>/FAILED`: the marker of a diverged run.
std::string run_failure_path(const std::string& out, const RunSpec& spec);

/// `<out>/<strategy>/seed_<seed>/checkpoint.pt`: where a run's checkpoints go
/// (LoopOptions::checkpoint_path_); run_comparison removes it once the run's CSV (or FAILED
/// marker) is written.
std::string run_checkpoint_path(const std::string& out, const RunSpec& spec);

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

/// Per strategy and evaluation (after_episode), across seeds: the mean over each run's
/// evaluation episodes of that evaluation, then mean and 95% CI over the runs that have it.
struct EvaluationAggregateRow {
  std::string strategy;
  int64_t after_episode = 0;
  int64_t seeds = 0;
  MeanCi ret;
};
/// Rows ordered by `strategies` then after_episode; empty when no run evaluates.
std::vector<EvaluationAggregateRow> aggregate_evaluations(const std::vector<RunRecord>& runs,
                                                          const std::vector<std::string>& strategies);
/// CSV: strategy,after_episode,seeds,greedy_return_mean,greedy_return_ci95.
std::string evaluations_aggregate_csv(const std::vector<EvaluationAggregateRow>& rows);

/// Markdown table per strategy: runs, mean return over all episodes (mean over seeds of each
/// run's mean, with 95% CI), the same over the last 20% of episodes, mean horizon, env steps/s
/// (median over runs), wall time; when runs evaluate, two more columns: the greedy return of
/// the last evaluation and over all evaluations (each run's mean, then mean and CI over seeds). `title` and `scale` head the file. Failed runs are counted
/// in the runs column ("2 + 1 failed") and listed below the table; they have no returns. Missing
/// runs (RunRecord::missing) are listed below it too.
std::string summary_markdown(const std::vector<RunRecord>& runs, const std::vector<std::string>& strategies,
                             const std::string& title, const std::string& scale);

/// Parses a comma-separated strategy list ("none,fixed1,adaptive") into canonical labels
/// (rollout_options_from_label(s).label()). Throws std::invalid_argument on an unknown label, a
/// duplicate (also "fixed01" next to "fixed1") or an empty list.
std::vector<std::string> parse_strategy_list(const std::string& text);

/// Throws std::invalid_argument when `path` holds a quote, $ or backslash (paths are passed
/// to gnuplot through a shell); `what` names the flag in the message.
void check_plain_path(const std::string& path, const std::string& what);

/// How an invocation holds its output folder.
enum class FolderAccess {
  kExclusive,  ///< one invocation owns the folder (a whole sweep)
  kShared,     ///< shards of one sweep and --aggregate-only share it; each run is claimed on its own
};

/// Makes `out` the folder of this configuration: takes a lock on `<out>/.lock` (held until the
/// process exits), exclusive or shared by `access` (an exclusive holder and any other holder
/// exclude each other: the second gets std::invalid_argument naming the folder), then, under
/// `<out>/.config.lock`, writes `<out>/config.txt` atomically or, when one is there already with
/// different text, throws std::invalid_argument (results of two configurations never mix), and
/// removes temporary files that a killed writer left behind (`*.tmp.*`; with shared access only
/// config.txt's at the top, the run folders' when their run is claimed). An empty `out` or one
/// that cannot be created or written is an std::invalid_argument naming it, before any run starts.
void claim_output_folder(const std::string& out, const std::string& config_text,
                         FolderAccess access = FolderAccess::kExclusive);

/// Writes `<out>/aggregate.csv`, `<out>/summary.md` and, when runs evaluate,
/// `<out>/evaluations_aggregate.csv` (atomically); returns the summary.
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
  /// Whether runs evaluate (LoopOptions::eval_every_ > 0): a run then counts as done only with
  /// a valid evaluations.csv too.
  bool evaluations = false;
  double progress_seconds = 15.0;  ///< period of the progress log line
  /// The slice of `specs` this invocation runs (shard_runs). A shard then also takes on runs of
  /// the other shards that nobody has claimed yet (dearest first), so shards that start
  /// together finish together whatever the cost estimate got wrong. Needs the folder claimed
  /// with FolderAccess::kShared when count > 1.
  Shard shard;
  /// The cost estimate of the partition and of the order of runs (shard_runs);
  /// when unset, shards use estimated_run_cost of rollout_options_from_label(strategy) (default
  /// particles and cap: pass the main's own) and a whole sweep runs in the order of specs.
  std::function<double(const RunSpec&)> cost;
};

/// What one run returns: its training episodes and (when it evaluates) its evaluation episodes.
/// Implicit from a vector of episodes, so a run function may return train()'s result as it is.
struct RunResult {
  std::vector<EpisodeMetrics> episodes;
  std::vector<EvaluationMetrics> evaluations;
  RunResult(std::vector<EpisodeMetrics> e = {}) : episodes(std::move(e)) {}  // NOLINT: implicit on purpose
  RunResult(TrainResult t) : episodes(std::move(t.episodes)), evaluations(std::move(t.evaluations)) {}  // NOLINT
};

/// Performs one run; `on_episode` must be called after each episode (progress counting).
using RunFunction = std::function<RunResult(const RunSpec&, const EpisodeCallback& on_episode)>;

/// Runs every spec not already complete on disk, `jobs` at a time, writing each run's CSV
/// atomically when it finishes, and logs a progress line (runs done, episodes, ETA). Returns the
/// records in the order of `specs`. Each run is claimed while it runs (an exclusive lock on
/// `<run folder>/.claim`, which the OS drops when the process dies, so a killed shard's run is
/// free for its successor): a run claimed by another process is skipped and comes back with
/// RunRecord::missing, unless it is complete on disk when this invocation ends. A run that diverges (DivergenceError) is recorded as failed
/// (RunRecord::failure, a FAILED marker in its folder) and the others go on; a resume keeps a
/// failed run failed (delete the marker to retry it). A CSV on disk that does not validate
/// (validate_episodes) is run again with a warning. Any other exception in a run stops the
/// other runs at their next episode end (incomplete runs are not written; a resume redoes them)
/// and is rethrown; completed runs' files stay on disk.
std::vector<RunRecord> run_comparison(const std::vector<RunSpec>& specs, const ComparisonOptions& options,
                                      const RunFunction& run);

/// What `specs` have on disk in options.out, nothing run: complete runs with their episodes,
/// failed runs with their failure, the rest RunRecord::missing (an aggregation of whatever is
/// complete, e.g. after the shards of a job array). Files are read and validated as a resume does.
std::vector<RunRecord> collect_comparison(const std::vector<RunSpec>& specs, const ComparisonOptions& options);

/// The missing runs of `records`, one line each ("adaptive seed 3"), empty when none is missing.
std::string missing_runs_report(const std::vector<RunRecord>& records);

/// What a main's sweep does besides building its agents (run_sweep).
struct SweepOptions {
  /// out, jobs, episodes, shard and cost of the runs.
  ComparisonOptions comparison;
  /// Run nothing: aggregate what is complete in the folder and list what is missing.
  bool aggregate_only = false;
  /// The folder's fingerprint, `<out>/config.txt` (claim_output_folder).
  std::string config_text;
  /// Written as `<out>/config.toml` (atomically) unless empty.
  std::string config_toml;
  /// Heads of summary.md (summary_markdown).
  std::string title, scale;
  /// gnuplot script run on the folder once aggregated; empty: no figures.
  std::string plot_script;
};

/// A main's sweep over `strategies` x seeds first_seed .. first_seed + seeds - 1 (seed-major, as
/// RunSpecs): claims the folder (shared when sharded or aggregating only), writes config.toml,
/// then
/// - whole sweep: runs what is not complete, writes aggregate.csv, summary.md (printed on
///   stdout) and the figures;
/// - a shard (comparison.shard.count > 1): runs its share (run_comparison) and writes no
///   aggregate: the last step of a job array is the same command with aggregate_only;
/// - aggregate_only: collects what is complete (collect_comparison) and writes the outputs of it.
/// Returns the exit code: 0, or 1 (logged) when runs failed or, aggregating, are missing.
/// Throws what claim_output_folder and run_comparison throw.
int run_sweep(const std::vector<std::string>& strategies, int64_t first_seed, int64_t seeds, const SweepOptions& options,
              const RunFunction& run);

/// The failed runs of `records`, one line each ("adaptive seed 3: V loss is inf ..."), empty when
/// none failed. Mains print it and exit 1 after writing their outputs.
std::string failed_runs_report(const std::vector<RunRecord>& records);

/// A main's exit code after its outputs are written: 0 when every run finished; otherwise logs
/// failed_runs_report as an error and returns 1.
int report_failures(const std::vector<RunRecord>& records);

}  // namespace ar
