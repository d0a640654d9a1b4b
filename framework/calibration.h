#pragma once
/// \file
/// Ground-truth calibration of a model-based agent's uncertainty (docs/calibration.md). The envs
/// are exact and resettable to any state, so the true error of every imagined step can be
/// measured: from M replay start states the agent's models roll out H steps with K particles
/// (exactly as its rollouts do, with a fixed horizon and no stop), the same action sequence is
/// replayed in the true env from the same states, and per step h the true error of the particle
/// mean is set against the models' predicted variance and against the stop test that uses it.
/// V's uncertainty is set against the true discounted return of the greedy policy.
///
/// Every quantity is normalized as the paper's stop test normalizes it (a fresh replay
/// normalizer refreshed on the agent's replay, or none):
///   e_h = max_d norm((mean_d - true_d)^2)   the true error of the particle mean,
///   u_h = max_d norm(var_f,d)               the model's predicted variance (the test's left side),
///   w_h = norm(var_V(mean))                 V's variance at the mean state (the right side).
/// The adaptive test stops before step h when u_h > c w_h; the oracle stops when e_h > c w_h.

#include "framework/agent.h"

#include <ATen/core/Generator.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace ar {

/// Options of calibrate().
/// Example: `calibrate(agent.model_access(), make_env, CalibrationOptions().horizon(10), gen)`.
struct CalibrationOptions {
  /// M: up to this many start states: M distinct replay transitions are drawn and those whose
  /// next state is not terminal start the rollouts from it (as in the agent's Dyna step); fewer
  /// when the replay holds fewer. Default: 256.
  int64_t starts_ = 256;
  /// H: model steps of every rollout (a fixed horizon; the adaptive test is evaluated, not
  /// applied). Default: 10.
  int64_t horizon_ = 10;
  /// K: particles and value samples; 0: the agent's rollout's K. Default: 0.
  int64_t particles_ = 0;
  /// c of the adaptive test (u > c w). Default: 1 (the paper).
  double threshold_ = 1.0;
  /// The normalization: "replay" (the paper's: state variance of the replay, variance of
  /// E[V(s)] over replay states, refreshed once on the agent's replay), "replay-rownoise" (the
  /// PyTorch peer's divisor) or "none" (raw variances). Default: "replay".
  std::string normalizer_ = "replay";
  /// Replay states sampled for the value divisor. Default: 256 (RolloutOptions' default).
  int64_t normalize_samples_ = 256;
  /// Cap of the true greedy returns in env steps (the truncated tail is at most
  /// gamma^cap r_max / (1 - gamma)). The env's time limit does not end them: V bootstraps through
  /// truncation, so a true trajectory the limit cuts continues from its state. Default: 500.
  int64_t return_steps_ = 500;
  /// Bootstrap resamples (over start states) of the rank correlations' 95% intervals.
  /// Default: 1000.
  int64_t bootstrap_ = 1000;
  /// Bins of the reliability diagrams (equal-count bins of the predicted variance). Default: 10.
  int64_t bins_ = 10;
  /// Resample particles from N(mean, var) after each step, as the agents' rollouts do.
  /// Default: true.
  bool resample_ = true;

  CalibrationOptions& starts(int64_t v) { starts_ = v; return *this; }
  CalibrationOptions& horizon(int64_t v) { horizon_ = v; return *this; }
  CalibrationOptions& particles(int64_t v) { particles_ = v; return *this; }
  CalibrationOptions& threshold(double v) { threshold_ = v; return *this; }
  CalibrationOptions& normalizer(std::string v) { normalizer_ = std::move(v); return *this; }
  CalibrationOptions& normalize_samples(int64_t v) { normalize_samples_ = v; return *this; }
  CalibrationOptions& return_steps(int64_t v) { return_steps_ = v; return *this; }
  CalibrationOptions& bootstrap(int64_t v) { bootstrap_ = v; return *this; }
  CalibrationOptions& bins(int64_t v) { bins_ = v; return *this; }
  CalibrationOptions& resample(bool v) { resample_ = v; return *this; }
  /// Throws std::invalid_argument naming the field and its value.
  void validate() const;
};

/// A rank correlation with its bootstrap interval. NaN when undefined (fewer than 3 pairs, or
/// a constant side).
struct RankCorrelation {
  double rho = 0.0;
  double low = 0.0, high = 0.0;  ///< 2.5% and 97.5% bootstrap percentiles
};

/// Model step h (1-based: the state after h model steps), over the rows evaluated there.
struct CalibrationStep {
  int64_t step = 0;
  /// Rows whose model rollout and true replay both reached this step.
  int64_t rows = 0;
  double true_error_mean = 0.0, true_error_median = 0.0;  ///< e_h
  double model_var_mean = 0.0, model_var_median = 0.0;    ///< u_h
  double value_var_mean = 0.0;                            ///< w_h
  /// Spearman's rho between u_h and e_h over the rows, with its bootstrap interval.
  RankCorrelation spearman;
  /// Median over the rows of e_h / u_h (1: the variance has the true error's scale).
  double ratio_median = 0.0;
  /// Mean over rows and dimensions of (mean_d - true_d)^2 / var_f,d (unnormalized). For a
  /// Gaussian cloud the true state is drawn from, its expectation is (1 + 1/K) (K - 1) / (K - 3)
  /// (1.41 at K = 10): below that the cloud is too wide, above too narrow.
  double z2_mean = 0.0;
  /// Rows whose adaptive test first fires at this step; of them, those where the true error
  /// exceeds the threshold too (e_h > c w_h: the stop was justified).
  int64_t stops = 0, stops_justified = 0;
  /// Rows whose oracle test (e_h > c w_h) first fires at this step.
  int64_t oracle_stops = 0;
};

/// One start state.
struct CalibrationRow {
  /// The start state (an observation) [D].
  std::vector<double> start;
  /// Steps evaluated (H unless the model predicted, or the true env reached, a terminal state;
  /// the env's time limit is stepped through, as for the returns).
  int64_t evaluated = 0;
  /// Transitions the adaptive test keeps (the first firing step - 1, else `evaluated`), and
  /// the same for the oracle.
  int64_t rule_horizon = 0, oracle_horizon = 0;
  /// V at the start state: mean and variance of the K samples, the variance normalized.
  double value_mean = 0.0, value_var = 0.0, value_var_normalized = 0.0;
  /// The discounted return of the agent's greedy policy from the start state in the true env,
  /// the steps it ran and whether it ended in a terminal state.
  double true_return = 0.0;
  int64_t return_steps = 0;
  bool return_terminated = false;
};

/// One bin of a reliability diagram: the mean predicted variance and the mean observed squared
/// error of its points.
struct ReliabilityBin {
  double predicted = 0.0, observed = 0.0;
  int64_t count = 0;
};

/// One (row, step) pair of the per-step record, for per-row evidence.
struct CalibrationPair {
  int64_t row = 0, step = 0;
  double true_error = 0.0, model_var = 0.0, value_var = 0.0;
};

/// What calibrate() measured.
struct CalibrationResult {
  std::string normalizer;        ///< the normalization used
  int64_t particles = 0;         ///< K
  double threshold = 1.0;        ///< c
  std::vector<CalibrationStep> steps;  ///< h = 1 .. steps run
  std::vector<CalibrationRow> rows;    ///< one per start state
  std::vector<CalibrationPair> pairs;  ///< every evaluated (row, step)
  /// Reliability of f: points (row, step, dimension), normalized var_f,d against the normalized
  /// squared error of the mean in that dimension.
  std::vector<ReliabilityBin> model_bins;
  /// Reliability of V: points (row), var_V against (E[V] - true return)^2.
  std::vector<ReliabilityBin> value_bins;
  /// Spearman's rho between var_V and (E[V] - true return)^2 over the rows.
  RankCorrelation value_spearman;
  /// Median over the rows of (E[V] - true return)^2 / var_V.
  double value_ratio_median = 0.0;
};

/// Makes a fresh instance of the agent's env (the true replays run M of them at once).
using EnvFactory = std::function<std::unique_ptr<Env>()>;

/// Measures `agent`'s uncertainty against the true env (see the file comment). The agent must be
/// model-based (ModelAccess::available()) and should be a copy loaded from a snapshot
/// (load_agent): its policy and value callbacks draw from its own generators. Start states,
/// particles, the normalizer's samples and the bootstrap draw from `gen`. Throws
/// std::invalid_argument on invalid options, a value-space normalizer, or fewer than 3 start
/// states; std::logic_error when the agent has no models.
CalibrationResult calibrate(const ModelAccess& agent, const EnvFactory& make_env, const CalibrationOptions& options,
                            at::Generator& gen);

/// Spearman's rank correlation of x and y (ties get their mean rank); NaN when x and y differ in
/// size, hold fewer than 3 pairs or either side is constant.
double spearman(const std::vector<double>& x, const std::vector<double>& y);

/// spearman(x, y) with the 2.5% and 97.5% percentiles of `resamples` bootstrap resamples of the
/// pairs (drawn from `gen`; resamples where rho is undefined are left out).
RankCorrelation spearman_interval(const std::vector<double>& x, const std::vector<double>& y, int64_t resamples,
                                  at::Generator& gen);

/// `bins` equal-count bins of the points sorted by `predicted` (the last bin takes the rest;
/// fewer bins when there are fewer points). predicted and observed have the same size.
std::vector<ReliabilityBin> reliability_bins(const std::vector<double>& predicted, const std::vector<double>& observed,
                                             int64_t bins);

/// CSV text of a result's parts, each line prefixed by `key_values` under the header
/// `key_header` (e.g. "seed,episode" and "3,50"; both empty for none).
std::string calibration_steps_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values);
std::string calibration_rows_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values);
std::string calibration_pairs_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values);
/// Both reliability diagrams: column `kind` is "model" or "value".
std::string calibration_bins_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values);
/// One line of whole-result figures: rows, value_spearman (with its interval), value_ratio_median,
/// the mean rule and oracle horizons, and the fraction of rule stops that were justified.
std::string calibration_summary_csv(const CalibrationResult& r, const std::string& key_header,
                                    const std::string& key_values);

}  // namespace ar
