#include "framework/rollout.h"

#include "framework/horizon_rules.h"
#include "framework/replay.h"
#include "models/state.h"
#include "models/training.h"

#include <torch/torch.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace ar {
namespace {

constexpr double kVarianceFloor = 1e-8;

// Host loops for the rollout's per-step bookkeeping on tensors of a few hundred elements: each
// torch op there costs ~1-3 us of dispatch whatever its size, and a step had ~50 of them.

// Every element finite? Float32 in one loop; other dtypes through torch.
bool all_finite(const torch::Tensor& t) {
  if (t.scalar_type() != torch::kFloat32) return torch::isfinite(t).all().item<bool>();
  const torch::Tensor c = t.contiguous();
  const float* p = c.data_ptr<float>();
  bool ok = true;
  for (int64_t i = 0; i < c.numel(); ++i) ok &= std::isfinite(p[i]);
  return ok;
}

// Indices of the true entries of a bool vector [n].
std::vector<int64_t> true_indices(const torch::Tensor& mask) {
  const torch::Tensor c = mask.contiguous();
  const bool* p = c.data_ptr<bool>();
  std::vector<int64_t> idx;
  idx.reserve(static_cast<size_t>(c.numel()));
  for (int64_t i = 0; i < c.numel(); ++i) {
    if (p[i]) idx.push_back(i);
  }
  return idx;
}

torch::Tensor index_tensor(const std::vector<int64_t>& idx) {
  // from_blob wants a mutable pointer; the clone means the blob is only read.
  return torch::from_blob(const_cast<int64_t*>(idx.data()), {static_cast<int64_t>(idx.size())}, torch::kLong)
      .clone();
}

// Sizes of a contiguous tensor around `dim`: rows before it (outer), its length, and the bytes
// of one row after it.
struct RowLayout {
  int64_t outer = 1, length = 0, row_bytes = 0;
};
RowLayout row_layout(const torch::Tensor& x, int64_t dim) {
  RowLayout l;
  for (int64_t i = 0; i < dim; ++i) l.outer *= x.size(i);
  l.length = x.size(dim);
  l.row_bytes = static_cast<int64_t>(x.element_size());
  for (int64_t i = dim + 1; i < x.dim(); ++i) l.row_bytes *= x.size(i);
  return l;
}

// The row copies of select_rows and replace_rows. For every outer index o and j < rows.size(),
// copies one row of row_bytes from `from` to `to`: a gather reads row rows[j] and writes row j, a
// scatter reads row j and writes row rows[j]. from_length and to_length are the two tensors'
// lengths along the indexed dim.
enum class RowCopy { kGather, kScatter };
void copy_rows(const char* from, int64_t from_length, char* to, int64_t to_length, int64_t outer, int64_t row_bytes,
               const std::vector<int64_t>& rows, RowCopy direction) {
  const auto n = static_cast<int64_t>(rows.size());
  const bool gather = direction == RowCopy::kGather;
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t j = 0; j < n; ++j) {
      const int64_t r = rows[static_cast<size_t>(j)];
      std::memcpy(to + (o * to_length + (gather ? j : r)) * row_bytes,
                  from + (o * from_length + (gather ? r : j)) * row_bytes, static_cast<size_t>(row_bytes));
    }
  }
}

// x.index_select(dim, rows), the same bytes by memcpy for a contiguous x (the rollout's gathers
// are a few hundred bytes, where the op's dispatch is the whole cost). rows must be in range.
torch::Tensor select_rows(const torch::Tensor& x, int64_t dim, const std::vector<int64_t>& rows) {
  if (!x.is_contiguous()) return x.index_select(dim, index_tensor(rows));
  const RowLayout l = row_layout(x, dim);
  std::vector<int64_t> sizes = x.sizes().vec();
  const auto n = static_cast<int64_t>(rows.size());
  sizes[static_cast<size_t>(dim)] = n;
  torch::Tensor out = torch::empty(sizes, x.options());
  copy_rows(static_cast<const char*>(x.data_ptr()), l.length, static_cast<char*>(out.data_ptr()), n, l.outer,
            l.row_bytes, rows, RowCopy::kGather);
  return out;
}

// x.index_copy(dim, rows, src) (a new tensor: x with its rows `rows` along dim replaced by src's),
// by memcpy when both are contiguous and of one dtype.
torch::Tensor replace_rows(const torch::Tensor& x, int64_t dim, const std::vector<int64_t>& rows,
                           const torch::Tensor& src) {
  if (!x.is_contiguous() || !src.is_contiguous() || x.scalar_type() != src.scalar_type() || x.dim() != src.dim()) {
    return x.index_copy(dim, index_tensor(rows), src);
  }
  const RowLayout l = row_layout(x, dim);
  torch::Tensor out = x.clone();
  copy_rows(static_cast<const char*>(src.data_ptr()), static_cast<int64_t>(rows.size()),
            static_cast<char*>(out.data_ptr()), l.length, l.outer, l.row_bytes, rows, RowCopy::kScatter);
  return out;
}

// torch::cat(parts) along dim 0, by memcpy when every part is contiguous with one dtype and the
// first part's trailing sizes. Always a new tensor, as cat's.
torch::Tensor concat_rows(const std::vector<torch::Tensor>& parts) {
  const torch::Tensor& first = parts.front();
  int64_t rows = 0;
  for (const auto& p : parts) {
    if (!p.is_contiguous() || p.scalar_type() != first.scalar_type() || p.dim() != first.dim() ||
        p.dim() == 0 || p.sizes().slice(1) != first.sizes().slice(1)) {
      return torch::cat(parts);
    }
    rows += p.size(0);
  }
  std::vector<int64_t> sizes = first.sizes().vec();
  sizes[0] = rows;
  torch::Tensor out = torch::empty(sizes, first.options());
  auto* dst = static_cast<char*>(out.data_ptr());
  for (const auto& p : parts) {
    const auto bytes = static_cast<size_t>(p.numel()) * p.element_size();
    if (bytes > 0) std::memcpy(dst, p.data_ptr(), bytes);
    dst += bytes;
  }
  return out;
}

// mu + sqrt(var) * noise for K particles: mu, var [n, D], noise [K, n, D] -> [K, n, D].
torch::Tensor resample(const torch::Tensor& mu, const torch::Tensor& var, const torch::Tensor& noise) {
  if (mu.scalar_type() != torch::kFloat32 || var.scalar_type() != torch::kFloat32 ||
      noise.scalar_type() != torch::kFloat32) {
    return mu.unsqueeze(0) + var.sqrt().unsqueeze(0) * noise;
  }
  const torch::Tensor m = mu.contiguous(), v = var.contiguous(), z = noise.contiguous();
  const int64_t k = z.size(0), nd = m.numel();
  torch::Tensor out = torch::empty(z.sizes());
  const float* mp = m.data_ptr<float>();
  const float* vp = v.data_ptr<float>();
  const float* zp = z.data_ptr<float>();
  float* op = out.data_ptr<float>();
  std::vector<float> sd(static_cast<size_t>(nd));
  for (int64_t i = 0; i < nd; ++i) sd[i] = std::sqrt(vp[i]);
  for (int64_t s = 0; s < k; ++s) {
    for (int64_t i = 0; i < nd; ++i) op[s * nd + i] = mp[i] + sd[i] * zp[s * nd + i];
  }
  return out;
}

// One value sample per particle: particles [K, n, D] -> [K, n] (see RolloutModels).
torch::Tensor paired_values(const RolloutModels& m, const torch::Tensor& particles) {
  if (m.paired_value_samples) return m.paired_value_samples(particles);
  const int64_t k = particles.size(0);
  std::vector<torch::Tensor> rows;
  for (int64_t j = 0; j < k; ++j) rows.push_back(m.value_samples(particles[j], k)[j]);
  return torch::stack(rows);
}

// V's mean at each particle: particles [K, n, D] -> [K, n].
torch::Tensor particle_value_means(const RolloutModels& m, const torch::Tensor& particles) {
  const int64_t k = particles.size(0), n = particles.size(1), d = particles.size(2);
  const torch::Tensor flat = particles.reshape({k * n, d});
  const torch::Tensor v = m.value_mean ? m.value_mean(flat) : m.value_samples(flat, k).mean(0);
  return v.reshape({k, n});
}

template <typename T>
[[noreturn]] void fail(const char* owner, const char* field, const T& value, const char* expected) {
  std::ostringstream os;
  os << owner << ": " << field << " = " << value << " is invalid; expected " << expected;
  throw std::invalid_argument(os.str());
}

}  // namespace

void RolloutModels::validate() const {
  const char* missing = !policy          ? "policy"
                        : !encode_action ? "encode_action"
                        : !sample_particles ? "sample_particles"
                        : !reward        ? "reward"
                        : !value_samples ? "value_samples"
                        : !terminal      ? "terminal"
                                         : nullptr;
  if (missing != nullptr) {
    throw std::invalid_argument(std::string("RolloutModels: callback '") + missing + "' is not set");
  }
}

RolloutModels model_callbacks(const DynamicsModel& f, const RewardModel& r, int64_t discrete_actions) {
  return model_callbacks(dropout_particles(f), r, discrete_actions);
}

RolloutModels model_callbacks(std::function<ParticleStep(int64_t, at::Generator&)> sample_particles, const RewardModel& r,
                              int64_t discrete_actions) {
  RolloutModels m;
  if (discrete_actions > 0) {
    m.encode_action = [discrete_actions](const torch::Tensor& a) { return one_hot_actions(a, discrete_actions); };
  } else {
    m.encode_action = [](const torch::Tensor& a) { return a.to(torch::kFloat32); };
  }
  m.sample_particles = std::move(sample_particles);
  m.reward = [r](const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& s2) { return r->predict(s, a, s2); };
  return m;
}

// ---------------------------------------------------------------------------------------------

ReplayNormalization::ReplayNormalization(int64_t every, int64_t sample_size, bool row_noise)
    : every_(every), sample_size_(sample_size), row_noise_(row_noise) {
  if (every < 1) fail("ReplayNormalization", "every", every, ">= 1");
  if (sample_size < 2) fail("ReplayNormalization", "sample_size", sample_size, ">= 2");
}

torch::Tensor ReplayNormalization::model(const torch::Tensor& var) const {
  return state_var_.defined() ? var / state_var_ : var;
}

torch::Tensor ReplayNormalization::value(const torch::Tensor& var) const { return var / value_var_; }

void ReplayNormalization::set(const torch::Tensor& state_var, double value_var) {
  if (!torch::isfinite(state_var).all().item<bool>() || !std::isfinite(value_var)) {
    std::ostringstream os;
    os << "ReplayNormalization: non-finite divisors (state variance " << state_var.flatten().to(torch::kDouble).contiguous()
       << ", value variance " << value_var << "); expected finite variances";
    throw DivergenceError("normalizer divisors", os.str());
  }
  state_var_ = state_var.to(torch::kFloat32).clamp_min(kVarianceFloor);
  value_var_ = std::max(value_var, kVarianceFloor);
}

void ReplayNormalization::on_env_step(int64_t env_step, const ReplayBuffer& replay,
                                      const std::function<torch::Tensor(const torch::Tensor&, int64_t)>& value_samples,
                                      int64_t particles, at::Generator& gen) {
  if (replay.size() < 2) return;
  if (refreshes_ > 0 && env_step - last_refresh_step_ < every_) return;
  torch::NoGradGuard no_grad;
  // Paper, section 3.2: f's error over the variance of all replay states; V's error over the
  // variance of E[V(s)] on states sampled from replay.
  const torch::Tensor states = replay.sample_states(sample_size_, gen);
  torch::Tensor expected_v;
  if (!row_noise_) {
    expected_v = value_samples(states, particles).mean(0);
  } else {
    // One call per state: each gets its own K masks, as a per-element dropout pass would.
    expected_v = torch::empty({states.size(0)});
    for (int64_t i = 0; i < states.size(0); ++i) {
      expected_v[i] = value_samples(states.narrow(0, i, 1), particles).mean();
    }
  }
  set(replay.state_variance(), torch::var(expected_v, /*unbiased=*/false).item<double>());
  ++refreshes_;
  last_refresh_step_ = env_step;
}

torch::Tensor expanded_targets(const torch::Tensor& rewards, const torch::Tensor& terminal,
                               const ValueExpansion& e, double gamma) {
  const int64_t b = rewards.numel();
  const bool ok = e.defined() && rewards.dim() == 1 && terminal.dim() == 1 && terminal.numel() == b &&
                  terminal.scalar_type() == torch::kBool && e.depth.dim() == 1 && e.depth.numel() == b &&
                  e.depth.scalar_type() == torch::kLong && e.rewards.dim() == 2 && e.value_mean.dim() == 2 &&
                  e.rewards.size(1) == b && e.value_mean.size(1) == b && e.value_var.sizes() == e.value_mean.sizes() &&
                  e.rewards.size(0) + 1 == e.value_mean.size(0) &&
                  (b == 0 || (e.depth.min().item<int64_t>() >= 0 && e.depth.max().item<int64_t>() <= e.rewards.size(0)));
  if (!ok) {
    throw std::invalid_argument("expanded_targets: rewards, terminal and the expansion disagree in size or type; "
                                "expected rewards [B], terminal bool [B], depth int64 [B] with 0 <= depth <= T, and "
                                "an expansion of [T, B] rewards and [T + 1, B] value means and variances");
  }
  const torch::Tensor r = rewards.to(torch::kDouble).contiguous(), term = terminal.contiguous();
  const torch::Tensor mr = e.rewards.to(torch::kDouble).contiguous(), mm = e.value_mean.to(torch::kDouble).contiguous(),
                      mv = e.value_var.to(torch::kDouble).contiguous(), depth = e.depth.contiguous();
  const double* rp = r.data_ptr<double>();
  const bool* tp = term.data_ptr<bool>();
  const double *rew = mr.data_ptr<double>(), *mean = mm.data_ptr<double>(), *var = mv.data_ptr<double>();
  const int64_t* dp = depth.data_ptr<int64_t>();
  torch::Tensor out = torch::empty({b});
  float* op = out.data_ptr<float>();
  for (int64_t row = 0; row < b; ++row) {
    if (tp[row]) {
      op[row] = static_cast<float>(rp[row]);
      continue;
    }
    // Candidate i: r + gamma * (discounted model rewards of i steps + gamma^i * value at step i).
    double prefix = 0.0, discount = 1.0, num = 0.0, den = 0.0;
    for (int64_t i = 0; i <= dp[row]; ++i) {
      const double t_i = rp[row] + gamma * (prefix + discount * mean[i * b + row]);
      const double var_i = gamma * gamma * discount * discount * var[i * b + row];
      const double w = 1.0 / std::max(var_i, kVarianceFloor);
      num += w * t_i;
      den += w;
      if (i < dp[row]) {
        prefix += discount * rew[i * b + row];
        discount *= gamma;
      }
    }
    op[row] = static_cast<float>(num / den);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

void RolloutOptions::validate() const {
  // The upper bounds are those of the rule keys (cap, h): the per-step records are [H, B].
  if (max_horizon_ < 1 || max_horizon_ > 1000000) fail("RolloutOptions", "max_horizon", max_horizon_, "a value in [1, 1000000]");
  if (normalize_every_ < 1) fail("RolloutOptions", "normalize_every", normalize_every_, ">= 1");
  if (normalize_samples_ < 2 || normalize_samples_ > 10000000) {
    fail("RolloutOptions", "normalize_samples", normalize_samples_, "a value in [2, 10000000]");
  }
  if (!(normalize_decay_ > 0 && normalize_decay_ < 1)) fail("RolloutOptions", "normalize_decay", normalize_decay_, "a value in (0, 1)");
  if (novelty_reference_ < 0 || novelty_reference_ > 1000000) {
    fail("RolloutOptions", "novelty_reference", novelty_reference_, "a value in [0, 1000000] (0: off)");
  }
  if (particles_ < 2) fail("RolloutOptions", "particles", particles_, ">= 2 (a variance needs two particles)");
  canonical_strategy(strategy_, RuleContext{particles_, max_horizon_});
  canonical_termination(termination_);
  parse_sim_update(sim_update_);
}

SimUpdate parse_sim_update(const std::string& label) {
  const Label l = parse_label(label, "sim update");
  SimUpdate s;
  if (l.name == "full" || l.name == "weight") {
    Params(l, {}, "sim update");  // no keys
    s.mode = l.name == "full" ? SimUpdate::Mode::kFull : SimUpdate::Mode::kWeight;
  } else if (l.name == "min") {
    const Params p(l, {{"n", "", "the fewest picked transitions that still get an update"}}, "sim update");
    if (!p.given("n")) p.fail("n", "a count in [1, 1048576] (min:n=N)");
    s.mode = SimUpdate::Mode::kMin;
    s.min_count = p.integer("n", 1, int64_t{1} << 20);
  } else if (l.name == "scale") {
    const Params p(l, {{"x", "", "the constant weight of every simulated update's loss"}}, "sim update");
    if (!p.given("x")) p.fail("x", "a weight in (0, 1] (scale:x=F)");
    s.mode = SimUpdate::Mode::kScale;
    s.scale = p.real("x", 0.0, 1.0);
    if (!(s.scale > 0.0)) p.fail("x", "a weight in (0, 1] (scale:x=F)");
  } else {
    throw std::invalid_argument("sim update '" + label + "' is invalid; expected full, min:n=N, weight or scale:x=F");
  }
  if (s.mode == SimUpdate::Mode::kScale) {
    s.label = Params(l, {{"x", "", ""}}, "sim update").canonical();
  } else {
    s.label = s.mode == SimUpdate::Mode::kMin ? "min:n=" + std::to_string(s.min_count) : l.name;
  }
  return s;
}

double SimUpdate::weight(int64_t picked, int64_t n_rollout) const {
  if (mode == Mode::kWeight) return static_cast<double>(picked) / static_cast<double>(n_rollout);
  return mode == Mode::kScale ? scale : 1.0;
}

std::string canonical_termination(const std::string& mode) {
  if (mode == "known" || mode == "learned" || mode == "none") return mode;
  throw std::invalid_argument("rollout termination '" + mode + "' is invalid; expected known, learned or none");
}

std::string RolloutOptions::label() const { return canonical_strategy(strategy_, RuleContext{particles_, max_horizon_}); }

RolloutOptions rollout_options_from_label(const std::string& label) {
  RolloutOptions o = RolloutOptions().strategy(label);
  o.validate();
  return o;
}

// ---------------------------------------------------------------------------------------------

namespace {
// Handed to rules that declare they do not read the normalizer: reading it anyway would see
// divisors that are never refreshed, so it is an error instead of silently raw variances.
class UnrefreshedNormalizer final : public VarianceNormalizer {
 public:
  explicit UnrefreshedNormalizer(std::string rule) : rule_(std::move(rule)) {}
  std::string name() const override { return "unrefreshed"; }
  torch::Tensor model(const torch::Tensor&) const override { complain(); }
  torch::Tensor value(const torch::Tensor&) const override { complain(); }

 private:
  [[noreturn]] void complain() const {
    throw std::logic_error("horizon rule '" + rule_ + "' read the normalizer but its uses_normalizer() is false; "
                           "override uses_normalizer() to return true");
  }
  std::string rule_;
};
}  // namespace

Rollout::Rollout(RolloutOptions options) : options_((options.validate(), std::move(options))) {
  const RuleContext context{options_.particles_, options_.max_horizon_};
  rule_ = make_rule(options_.strategy_, context);
  norm_ = make_normalizer(options_.strategy_, options_);
  unrefreshed_ = std::make_unique<UnrefreshedNormalizer>(rule_->name());
  label_ = options_.label();
  sim_update_ = parse_sim_update(options_.sim_update_);
}

Rollout::Rollout(RolloutOptions options, std::unique_ptr<HorizonRule> rule, std::unique_ptr<VarianceNormalizer> norm)
    : options_(std::move(options)), rule_(std::move(rule)), norm_(std::move(norm)) {
  if (!rule_ || !norm_) throw std::invalid_argument("Rollout: the horizon rule and the normalizer must be set");
  if (options_.particles_ < 2) fail("RolloutOptions", "particles", options_.particles_, ">= 2 (a variance needs two particles)");
  unrefreshed_ = std::make_unique<UnrefreshedNormalizer>(rule_->name());
  label_ = rule_->name();
  sim_update_ = parse_sim_update(options_.sim_update_);
}

void ReplayNormalization::serialize(StateArchive& archive) {
  archive.replace("state_var", state_var_);
  archive.value("value_var", value_var_);
  archive.value("refreshes", refreshes_);
  archive.value("last_refresh_step", last_refresh_step_);
}

void Rollout::serialize(StateArchive& archive) {
  archive.expect("label", label_);
  archive.object("rule", *rule_);
  archive.object("normalizer", *norm_);
}

void Rollout::on_env_step(int64_t env_step, const ReplayBuffer& replay, const RolloutModels& models,
                          at::Generator& gen) {
  rule_->on_env_step(env_step);
  // Only a rollout that reads the normalizer (or records normalized errors) refreshes it, so
  // rules that do not spend no V samples and no generator draws on it.
  if (rule_->max_horizon() == 0 || !(rule_reads_normalizer() || options_.record_errors_)) return;
  norm_->on_env_step(env_step, replay, models.value_samples, options_.particles_, gen);
}

RolloutResult Rollout::run(const torch::Tensor& start_states, const torch::Tensor& active, const RolloutModels& models,
                           at::Generator& gen, const RolloutObserver& observer) {
  torch::NoGradGuard no_grad;
  models.validate();
  if (start_states.dim() != 2 || start_states.scalar_type() != torch::kFloat32 ||
      (active.defined() && (active.dim() != 1 || active.size(0) != start_states.size(0) ||
                            active.scalar_type() != torch::kBool))) {
    std::ostringstream os;
    os << "Rollout::run: start_states " << start_states.sizes() << " " << start_states.dtype() << " and active "
       << (active.defined() ? active.sizes() : torch::IntArrayRef{}) << " are invalid; expected float32 [B, D] and "
       << "bool [B] (or undefined)";
    throw std::invalid_argument(os.str());
  }
  const int64_t b = start_states.size(0), d = start_states.size(1), k = options_.particles_;
  const int64_t max_h = rule_->max_horizon();
  const bool need_value = rule_->needs_value_variance() || options_.record_errors_;
  const bool expand = rule_->expands_targets();
  // The value-space normalizer replaces f's variance by V's spread over the particles, for
  // whoever reads normalized variances this step.
  const bool value_units = norm_->model_in_value_units() && (rule_reads_normalizer() || need_value);
  const VarianceNormalizer& rule_norm = rule_normalizer();
  const double nan = std::numeric_limits<double>::quiet_NaN();

  RolloutResult res;
  res.horizon = torch::zeros({b}, torch::kLong);
  torch::Tensor model_err = torch::full({max_h, b}, nan);
  torch::Tensor value_err = torch::full({max_h, b}, nan);
  std::vector<torch::Tensor> s_parts, a_parts, r_parts, s2_parts, term_parts, idx_parts, step_parts;
  torch::Tensor action_template;
  int64_t steps_run = 0;
  torch::Tensor x_reward, x_mean, x_var;  // the expansion's [T, B], [T + 1, B], [T + 1, B]
  if (expand) {
    x_reward = torch::zeros({max_h, b});
    x_mean = torch::full({max_h + 1, b}, nan);
    x_var = torch::full({max_h + 1, b}, nan);
    res.expansion.depth = torch::zeros({b}, torch::kLong);
  }
  // Mean and variance over the particles of (1 - terminal) * paired value, into row `at` of the
  // expansion for the rows `idx`. particles [K, n, D].
  const auto record_expansion = [&](int64_t at, const torch::Tensor& p, const torch::Tensor& idx) {
    const int64_t kk = p.size(0), n = p.size(1);
    const torch::Tensor alive_p = models.terminal(p.reshape({kk * n, d})).logical_not().to(torch::kFloat32).reshape({kk, n});
    const MeanVar mv = mean_var_over_samples(paired_values(models, p) * alive_p);
    if (!all_finite(mv.mean) || !all_finite(mv.var)) {
      throw DivergenceError("paired value samples", "Rollout::run: the paired value samples are non-finite at expansion step " +
                               std::to_string(at) + "; expected finite values");
    }
    x_mean[at].index_copy_(0, idx, mv.mean.to(torch::kFloat32));
    x_var[at].index_copy_(0, idx, mv.var.to(torch::kFloat32));
  };

  if (max_h > 0 && b > 0) {
    const ParticleStep step_particles = models.sample_particles(k, gen);
    rule_->begin_rollout(b, gen);
    torch::Tensor particles = start_states.unsqueeze(0).expand({k, b, d}).clone();  // [K, B, D]
    torch::Tensor mean = start_states.clone();                                       // [B, D]
    torch::Tensor alive = active.defined() ? active.clone() : torch::ones({b}, torch::kBool);
    if (expand) {
      std::vector<int64_t> rows0 = true_indices(alive);
      if (!rows0.empty()) {
        const torch::Tensor idx0 = index_tensor(rows0);
        record_expansion(0, particles.index_select(1, idx0), idx0);
      }
    }
    for (int64_t t = 0; t < max_h; ++t) {
      std::vector<int64_t> alive_rows = true_indices(alive);  // rows still rolling out
      const auto n = static_cast<int64_t>(alive_rows.size());
      if (n == 0) break;
      steps_run = t + 1;
      // All B rows alive (the common case once few sampled transitions are terminal): no gathers
      // or scatters. `mean` and the kept tensors may alias; nothing below updates them in place.
      const bool full = n == b;
      const torch::Tensor idx = full ? torch::arange(b, torch::kLong) : index_tensor(alive_rows);  // [n]
      const torch::Tensor s_t = full ? mean : select_rows(mean, 0, alive_rows);
      const torch::Tensor p_t = full ? particles : select_rows(particles, 1, alive_rows);
      const torch::Tensor a_t = models.policy(s_t);
      const torch::Tensor a_enc = models.encode_action(a_t);
      const torch::Tensor out = step_particles(p_t, a_enc, gen);  // [K, n, D]
      const MeanVar mv = mean_var_over_samples(out);
      const torch::Tensor &var = mv.var, &mu = mv.mean;
      // A NaN would make every stop test false and run silently to the cap: fail loudly.
      if (!all_finite(var)) {
        throw DivergenceError("dynamics particles", "Rollout::run: the dynamics produced non-finite particles at step " +
                                 std::to_string(t) + "; expected finite states");
      }

      RolloutStepStats stats{t, var, torch::Tensor(), &alive_rows};
      if (value_units) {
        stats.model_var = mean_var_over_samples(particle_value_means(models, out)).var.unsqueeze(1);
        if (!all_finite(stats.model_var)) {
          throw DivergenceError("value means", "Rollout::run: V's mean at the particles is non-finite at step " + std::to_string(t) +
                                   "; expected finite values");
        }
      }
      if (need_value) {
        stats.value_var = mean_var_over_samples(models.value_samples(mu, k)).var;
        if (!all_finite(stats.value_var)) {
          throw DivergenceError("value samples", "Rollout::run: the value samples are non-finite at step " + std::to_string(t) +
                                   "; expected finite values");
        }
        model_err[t].index_copy_(0, idx, norm_->model(stats.model_var).amax(1).to(torch::kFloat32));
        value_err[t].index_copy_(0, idx, norm_->value(stats.value_var).to(torch::kFloat32));
      }
      const torch::Tensor stop = rule_->should_stop(stats, rule_norm, gen).contiguous();
      const torch::Tensor stored = rule_->keep_transitions(stats, rule_norm);
      const torch::Tensor penalty = rule_->reward_penalty(stats, rule_norm);
      torch::Tensor r_t = models.reward(s_t, a_enc, mu);
      if (penalty.defined()) r_t = r_t - penalty;
      const torch::Tensor term = models.terminal(mu).contiguous();
      if (stop.scalar_type() != torch::kBool || stop.numel() != n || term.scalar_type() != torch::kBool ||
          term.numel() != n || (stored.defined() && (stored.scalar_type() != torch::kBool || stored.numel() != n)) ||
          (penalty.defined() && penalty.numel() != n)) {
        std::ostringstream os;
        os << "Rollout::run: the stop test gave " << stop.sizes() << " " << stop.dtype() << ", the termination "
           << "function " << term.sizes() << " " << term.dtype() << ", keep_transitions "
           << (stored.defined() ? stored.sizes() : torch::IntArrayRef{}) << ", reward_penalty "
           << (penalty.defined() ? penalty.sizes() : torch::IntArrayRef{}) << " at step " << t << "; expected bool ["
           << n << "] (penalty float [" << n << "], the last two may be undefined)";
        throw std::logic_error(os.str());
      }
      const torch::Tensor stored_c = stored.defined() ? stored.contiguous() : stored;
      if (observer) observer(RolloutStepView{t, idx, s_t, a_t, out, mu, mv.var, stats.value_var, stop, term});
      if (expand) {
        x_reward[t].index_copy_(0, idx, r_t.to(torch::kFloat32));
        record_expansion(t + 1, out, idx);
        res.expansion.depth.index_add_(0, idx, torch::ones({n}, torch::kLong));
      }
      // keep: the transition is kept (Algorithm 2, lines 15-19: the one whose stop test fires is
      // not; a rule's keep_transitions may drop more); next_alive: not stopped and not terminal.
      torch::Tensor keep = torch::empty({n}, torch::kBool), next_alive = torch::empty({n}, torch::kBool);
      std::vector<int64_t> kept_rows;
      {
        const bool* sp = stop.data_ptr<bool>();
        const bool* tp = term.data_ptr<bool>();
        const bool* xp = stored_c.defined() ? stored_c.data_ptr<bool>() : nullptr;
        bool* kp = keep.data_ptr<bool>();
        bool* ap = next_alive.data_ptr<bool>();
        int64_t* hp = res.horizon.data_ptr<int64_t>();
        for (int64_t i = 0; i < n; ++i) {
          kp[i] = !sp[i] && (xp == nullptr || xp[i]);
          ap[i] = !sp[i] && !tp[i];
          if (kp[i]) {
            kept_rows.push_back(i);
            ++hp[alive_rows[static_cast<size_t>(i)]];
          }
        }
      }
      const auto n_kept = static_cast<int64_t>(kept_rows.size());
      if (n_kept == n) {
        s_parts.push_back(s_t);
        a_parts.push_back(a_t);
        r_parts.push_back(r_t);
        s2_parts.push_back(mu);
        term_parts.push_back(term);
        idx_parts.push_back(idx);
        step_parts.push_back(torch::full({n}, t, torch::kLong));
      } else if (n_kept > 0) {
        s_parts.push_back(select_rows(s_t, 0, kept_rows));
        a_parts.push_back(select_rows(a_t, 0, kept_rows));
        r_parts.push_back(select_rows(r_t, 0, kept_rows));
        s2_parts.push_back(select_rows(mu, 0, kept_rows));
        term_parts.push_back(select_rows(term, 0, kept_rows));
        idx_parts.push_back(select_rows(idx, 0, kept_rows));
        step_parts.push_back(torch::full({n_kept}, t, torch::kLong));
      }
      if (!action_template.defined()) action_template = a_t.narrow(0, 0, 0);
      // Noise for all B rows, then the active ones: row b's draws do not depend on the others.
      const torch::Tensor noise = options_.resample_ ? torch::randn({k, b, d}, gen) : torch::Tensor();
      if (full) {
        particles = options_.resample_ ? resample(mu, var, noise) : out;
        mean = mu;
        alive = next_alive;
      } else {
        particles = replace_rows(particles, 1, alive_rows,
                                 options_.resample_ ? resample(mu, var, select_rows(noise, 1, alive_rows)) : out);
        mean = replace_rows(mean, 0, alive_rows, mu);
        alive = replace_rows(alive, 0, alive_rows, next_alive);
      }
    }
  }

  res.model_error = model_err.narrow(0, 0, steps_run);
  res.value_error = value_err.narrow(0, 0, steps_run);
  if (expand) {
    res.expansion.rewards = x_reward.narrow(0, 0, steps_run);
    res.expansion.value_mean = x_mean.narrow(0, 0, steps_run + 1);
    res.expansion.value_var = x_var.narrow(0, 0, steps_run + 1);
  }
  if (s_parts.empty()) {
    res.states = torch::zeros({0, d});
    res.actions = action_template.defined() ? action_template : torch::zeros({0}, torch::kLong);
    res.rewards = torch::zeros({0});
    res.next_states = torch::zeros({0, d});
    res.terminal = torch::zeros({0}, torch::kBool);
    res.start_index = torch::zeros({0}, torch::kLong);
    res.step = torch::zeros({0}, torch::kLong);
  } else {
    res.states = concat_rows(s_parts);
    res.actions = concat_rows(a_parts);
    res.rewards = concat_rows(r_parts);
    res.next_states = concat_rows(s2_parts);
    res.terminal = concat_rows(term_parts);
    res.start_index = concat_rows(idx_parts);
    res.step = concat_rows(step_parts);
  }
  return res;
}

}  // namespace ar
