#include "framework/particles.h"

#include "models/state.h"

#include "framework/seeding.h"

#include <torch/torch.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ar {
namespace {

uint64_t splitmix64(uint64_t z) {
  z += 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

DynamicsModel make_f(const DynamicsContext& c, double dropout, at::Generator& gen) {
  return DynamicsModel(DynamicsModelOptions(c.state_dim, c.action_dim)
                           .hidden(c.hidden)
                           .hidden_layers(c.hidden_layers)
                           .dropout(dropout)
                           .lr(c.lr),
                       gen);
}

// Particle k -> member: K / E (rounded) particles per member, in an order shuffled with `gen`,
// so every member carries particles whatever K is and the assignment is random.
std::vector<int64_t> assign_members(int64_t particles, int64_t members, at::Generator& gen) {
  std::vector<int64_t> a(static_cast<size_t>(particles));
  for (int64_t k = 0; k < particles; ++k) a[static_cast<size_t>(k)] = k % members;
  for (int64_t k = particles - 1; k > 0; --k) std::swap(a[static_cast<size_t>(k)], a[static_cast<size_t>(uniform_int(gen, k + 1))]);
  return a;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

DropoutDynamics::DropoutDynamics(const DynamicsContext& c, at::Generator& init_gen)
    : f_(make_f(c, c.dropout, init_gen)), opt_(make_adam(*f_, c.lr, "f")) {}

torch::Tensor DropoutDynamics::predict(const torch::Tensor& s, const torch::Tensor& a) const { return f_->predict(s, a); }

MeanVar DropoutDynamics::predict_mc(const torch::Tensor& s, const torch::Tensor& a, int64_t k, at::Generator& gen) const {
  return f_->predict_mc(s, a, k, gen);
}

ParticleStep DropoutDynamics::sample_particles(int64_t k, at::Generator& gen) const {
  return masked_step(f_, f_->sample_masks(k, gen));
}

void DropoutDynamics::fit_normalization(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& s2) {
  f_->fit_normalization(s, a, s2);
}

void DropoutDynamics::train(const TransitionBatch& b, const torch::Tensor& a, const ReplayBuffer&, const ActionEncoder&,
                            at::Generator& gen) {
  optimize(*opt_, [&] { return f_->loss_backward(b.states, a, b.next_states, gen); });
}

ParticleStep masked_step(const DynamicsModel& f, DropoutMasks masks) {
  return [f, masks = std::move(masks)](const torch::Tensor& p, const torch::Tensor& a, at::Generator&) {
    return f->predict_masked(p, a, masks);
  };
}

std::function<ParticleStep(int64_t, at::Generator&)> dropout_particles(const DynamicsModel& f) {
  return [f](int64_t k, at::Generator& gen) { return masked_step(f, f->sample_masks(k, gen)); };
}

std::function<ParticleStep(int64_t, at::Generator&)> fixed_mask_particles(const DynamicsModel& f, DropoutMasks masks) {
  return [f, masks](int64_t, at::Generator&) { return masked_step(f, masks); };
}

// ---------------------------------------------------------------------------------------------

EnsembleDynamics::EnsembleDynamics(const DynamicsContext& c, int64_t members, bool ts1, bool bootstrap,
                                   at::Generator& init_gen)
    : ts1_(ts1), bootstrap_(bootstrap) {
  if (members < 2) throw std::invalid_argument("EnsembleDynamics: members = " + std::to_string(members) + " is invalid; expected >= 2");
  for (int64_t j = 0; j < members; ++j) {
    members_.push_back(make_f(c, c.dropout, init_gen));
    opts_.push_back(make_adam(*members_.back(), c.lr, "f " + std::to_string(opts_.size())));
  }
  seed_ = static_cast<uint64_t>(uniform_int(init_gen, int64_t{1} << 62));
}

std::string EnsembleDynamics::label() const {
  std::string l = "ensemble:e=" + std::to_string(size());
  if (ts1_) l += ":ts=1";
  if (!bootstrap_) l += ":boot=0";
  return l;
}

torch::Tensor EnsembleDynamics::predict(const torch::Tensor& s, const torch::Tensor& a) const {
  torch::Tensor sum = members_[0]->predict(s, a);
  for (size_t j = 1; j < members_.size(); ++j) sum = sum + members_[j]->predict(s, a);
  return sum / static_cast<double>(members_.size());
}

MeanVar EnsembleDynamics::predict_mc(const torch::Tensor& s, const torch::Tensor& a, int64_t k, at::Generator&) const {
  std::vector<torch::Tensor> per_member;
  per_member.reserve(members_.size());
  for (const DynamicsModel& m : members_) per_member.push_back(m->predict(s, a));
  std::vector<torch::Tensor> samples;
  samples.reserve(static_cast<size_t>(k));
  for (int64_t i = 0; i < k; ++i) samples.push_back(per_member[static_cast<size_t>(i % size())]);
  return mean_var_over_samples(torch::stack(samples));
}

ParticleStep EnsembleDynamics::sample_particles(int64_t k, at::Generator& gen) const {
  const int64_t e = size();
  auto assignment = std::make_shared<std::vector<int64_t>>(assign_members(k, e, gen));
  const std::vector<DynamicsModel> members = members_;
  const bool ts1 = ts1_;
  return [members, assignment, e, ts1](const torch::Tensor& p, const torch::Tensor& a, at::Generator& g) {
    if (ts1) *assignment = assign_members(p.size(0), e, g);
    const int64_t kk = p.size(0), n = p.size(1), d = p.size(2);
    torch::Tensor out = torch::empty_like(p);
    for (int64_t j = 0; j < e; ++j) {
      std::vector<int64_t> rows;
      for (int64_t i = 0; i < kk; ++i) {
        if ((*assignment)[static_cast<size_t>(i)] == j) rows.push_back(i);
      }
      if (rows.empty()) continue;
      const auto kj = static_cast<int64_t>(rows.size());
      const torch::Tensor idx = torch::from_blob(rows.data(), {kj}, torch::kLong).clone();
      // One batched call per member: its particles' rows stacked, the shared action repeated.
      const torch::Tensor s = p.index_select(0, idx).reshape({kj * n, d});
      const torch::Tensor next = members[static_cast<size_t>(j)]->predict(s, a.repeat({kj, 1}));
      out.index_copy_(0, idx, next.view({kj, n, d}));
    }
    return out;
  };
}

void EnsembleDynamics::fit_normalization(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& s2) {
  for (DynamicsModel& m : members_) m->fit_normalization(s, a, s2);
}

int64_t EnsembleDynamics::bootstrap_count(int64_t member, int64_t insertion) const {
  const uint64_t h = splitmix64(seed_ ^ splitmix64(static_cast<uint64_t>(member) * 0x9E3779B97F4A7C15ULL +
                                                   static_cast<uint64_t>(insertion)));
  const double u = static_cast<double>(h >> 11) * 0x1.0p-53;
  // Inverse CDF of Poisson(1), truncated at kMaxCount (P(X > 6) = 8.3e-5).
  double p = std::exp(-1.0), cdf = p;
  int64_t c = 0;
  while (u >= cdf && c < kMaxCount) {
    ++c;
    p /= static_cast<double>(c);
    cdf += p;
  }
  return c;
}

void EnsembleDynamics::train(const TransitionBatch& b, const torch::Tensor& a, const ReplayBuffer& replay,
                             const ActionEncoder& encode, at::Generator& gen) {
  const int64_t n = b.size(), stored = replay.size(), cap = replay.capacity(), added = replay.added();
  for (size_t j = 0; j < members_.size(); ++j) {
    if (!bootstrap_) {
      optimize(*opts_[j], [&] { return members_[j]->loss_backward(b.states, a, b.next_states, gen); });
      continue;
    }
    // Rows of member j's bootstrap resample, drawn uniformly from it by rejection: slot i is
    // accepted with probability count / kMaxCount. Slot i holds insertion number
    // i + cap * floor((added - 1 - i) / cap), the newest write to it.
    std::vector<int64_t> rows;
    rows.reserve(static_cast<size_t>(n));
    int64_t tries = 0;
    while (static_cast<int64_t>(rows.size()) < n) {
      const int64_t slot = uniform_int(gen, stored);
      const int64_t insertion = added <= cap ? slot : slot + cap * ((added - 1 - slot) / cap);
      const double u = uniform01(gen);
      if (u * static_cast<double>(kMaxCount) < static_cast<double>(bootstrap_count(static_cast<int64_t>(j), insertion))) {
        rows.push_back(slot);
      } else if (++tries > 1000 * n) {
        // Only when almost every stored transition has count 0 (a handful of transitions):
        // fall back to uniform rows so training proceeds.
        rows.push_back(slot);
      }
    }
    const TransitionBatch mb = replay.gather(torch::from_blob(rows.data(), {n}, torch::kLong).clone());
    const torch::Tensor ma = encode(mb.actions);
    optimize(*opts_[j], [&] { return members_[j]->loss_backward(mb.states, ma, mb.next_states, gen); });
  }
}

// ---------------------------------------------------------------------------------------------

ParticleDynamicsRegistry& particle_dynamics_registry() {
  static ParticleDynamicsRegistry* registry = [] {
    auto* r = new ParticleDynamicsRegistry("uncertainty source");
    r->add({"dropout",
            "one MC-dropout f, a fixed mask per particle for the whole rollout (the paper)",
            {},
            [](const Params&, const DynamicsContext& c, at::Generator& g) -> std::unique_ptr<ParticleDynamics> {
              return std::make_unique<DropoutDynamics>(c, g);
            }});
    r->add({"ensemble",
            "bootstrap ensemble of E networks f (PETS); particles split evenly over the members",
            {{"e", "5", "members E (>= 2)"},
             {"ts", "inf", "inf: a particle keeps its member for the whole rollout (TS-inf); 1: new members every step (TS1)"},
             {"boot", "1", "1: member j trains on its own Poisson(1) bootstrap resample of the replay; 0: on the agent's batch"},
             {"dropout", "0", "MC-dropout probability inside each member (0: deterministic members)"}},
            [](const Params& p, const DynamicsContext& c, at::Generator& g) -> std::unique_ptr<ParticleDynamics> {
              DynamicsContext mc = c;
              mc.dropout = p.real("dropout", 0.0, 0.95);
              return std::make_unique<EnsembleDynamics>(mc, p.integer("e", 2, 64), p.choice("ts", {"inf", "1"}) == "1",
                                                        p.integer("boot", 0, 1) == 1, g);
            }});
    return r;
  }();
  return *registry;
}

// ---------------------------------------------------------------------------------------------

DropoutValue::DropoutValue(const ValueModelOptions& options, at::Generator& init_gen)
    : v_(ValueModel(options, init_gen)), opt_(make_adam(*v_, options.lr(), "V")) {}

torch::Tensor DropoutValue::samples(const torch::Tensor& s, int64_t k, at::Generator& gen) const {
  return v_->samples(s, k, gen);
}
torch::Tensor DropoutValue::paired_samples(const torch::Tensor& s, at::Generator& gen) const {
  return v_->paired_samples(s, gen);
}
torch::Tensor DropoutValue::predict(const torch::Tensor& s) const { return v_->predict(s); }
double DropoutValue::train(const torch::Tensor& s, const torch::Tensor& y, at::Generator& gen, double weight) {
  return optimize(*opt_, [&] { return v_->loss_backward(s, y, gen); }, weight);
}

EnsembleValue::EnsembleValue(const ValueModelOptions& options, int64_t members, bool bootstrap, at::Generator& init_gen)
    : bootstrap_(bootstrap) {
  if (members < 2) {
    throw std::invalid_argument("EnsembleValue: members = " + std::to_string(members) + " is invalid; expected >= 2");
  }
  for (int64_t j = 0; j < members; ++j) {
    members_.emplace_back(options, init_gen);
    opts_.push_back(make_adam(*members_.back(), options.lr(), "V " + std::to_string(j)));
  }
}

std::string EnsembleValue::label() const {
  std::string l = "ensemble:e=" + std::to_string(members_.size());
  if (!bootstrap_) l += ":boot=0";
  if (members_.front()->options().dropout() > 0) {
    std::ostringstream os;
    os << members_.front()->options().dropout();
    l += ":dropout=" + os.str();
  }
  return l;
}

torch::Tensor EnsembleValue::samples(const torch::Tensor& s, int64_t k, at::Generator& gen) const {
  if (k < 1) throw std::invalid_argument("EnsembleValue::samples: k = " + std::to_string(k) + " is invalid; expected >= 1");
  return scatter_members(static_cast<int64_t>(members_.size()), k, {s.size(0)}, [&](int64_t j, const torch::Tensor& idx) {
    const int64_t c = idx.size(0);
    const ValueModel& m = members_[static_cast<size_t>(j)];
    return m->options().dropout() > 0 ? m->samples(s, c, gen) : m->predict(s).unsqueeze(0).expand({c, s.size(0)});
  });
}

torch::Tensor EnsembleValue::paired_samples(const torch::Tensor& s, at::Generator& gen) const {
  return scatter_members(static_cast<int64_t>(members_.size()), s.size(0), {s.size(1)},
                         [&](int64_t j, const torch::Tensor& idx) {
                           const ValueModel& m = members_[static_cast<size_t>(j)];
                           const torch::Tensor x = s.index_select(0, idx);
                           return m->options().dropout() > 0 ? m->paired_samples(x, gen) : m->predict(x);
                         });
}

torch::Tensor EnsembleValue::predict(const torch::Tensor& s) const {
  torch::Tensor sum = members_.front()->predict(s);
  for (size_t j = 1; j < members_.size(); ++j) sum = sum + members_[j]->predict(s);
  return sum / static_cast<double>(members_.size());
}

double EnsembleValue::train(const torch::Tensor& s, const torch::Tensor& y, at::Generator& gen, double weight) {
  const int64_t n = s.size(0);
  double loss = 0.0;
  for (size_t j = 0; j < members_.size(); ++j) {
    if (!bootstrap_) {
      loss += optimize(*opts_[j], [&] { return members_[j]->loss_backward(s, y, gen); }, weight);
      continue;
    }
    // Member j's resample of the minibatch: N rows drawn with replacement.
    const torch::Tensor rows = torch::randint(n, {n}, gen, torch::kLong);
    const torch::Tensor sj = s.index_select(0, rows), yj = y.index_select(0, rows);
    loss += optimize(*opts_[j], [&] { return members_[j]->loss_backward(sj, yj, gen); }, weight);
  }
  return loss / static_cast<double>(members_.size());
}

ValueUncertaintyRegistry& value_uncertainty_registry() {
  static ValueUncertaintyRegistry* registry = [] {
    auto* r = new ValueUncertaintyRegistry("value uncertainty source");
    r->add({"dropout", "one MC-dropout V; sample k uses mask k (the paper)", {},
            [](const Params&, const ValueModelOptions& o, at::Generator& g) -> std::unique_ptr<ValueUncertainty> {
              return std::make_unique<DropoutValue>(o, g);
            }});
    r->add({"ensemble", "E value networks; sample k is member k mod E",
            {{"e", "5", "members E (>= 2)"},
             {"boot", "1", "1: member j trains on its own with-replacement resample of each minibatch; 0: on the minibatch"},
             {"dropout", "0", "MC-dropout probability inside each member (0: deterministic members)"}},
            [](const Params& p, const ValueModelOptions& o, at::Generator& g) -> std::unique_ptr<ValueUncertainty> {
              ValueModelOptions mo = o;
              mo.dropout(p.real("dropout", 0.0, 0.95));
              return std::make_unique<EnsembleValue>(mo, p.integer("e", 2, 64), p.integer("boot", 0, 1) == 1, g);
            }});
    return r;
  }();
  return *registry;
}

std::unique_ptr<ValueUncertainty> make_value_uncertainty(const std::string& label, const ValueModelOptions& options,
                                                         at::Generator& init_gen) {
  return value_uncertainty_registry().make(label, options, init_gen);
}

std::string canonical_value_uncertainty(const std::string& label) {
  const Params p = value_uncertainty_registry().params(label);
  at::Generator scratch = make_generator(0);
  value_uncertainty_registry().entry(p.name()).make(p, ValueModelOptions(1).hidden(1).hidden_layers(1), scratch);
  return p.canonical();
}

ValueSourceSpec value_source_spec(const std::string& label) {
  ValueSourceSpec s;
  s.label = canonical_value_uncertainty(label);
  const Params p = value_uncertainty_registry().params(label);
  if (p.name() == "dropout") return s;
  if (p.name() != "ensemble") {
    throw std::invalid_argument("value uncertainty '" + label + "' is invalid here; expected dropout or ensemble (this "
                                "agent builds its own networks and knows only the built-in sources)");
  }
  s.members = p.integer("e", 2, 64);
  s.bootstrap = p.integer("boot", 0, 1) == 1;
  s.dropout = p.real("dropout", 0.0, 0.95);
  return s;
}

std::unique_ptr<ParticleDynamics> make_particle_dynamics(const std::string& label, const DynamicsContext& context,
                                                         at::Generator& init_gen) {
  return particle_dynamics_registry().make(label, context, init_gen);
}

std::string canonical_uncertainty(const std::string& label) {
  const Params p = particle_dynamics_registry().params(label);
  // Every value is checked by the factory itself: build the source once on a one-unit model.
  DynamicsContext tiny;
  tiny.state_dim = 1;
  tiny.action_dim = 1;
  tiny.hidden = 1;
  tiny.hidden_layers = 1;
  at::Generator scratch = make_generator(0);
  particle_dynamics_registry().entry(p.name()).make(p, tiny, scratch);
  return p.canonical();
}

int64_t value_members(const std::string& label) {
  const Params p = value_uncertainty_registry().params(label);
  return p.name() == "ensemble" ? p.integer("e", 2, 64) : int64_t{1};
}

int64_t dynamics_members(const std::string& label) {
  const Params p = particle_dynamics_registry().params(label);
  return p.name() == "ensemble" ? p.integer("e", 2, 64) : int64_t{1};
}

torch::Tensor scatter_members(int64_t members, int64_t k, at::IntArrayRef rest,
                              const std::function<torch::Tensor(int64_t, const torch::Tensor&)>& member) {
  std::vector<int64_t> shape{k};
  shape.insert(shape.end(), rest.begin(), rest.end());
  torch::Tensor out = torch::empty(shape);
  for (int64_t j = 0; j < std::min(members, k); ++j) {
    const torch::Tensor idx = torch::arange(j, k, members, torch::kLong);
    out.index_copy_(0, idx, member(j, idx));
  }
  return out;
}

void ParticleDynamics::serialize(StateArchive&) {
  throw std::logic_error("uncertainty source '" + label() + "' cannot checkpoint (ParticleDynamics::serialize); expected --checkpoint-every 0");
}

void ValueUncertainty::serialize(StateArchive&) {
  throw std::logic_error("value uncertainty source '" + label() + "' cannot checkpoint (ValueUncertainty::serialize); expected --checkpoint-every 0");
}

void DropoutDynamics::serialize(StateArchive& archive) {
  archive.module("f", *f_);
  archive.object("opt", *opt_);
}

void EnsembleDynamics::serialize(StateArchive& archive) {
  archive.expect("members", std::to_string(members_.size()));
  archive.value("seed", seed_);
  for (size_t j = 0; j < members_.size(); ++j) {
    archive.module("f" + std::to_string(j), *members_[j]);
    archive.object("opt" + std::to_string(j), *opts_[j]);
  }
}

void DropoutValue::serialize(StateArchive& archive) {
  archive.module("v", *v_);
  archive.object("opt", *opt_);
}

void EnsembleValue::serialize(StateArchive& archive) {
  archive.expect("members", std::to_string(members_.size()));
  for (size_t j = 0; j < members_.size(); ++j) {
    archive.module("v" + std::to_string(j), *members_[j]);
    archive.object("opt" + std::to_string(j), *opts_[j]);
  }
}

}  // namespace ar
