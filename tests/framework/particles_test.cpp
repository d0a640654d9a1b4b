// Uncertainty sources: the dropout source is the old mask path exactly; the ensemble's member
// assignment (TS-inf, TS1), its bootstrap counts and its predictions are checked against the
// members themselves.
#include "framework/particles.h"
#include "framework/replay.h"
#include "framework/seeding.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <set>

namespace ar {
namespace {

DynamicsContext context(double dropout = 0.1) {
  DynamicsContext c;
  c.state_dim = 3;
  c.action_dim = 2;
  c.hidden = 8;
  c.hidden_layers = 2;
  c.dropout = dropout;
  return c;
}

TEST(DropoutDynamics, ParticlesAreTheModelWithOneFixedMaskPerParticle) {
  at::Generator init = make_generator(1);
  const auto src = make_particle_dynamics("dropout", context(), init);
  const auto* d = dynamic_cast<const DropoutDynamics*>(src.get());
  ASSERT_NE(d, nullptr);
  at::Generator g1 = make_generator(5), g2 = make_generator(5);
  const ParticleStep step = src->sample_particles(6, g1);
  const DropoutMasks masks = d->model()->sample_masks(6, g2);
  const torch::Tensor p = torch::randn({6, 4, 3}, g1), a = torch::rand({4, 2}, g1);
  torch::rand({6, 4, 3}, g2), torch::rand({4, 2}, g2);
  EXPECT_TRUE(torch::equal(step(p, a, g1), d->model()->predict_masked(p, a, masks)));
  // Same step twice: the masks stay fixed for the rollout.
  EXPECT_TRUE(torch::equal(step(p, a, g1), step(p, a, g1)));
}

TEST(EnsembleDynamics, TsInfKeepsEachParticleOnItsMemberAndSplitsParticlesEvenly) {
  at::Generator init = make_generator(2);
  EnsembleDynamics e(context(0.0), /*members=*/4, /*ts1=*/false, /*bootstrap=*/true, init);
  const auto nets = e.networks();
  ASSERT_EQ(nets.size(), 4u);
  at::Generator g = make_generator(3);
  const int64_t k = 8;
  const ParticleStep step = e.sample_particles(k, g);
  const torch::Tensor p = torch::randn({k, 5, 3}, g), a = torch::rand({5, 2}, g);
  const torch::Tensor out = step(p, a, g);
  // Every particle's output is exactly one member's prediction on that particle; each member
  // carries K / E = 2 particles; a second step uses the same members.
  std::vector<int64_t> count(4, 0), member(static_cast<size_t>(k), -1);
  for (int64_t i = 0; i < k; ++i) {
    for (int64_t j = 0; j < 4; ++j) {
      if (torch::allclose(out[i], nets[static_cast<size_t>(j)]->predict(p[i], a), 1e-6, 1e-6)) {
        member[static_cast<size_t>(i)] = j;
        ++count[static_cast<size_t>(j)];
      }
    }
    ASSERT_GE(member[static_cast<size_t>(i)], 0) << "particle " << i << " matches no member";
  }
  EXPECT_EQ(count, (std::vector<int64_t>{2, 2, 2, 2}));
  const torch::Tensor again = step(p, a, g);
  EXPECT_TRUE(torch::equal(out, again));
  // The deterministic prediction is the members' mean; predict_mc's mean with K = E too.
  torch::Tensor mean = torch::zeros({5, 3});
  for (const auto& n : nets) mean += n->predict(p[0], a) / 4.0;
  EXPECT_TRUE(torch::allclose(e.predict(p[0], a), mean, 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(e.predict_mc(p[0], a, 4, g).mean, mean, 1e-5, 1e-6));
}

TEST(EnsembleDynamics, Ts1DrawsNewMembersEveryStep) {
  at::Generator init = make_generator(2);
  EnsembleDynamics e(context(0.0), 4, /*ts1=*/true, true, init);
  at::Generator g = make_generator(3);
  const ParticleStep step = e.sample_particles(8, g);
  const torch::Tensor p = torch::randn({8, 5, 3}, g), a = torch::rand({5, 2}, g);
  int differ = 0;
  const torch::Tensor first = step(p, a, g);
  for (int i = 0; i < 10; ++i) differ += !torch::equal(first, step(p, a, g));
  EXPECT_GE(differ, 8);  // 8!/(2!^4) = 2520 balanced orders: a repeat is rare
}

TEST(EnsembleDynamics, BootstrapCountsArePoissonOneAndDifferPerMember) {
  at::Generator init = make_generator(4);
  EnsembleDynamics e(context(0.0), 3, false, true, init);
  const int n = 20000;
  double sum = 0, zeros = 0, agree = 0;
  for (int i = 0; i < n; ++i) {
    const int64_t c = e.bootstrap_count(0, i);
    sum += static_cast<double>(c);
    zeros += c == 0;
    agree += c == e.bootstrap_count(1, i);
  }
  // Poisson(1): mean 1 (sd 1), P(0) = e^-1; two members agree with probability sum p_k^2 = 0.308.
  EXPECT_NEAR(sum / n, 1.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(zeros / n, std::exp(-1.0), 5.0 * std::sqrt(0.37 * 0.63 / n));
  EXPECT_NEAR(agree / n, 0.3085, 5.0 * std::sqrt(0.31 * 0.69 / n));
  EXPECT_EQ(e.bootstrap_count(2, 17), e.bootstrap_count(2, 17));  // a pure function
}

TEST(EnsembleDynamics, TrainingFitsEachMemberAndKeepsThemApart) {
  // s' = s + a_0 on a replay of 200 transitions: every member's error falls, and the members,
  // trained on different resamples from different inits, still disagree somewhat.
  at::Generator init = make_generator(6);
  DynamicsContext c = context(0.0);
  c.lr = 3e-3;
  c.hidden = 16;
  EnsembleDynamics e(c, 3, false, true, init);
  ReplayBuffer replay(ReplayOptions(3).capacity(100).action_dim(2));  // wraps twice
  at::Generator g = make_generator(7);
  for (int i = 0; i < 200; ++i) {
    const Eigen::VectorXf s = Eigen::VectorXf::Random(3), a = Eigen::VectorXf::Random(2);
    Eigen::VectorXf s2 = s;
    s2.array() += a(0);
    replay.add(s, a, 0.0, s2, false, false);
  }
  const TransitionBatch test = replay.sample(256, g);
  auto error = [&] { return (e.predict(test.states, test.actions) - test.next_states).pow(2).mean().item<double>(); };
  const double before = error();
  const ActionEncoder encode = [](const torch::Tensor& a) { return a; };
  for (int step = 0; step < 600; ++step) {
    const TransitionBatch b = replay.sample(32, g);
    e.train(b, b.actions, replay, encode, g);
  }
  EXPECT_LT(error(), 0.25 * before);
  const MeanVar mv = e.predict_mc(test.states, test.actions, 3, g);
  EXPECT_GT(mv.var.mean().item<double>(), 0.0);
}

TEST(ParticleDynamicsRegistry, LabelsAndErrors) {
  EXPECT_EQ(canonical_uncertainty("dropout"), "dropout");
  EXPECT_EQ(canonical_uncertainty("ensemble:e=5"), "ensemble:e=5");
  EXPECT_EQ(canonical_uncertainty("ensemble:ts=1:e=3"), "ensemble:e=3:ts=1");
  EXPECT_THROW(canonical_uncertainty("ensemble:e=1"), std::invalid_argument);
  EXPECT_THROW(canonical_uncertainty("ensemble:ts=2"), std::invalid_argument);
  EXPECT_THROW(canonical_uncertainty("bayes"), std::invalid_argument);
  EXPECT_THROW(canonical_uncertainty("dropout:p=0.1"), std::invalid_argument);
  at::Generator init = make_generator(0);
  EXPECT_EQ(make_particle_dynamics("ensemble:e=3:ts=1", context(), init)->label(), "ensemble:e=3:ts=1");
}

ValueModelOptions value_options(double dropout = 0.0) {
  return ValueModelOptions(3).hidden(16).hidden_layers(2).dropout(dropout).lr(1e-2);
}

TEST(DropoutValue, IsTheMcDropoutValueModelItWraps) {
  at::Generator g1 = make_generator(4), g2 = make_generator(4);
  DropoutValue source(value_options(0.1), g1);
  ValueModel twin(value_options(0.1), g2);
  const torch::Tensor s = torch::randn({6, 3}, g1);
  at::Generator a = make_generator(9), b = make_generator(9);
  EXPECT_TRUE(torch::equal(source.samples(s, 5, a), twin->samples(s, 5, b)));
  const torch::Tensor p = torch::randn({5, 6, 3}, g1);
  EXPECT_TRUE(torch::equal(source.paired_samples(p, a), twin->paired_samples(p, b)));
  EXPECT_TRUE(torch::equal(source.predict(s), twin->predict(s)));
  EXPECT_EQ(source.networks().size(), 1u);
}

TEST(EnsembleValue, SampleKIsMemberKModEAndTheMeanIsTheMembersMean) {
  at::Generator init = make_generator(1);
  EnsembleValue e(value_options(), 3, /*bootstrap=*/true, init);
  EXPECT_EQ(e.label(), "ensemble:e=3");
  const std::vector<ValueModel> m = e.networks();
  ASSERT_EQ(m.size(), 3u);
  EXPECT_FALSE(torch::equal(m[0]->net()->weight(0), m[1]->net()->weight(0)));  // independent inits
  at::Generator g = make_generator(2);
  const torch::Tensor s = torch::randn({4, 3}, g);
  const torch::Tensor v = e.samples(s, 7, g);
  ASSERT_EQ(v.sizes(), (torch::IntArrayRef{7, 4}));
  for (int64_t k = 0; k < 7; ++k) EXPECT_TRUE(torch::equal(v[k], m[static_cast<size_t>(k % 3)]->predict(s))) << k;
  const torch::Tensor p = torch::randn({5, 4, 3}, g);
  const torch::Tensor pv = e.paired_samples(p, g);
  for (int64_t k = 0; k < 5; ++k) EXPECT_TRUE(torch::equal(pv[k], m[static_cast<size_t>(k % 3)]->predict(p[k]))) << k;
  EXPECT_TRUE(torch::allclose(e.predict(s), (m[0]->predict(s) + m[1]->predict(s) + m[2]->predict(s)) / 3));
}

TEST(EnsembleValue, EveryMemberLearnsAndTheBootstrapGivesEachItsOwnRows) {
  at::Generator sg = make_generator(3);
  const torch::Tensor s = torch::randn({32, 3}, sg);
  const torch::Tensor y = s.select(1, 0) * 2;  // V(s) = 2 s_0
  auto fit = [&](bool bootstrap) {
    at::Generator init = make_generator(5), g = make_generator(6);
    auto e = std::make_unique<EnsembleValue>(value_options(), 2, bootstrap, init);
    const double first = e->train(s, y, g, 1.0);
    double last = first;
    for (int i = 0; i < 200; ++i) last = e->train(s, y, g, 1.0);
    EXPECT_LT(last, 0.2 * first) << bootstrap;
    for (const ValueModel& m : e->networks()) {
      EXPECT_LT(torch::mse_loss(m->predict(s), y).item<double>(), 0.2 * first) << bootstrap;
    }
    return e;
  };
  const auto plain = fit(false), boot = fit(true);
  // Same inits and targets: only the per-member resample can make the two ensembles differ.
  EXPECT_FALSE(torch::equal(plain->networks()[0]->net()->weight(0), boot->networks()[0]->net()->weight(0)));
}

TEST(ValueUncertaintyRegistry, LabelsAndErrors) {
  EXPECT_EQ(canonical_value_uncertainty("dropout"), "dropout");
  EXPECT_EQ(canonical_value_uncertainty("ensemble:boot=0:e=4"), "ensemble:e=4:boot=0");
  EXPECT_THROW(canonical_value_uncertainty("ensemble:e=1"), std::invalid_argument);
  EXPECT_THROW(canonical_value_uncertainty("ensemble:boot=2"), std::invalid_argument);
  EXPECT_THROW(canonical_value_uncertainty("ensemble:ts=1"), std::invalid_argument);
  EXPECT_THROW(canonical_value_uncertainty("gp"), std::invalid_argument);
  const ValueSourceSpec d = value_source_spec("dropout");
  EXPECT_EQ(d.members, 1);
  EXPECT_LT(d.dropout, 0);
  const ValueSourceSpec e = value_source_spec("ensemble:e=3:dropout=0.1");
  EXPECT_EQ(e.members, 3);
  EXPECT_TRUE(e.bootstrap);
  EXPECT_DOUBLE_EQ(e.dropout, 0.1);
  EXPECT_EQ(e.label, "ensemble:e=3:dropout=0.1");
}

}  // namespace
}  // namespace ar
