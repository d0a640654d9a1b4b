#include "framework/calibration.h"

#include "framework/horizon_rules.h"
#include "framework/replay.h"
#include "framework/rollout.h"
#include "framework/seeding.h"
#include "models/mlp.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Floor of a predicted variance in a ratio (a constant dimension predicts 0).
constexpr double kVarFloor = 1e-12;

template <typename T>
[[noreturn]] void fail(const char* field, const T& value, const std::string& expected) {
  std::ostringstream os;
  os << "CalibrationOptions: " << field << " = " << value << " is invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

double mean_of(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

double median_of(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  const double hi = v[m];
  if (v.size() % 2 == 1) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
}

// Mean ranks (1-based), ties sharing the mean of their positions.
std::vector<double> ranks(const std::vector<double>& x) {
  std::vector<size_t> order(x.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return x[a] < x[b]; });
  std::vector<double> r(x.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && x[order[j + 1]] == x[order[i]]) ++j;
    const double mean_rank = 0.5 * static_cast<double>(i + j) + 1.0;
    for (size_t k = i; k <= j; ++k) r[order[k]] = mean_rank;
    i = j + 1;
  }
  return r;
}

double pearson(const std::vector<double>& x, const std::vector<double>& y) {
  const double mx = mean_of(x), my = mean_of(y);
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  if (sxx <= 0 || syy <= 0) return kNaN;
  return sxy / std::sqrt(sxx * syy);
}

// The q-quantile (linear interpolation between order statistics) of sorted values.
double quantile_sorted(const std::vector<double>& s, double q) {
  if (s.empty()) return kNaN;
  const double pos = q * static_cast<double>(s.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, s.size() - 1);
  return s[lo] + (pos - static_cast<double>(lo)) * (s[hi] - s[lo]);
}

std::vector<double> to_vector(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kDouble).contiguous().reshape({-1});
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

std::unique_ptr<VarianceNormalizer> make_calibration_normalizer(const CalibrationOptions& o) {
  if (o.normalizer_ == "none") return std::make_unique<NoNormalization>();
  return std::make_unique<ReplayNormalization>(/*every=*/1, o.normalize_samples_, o.normalizer_ == "replay-rownoise");
}

Action to_action(const torch::Tensor& actions, int64_t row) {
  if (actions.dim() == 1) return Action::discrete(actions[row].item<int64_t>());
  const torch::Tensor a = actions[row].to(torch::kDouble).contiguous();
  return Action::continuous(Eigen::Map<const Eigen::VectorXd>(a.data_ptr<double>(), a.numel()));
}

Eigen::VectorXf row_vector(const torch::Tensor& states, int64_t row) {
  const torch::Tensor s = states[row].contiguous();
  return Eigen::Map<const Eigen::VectorXf>(s.data_ptr<float>(), s.numel());
}

// One true step that ignores the time limit: V bootstraps through truncation (the agents treat it
// as non-terminal), so the true trajectory continues from where the limit cut it.
StepResult step_through_limit(Env& env, const Action& action) {
  StepResult r = env.step(action);
  if (r.truncated && !r.terminated) env.reset_to_state(env.state());
  return r;
}

// What the observer keeps of one rollout step.
struct StepRecord {
  torch::Tensor rows, actions, mean, var, value_var, terminal;
};

}  // namespace

void CalibrationOptions::validate() const {
  if (starts_ < 3 || starts_ > 1000000) fail("starts", starts_, "a value in [3, 1000000]");
  if (horizon_ < 1 || horizon_ > 1000) fail("horizon", horizon_, "a value in [1, 1000]");
  if (particles_ != 0 && (particles_ < 2 || particles_ > 100000)) fail("particles", particles_, "0 (the agent's K) or a value in [2, 100000]");
  if (!(threshold_ > 0) || !std::isfinite(threshold_)) fail("threshold", threshold_, "a finite value > 0");
  if (normalizer_ != "replay" && normalizer_ != "replay-rownoise" && normalizer_ != "none") {
    fail("normalizer", normalizer_, "replay, replay-rownoise or none");
  }
  if (normalize_samples_ < 2 || normalize_samples_ > 10000000) fail("normalize_samples", normalize_samples_, "a value in [2, 10000000]");
  if (return_steps_ < 1 || return_steps_ > 1000000) fail("return_steps", return_steps_, "a value in [1, 1000000]");
  if (bootstrap_ < 0 || bootstrap_ > 1000000) fail("bootstrap", bootstrap_, "a value in [0, 1000000] (0: no intervals)");
  if (bins_ < 1 || bins_ > 10000) fail("bins", bins_, "a value in [1, 10000]");
}

double spearman(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size() || x.size() < 3) return kNaN;
  return pearson(ranks(x), ranks(y));
}

RankCorrelation spearman_interval(const std::vector<double>& x, const std::vector<double>& y, int64_t resamples,
                                  at::Generator& gen) {
  RankCorrelation r{spearman(x, y), kNaN, kNaN};
  if (std::isnan(r.rho) || resamples <= 0) return r;
  const auto n = static_cast<int64_t>(x.size());
  std::vector<double> rhos, bx(x.size()), by(y.size());
  rhos.reserve(static_cast<size_t>(resamples));
  for (int64_t b = 0; b < resamples; ++b) {
    for (int64_t i = 0; i < n; ++i) {
      const auto j = static_cast<size_t>(uniform_int(gen, n));
      bx[static_cast<size_t>(i)] = x[j];
      by[static_cast<size_t>(i)] = y[j];
    }
    const double rho = spearman(bx, by);
    if (!std::isnan(rho)) rhos.push_back(rho);
  }
  std::sort(rhos.begin(), rhos.end());
  r.low = quantile_sorted(rhos, 0.025);
  r.high = quantile_sorted(rhos, 0.975);
  return r;
}

std::vector<ReliabilityBin> reliability_bins(const std::vector<double>& predicted, const std::vector<double>& observed,
                                             int64_t bins) {
  if (predicted.size() != observed.size()) throw std::invalid_argument("reliability_bins: predicted and observed differ in size");
  std::vector<size_t> order(predicted.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return predicted[a] < predicted[b]; });
  const auto n = static_cast<int64_t>(order.size());
  const int64_t nb = std::min(bins, n);
  std::vector<ReliabilityBin> out;
  for (int64_t k = 0; k < nb; ++k) {
    const int64_t lo = k * (n / nb), hi = k + 1 == nb ? n : (k + 1) * (n / nb);
    ReliabilityBin bin;
    for (int64_t i = lo; i < hi; ++i) {
      bin.predicted += predicted[order[static_cast<size_t>(i)]];
      bin.observed += observed[order[static_cast<size_t>(i)]];
    }
    bin.count = hi - lo;
    bin.predicted /= static_cast<double>(bin.count);
    bin.observed /= static_cast<double>(bin.count);
    out.push_back(bin);
  }
  return out;
}

CalibrationResult calibrate(const ModelAccess& agent, const EnvFactory& make_env, const CalibrationOptions& o,
                            at::Generator& gen) {
  o.validate();
  if (!agent.available()) throw std::logic_error("calibrate: the agent has no models (Agent::model_access)");
  torch::NoGradGuard no_grad;
  const RolloutModels& models = *agent.models;
  const ReplayBuffer& replay = *agent.replay;
  const int64_t k = o.particles_ > 0 ? o.particles_ : agent.rollout->options().particles_;
  const int64_t h_max = o.horizon_;
  const double c = o.threshold_;

  // Start states: distinct replay transitions, their non-terminal next states.
  const int64_t n_pick = std::min(o.starts_, replay.size());
  const TransitionBatch picked = replay.gather(torch::randperm(replay.size(), gen, torch::kLong).narrow(0, 0, n_pick));
  const torch::Tensor keep = picked.terminated.logical_not();
  const torch::Tensor starts = picked.next_states.index({keep}).contiguous();  // [B, D]
  const int64_t b = starts.size(0), d = starts.size(1);
  if (b < 3) {
    throw std::invalid_argument("calibrate: the replay gave " + std::to_string(b) +
                                " non-terminal start states; expected at least 3 (a fuller replay)");
  }

  std::unique_ptr<VarianceNormalizer> norm_owned = make_calibration_normalizer(o);
  norm_owned->on_env_step(1, replay, models.value_samples, k, gen);
  RolloutOptions ro = RolloutOptions().particles(k).resample(o.resample_).record_errors(true);
  ro.strategy("fixed" + std::to_string(h_max));
  Rollout rollout(ro, make_rule(ro.strategy_, RuleContext{k, h_max}), std::move(norm_owned));
  const VarianceNormalizer& norm = rollout.normalizer();

  std::vector<StepRecord> record;
  const RolloutObserver observer = [&](const RolloutStepView& v) {
    record.push_back({v.rows, v.actions, v.mean, v.var, v.value_var, v.terminal});
  };
  rollout.run(starts, torch::Tensor(), models, gen, observer);

  // The true replay of every row's action sequence, one env per row.
  std::vector<std::unique_ptr<Env>> envs;
  std::vector<Eigen::VectorXd> start_env_states;
  for (int64_t i = 0; i < b; ++i) {
    envs.push_back(make_env());
    start_env_states.push_back(envs.back()->state_from_observation(row_vector(starts, i)));
    envs.back()->reset_to_state(start_env_states.back());
  }
  std::vector<char> env_alive(static_cast<size_t>(b), 1);
  CalibrationResult res;
  res.normalizer = o.normalizer_;
  res.particles = k;
  res.threshold = c;
  res.rows.assign(static_cast<size_t>(b), CalibrationRow{});
  std::vector<char> rule_fired(static_cast<size_t>(b), 0), oracle_fired(static_cast<size_t>(b), 0);
  std::vector<double> model_pred, model_obs;  // reliability points (row, step, dimension)

  for (size_t t = 0; t < record.size(); ++t) {
    const StepRecord& s = record[t];
    const torch::Tensor rows = s.rows.contiguous();
    const int64_t* rp = rows.data_ptr<int64_t>();
    const torch::Tensor term = s.terminal.contiguous();
    const bool* tp = term.data_ptr<bool>();
    std::vector<int64_t> sel;        // positions in this step's active rows that are evaluated
    std::vector<Eigen::VectorXf> truth;
    for (int64_t i = 0; i < rows.size(0); ++i) {
      const auto row = static_cast<size_t>(rp[i]);
      if (!env_alive[row]) continue;
      const StepResult r = step_through_limit(*envs[row], to_action(s.actions, i));
      if (r.terminated) env_alive[row] = 0;
      sel.push_back(i);
      truth.push_back(r.observation);
    }
    if (sel.empty()) break;
    const auto n = static_cast<int64_t>(sel.size());
    const torch::Tensor idx = torch::tensor(sel, torch::kLong);
    torch::Tensor x = torch::empty({n, d});
    for (int64_t i = 0; i < n; ++i) {
      x[i] = torch::from_blob(truth[static_cast<size_t>(i)].data(), {d}, torch::kFloat32);
    }
    const torch::Tensor mu = s.mean.index_select(0, idx), var = s.var.index_select(0, idx);
    const torch::Tensor sq = (mu - x).square();
    const torch::Tensor sq_n = norm.model(sq), var_n = norm.model(var);
    const std::vector<double> e = to_vector(sq_n.amax(1)), u = to_vector(var_n.amax(1));
    const std::vector<double> w = to_vector(norm.value(s.value_var.index_select(0, idx)));
    const std::vector<double> z2 = to_vector((sq / var.clamp_min(kVarFloor)).mean(1));
    const std::vector<double> pred_d = to_vector(var_n), obs_d = to_vector(sq_n);
    model_pred.insert(model_pred.end(), pred_d.begin(), pred_d.end());
    model_obs.insert(model_obs.end(), obs_d.begin(), obs_d.end());

    CalibrationStep st;
    st.step = static_cast<int64_t>(t) + 1;
    st.rows = n;
    st.true_error_mean = mean_of(e);
    st.true_error_median = median_of(e);
    st.model_var_mean = mean_of(u);
    st.model_var_median = median_of(u);
    st.value_var_mean = mean_of(w);
    st.spearman = spearman_interval(u, e, o.bootstrap_, gen);
    std::vector<double> ratio(e.size());
    for (size_t i = 0; i < e.size(); ++i) ratio[i] = e[i] / std::max(u[i], kVarFloor);
    st.ratio_median = median_of(ratio);
    st.z2_mean = mean_of(z2);
    for (int64_t i = 0; i < n; ++i) {
      const auto row = static_cast<size_t>(rp[sel[static_cast<size_t>(i)]]);
      const auto j = static_cast<size_t>(i);
      CalibrationRow& cr = res.rows[row];
      res.pairs.push_back({static_cast<int64_t>(row), st.step, e[j], u[j], w[j]});
      // The step is evaluated; a test firing here stops before keeping it (horizon t).
      if (!rule_fired[row] && u[j] > c * w[j]) {
        rule_fired[row] = 1;
        cr.rule_horizon = static_cast<int64_t>(t);
        ++st.stops;
        if (e[j] > c * w[j]) ++st.stops_justified;
      }
      if (!oracle_fired[row] && e[j] > c * w[j]) {
        oracle_fired[row] = 1;
        cr.oracle_horizon = static_cast<int64_t>(t);
        ++st.oracle_stops;
      }
      cr.evaluated = st.step;
      // A predicted terminal state ends the model's rollout after this step.
      if (tp[sel[j]]) env_alive[row] = 0;
    }
    res.steps.push_back(st);
  }
  for (size_t row = 0; row < res.rows.size(); ++row) {
    CalibrationRow& cr = res.rows[row];
    if (!rule_fired[row]) cr.rule_horizon = cr.evaluated;
    if (!oracle_fired[row]) cr.oracle_horizon = cr.evaluated;
  }
  res.model_bins = reliability_bins(model_pred, model_obs, o.bins_);

  // V at the start states against the greedy policy's true discounted return from them.
  const MeanVar v = mean_var_over_samples(models.value_samples(starts, k));
  const std::vector<double> v_mean = to_vector(v.mean), v_var = to_vector(v.var), v_var_n = to_vector(norm.value(v.var));
  std::vector<double> ret(static_cast<size_t>(b), 0.0), discount(static_cast<size_t>(b), 1.0);
  std::vector<char> alive(static_cast<size_t>(b), 1);
  std::vector<Eigen::VectorXf> obs(static_cast<size_t>(b));
  for (int64_t i = 0; i < b; ++i) obs[static_cast<size_t>(i)] = envs[static_cast<size_t>(i)]->reset_to_state(start_env_states[static_cast<size_t>(i)]);
  for (int64_t step = 0; step < o.return_steps_; ++step) {
    std::vector<int64_t> live;
    for (int64_t i = 0; i < b; ++i) {
      if (alive[static_cast<size_t>(i)]) live.push_back(i);
    }
    if (live.empty()) break;
    torch::Tensor batch = torch::empty({static_cast<int64_t>(live.size()), d});
    for (size_t j = 0; j < live.size(); ++j) {
      batch[static_cast<int64_t>(j)] = torch::from_blob(obs[static_cast<size_t>(live[j])].data(), {d}, torch::kFloat32);
    }
    const torch::Tensor actions = models.policy(batch);
    for (size_t j = 0; j < live.size(); ++j) {
      const auto i = static_cast<size_t>(live[j]);
      const StepResult r = step_through_limit(*envs[i], to_action(actions, static_cast<int64_t>(j)));
      ret[i] += discount[i] * r.reward;
      discount[i] *= agent.gamma;
      obs[i] = r.observation;
      CalibrationRow& cr = res.rows[i];
      ++cr.return_steps;
      if (r.terminated) {
        alive[i] = 0;
        cr.return_terminated = true;
      }
    }
  }
  std::vector<double> v_err(static_cast<size_t>(b)), v_ratio(static_cast<size_t>(b));
  const std::vector<double> start_values = to_vector(starts);
  for (size_t i = 0; i < static_cast<size_t>(b); ++i) {
    CalibrationRow& cr = res.rows[i];
    cr.start.assign(start_values.begin() + static_cast<std::ptrdiff_t>(i) * d,
                    start_values.begin() + static_cast<std::ptrdiff_t>(i + 1) * d);
    cr.value_mean = v_mean[i];
    cr.value_var = v_var[i];
    cr.value_var_normalized = v_var_n[i];
    cr.true_return = ret[i];
    v_err[i] = (v_mean[i] - ret[i]) * (v_mean[i] - ret[i]);
    v_ratio[i] = v_err[i] / std::max(v_var[i], kVarFloor);
  }
  res.value_bins = reliability_bins(v_var, v_err, o.bins_);
  res.value_spearman = spearman_interval(v_var, v_err, o.bootstrap_, gen);
  res.value_ratio_median = median_of(v_ratio);
  return res;
}

namespace {

std::string prefix(const std::string& keys) { return keys.empty() ? std::string() : keys + ","; }

std::ostringstream csv_stream() {
  std::ostringstream os;
  os << std::setprecision(9);
  return os;
}

}  // namespace

std::string calibration_steps_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values) {
  std::ostringstream os = csv_stream();
  os << prefix(key_header)
     << "step,rows,true_error_mean,true_error_median,model_var_mean,model_var_median,value_var_mean,spearman,"
        "spearman_low,spearman_high,ratio_median,z2_mean,stops,stops_justified,oracle_stops\n";
  for (const CalibrationStep& s : r.steps) {
    os << prefix(key_values) << s.step << "," << s.rows << "," << s.true_error_mean << "," << s.true_error_median << ","
       << s.model_var_mean << "," << s.model_var_median << "," << s.value_var_mean << "," << s.spearman.rho << ","
       << s.spearman.low << "," << s.spearman.high << "," << s.ratio_median << "," << s.z2_mean << "," << s.stops << ","
       << s.stops_justified << "," << s.oracle_stops << "\n";
  }
  return os.str();
}

std::string calibration_rows_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values) {
  std::ostringstream os = csv_stream();
  os << prefix(key_header)
     << "row,evaluated,rule_horizon,oracle_horizon,value_mean,value_var,value_var_normalized,true_return,return_steps,"
        "return_terminated\n";
  for (size_t i = 0; i < r.rows.size(); ++i) {
    const CalibrationRow& c = r.rows[i];
    os << prefix(key_values) << i << "," << c.evaluated << "," << c.rule_horizon << "," << c.oracle_horizon << ","
       << c.value_mean << "," << c.value_var << "," << c.value_var_normalized << "," << c.true_return << ","
       << c.return_steps << "," << (c.return_terminated ? 1 : 0) << "\n";
  }
  return os.str();
}

std::string calibration_pairs_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values) {
  std::ostringstream os = csv_stream();
  os << prefix(key_header) << "row,step,true_error,model_var,value_var\n";
  for (const CalibrationPair& p : r.pairs) {
    os << prefix(key_values) << p.row << "," << p.step << "," << p.true_error << "," << p.model_var << "," << p.value_var
       << "\n";
  }
  return os.str();
}

std::string calibration_bins_csv(const CalibrationResult& r, const std::string& key_header, const std::string& key_values) {
  std::ostringstream os = csv_stream();
  os << prefix(key_header) << "kind,bin,predicted,observed,count\n";
  const auto write = [&](const char* kind, const std::vector<ReliabilityBin>& bins) {
    for (size_t i = 0; i < bins.size(); ++i) {
      os << prefix(key_values) << kind << "," << i << "," << bins[i].predicted << "," << bins[i].observed << ","
         << bins[i].count << "\n";
    }
  };
  write("model", r.model_bins);
  write("value", r.value_bins);
  return os.str();
}

std::string calibration_summary_csv(const CalibrationResult& r, const std::string& key_header,
                                    const std::string& key_values) {
  std::ostringstream os = csv_stream();
  os << prefix(key_header)
     << "rows,normalizer,particles,threshold,rule_horizon_mean,oracle_horizon_mean,stops,stops_justified,"
        "value_spearman,value_spearman_low,value_spearman_high,value_ratio_median\n";
  double rule = 0, oracle = 0;
  for (const CalibrationRow& c : r.rows) rule += static_cast<double>(c.rule_horizon), oracle += static_cast<double>(c.oracle_horizon);
  int64_t stops = 0, justified = 0;
  for (const CalibrationStep& s : r.steps) stops += s.stops, justified += s.stops_justified;
  const auto n = static_cast<double>(r.rows.size());
  os << prefix(key_values) << r.rows.size() << "," << r.normalizer << "," << r.particles << "," << r.threshold << ","
     << (n > 0 ? rule / n : kNaN) << "," << (n > 0 ? oracle / n : kNaN) << "," << stops << "," << justified << ","
     << r.value_spearman.rho << "," << r.value_spearman.low << "," << r.value_spearman.high << ","
     << r.value_ratio_median << "\n";
  return os.str();
}

}  // namespace ar
