// bench_micro: Google Benchmark microbenchmarks of the hot pieces of V-learning at the peer's
// sizes (B = 32 start states, K = 10 particles, V 4-256-256-1, f and r 8 wide), one thread.
//
//   bench_micro                                   # all, timed
//   bench_micro --benchmark_filter=Rollout        # a subset
//   bench_micro --benchmark_min_time=0            # smoke: one short pass of each (CI)
//
// The agent behind every benchmark has first run 600 environment steps from seed 0, so the
// replay, the models and the normalizers are those of a run in progress.
#include "agents/vlearning.h"
#include "envs/registry.h"
#include "envs/termination.h"
#include "framework/loop.h"
#include "framework/runtime.h"
#include "framework/seeding.h"
#include "models/kernels/dense.h"
#include "models/kernels/isa.h"
#include "models/kernels/mc_head.h"

#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <cstring>
#include <map>
#include <memory>
#include <random>
#include <vector>

namespace {

constexpr int64_t kBatch = 32, kParticles = 10;

// One agent per strategy label, trained for a few hundred steps, built once per process.
struct Fixture {
  std::unique_ptr<ar::Env> env;
  std::unique_ptr<ar::VLearningAgent> agent;
  ar::TransitionBatch batch;
};

Fixture& fixture(const std::string& label) {
  static std::map<std::string, std::unique_ptr<Fixture>> cache;
  auto& f = cache[label];
  if (!f) {
    f = std::make_unique<Fixture>();
    f->env = ar::make_env("CartPole-v1");
    ar::VLearningConfig c;
    c.refit_dynamics_every = 0;
    c.rollout = ar::rollout_options_from_label(label).particles(kParticles);
    const ar::RunRngs rngs(0);
    f->agent = std::make_unique<ar::VLearningAgent>(c, f->env->observation_space(), f->env->action_space(),
                                                    ar::termination_fn("CartPole-v1"), rngs);
    ar::train(*f->env, *f->agent, ar::LoopOptions().episodes(1000).max_steps(600).env_seed(rngs.env_seed));
    at::Generator g = ar::make_generator(7);
    f->batch = f->agent->replay().sample(kBatch, g);
  }
  return *f;
}

void BM_ValueSamples(benchmark::State& state) {
  // E[V] over K weight samples for B states: the expectation inside every Q(s, a).
  Fixture& f = fixture("fixed5");
  const torch::Tensor s = f.batch.next_states.repeat({state.range(0) / kBatch, 1});
  at::Generator g = ar::make_generator(1);
  torch::NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(f.agent->value()->samples(s, kParticles, g));
  state.SetItemsProcessed(state.iterations() * s.size(0));
}
BENCHMARK(BM_ValueSamples)->Arg(32)->Arg(64);

void BM_ValueSamplesDense(benchmark::State& state) {
  // The same K samples computed densely (K x B rows through every layer): the baseline of the
  // dropped-unit correction in Mlp::forward_weight_samples.
  Fixture& f = fixture("fixed5");
  const torch::Tensor s = f.batch.next_states.repeat({state.range(0) / kBatch, 1});
  const ar::Mlp& net = f.agent->value()->net();
  at::Generator g = ar::make_generator(1);
  torch::NoGradGuard no_grad;
  for (auto _ : state) {
    const ar::DropoutMasks m = net->sample_masks(kParticles, g);
    benchmark::DoNotOptimize(net->forward_masked(s.unsqueeze(0).expand({kParticles, s.size(0), s.size(1)}), m));
  }
  state.SetItemsProcessed(state.iterations() * s.size(0));
}
BENCHMARK(BM_ValueSamplesDense)->Arg(32)->Arg(64);

void BM_QValues(benchmark::State& state) {
  // The greedy policy's Q(s, a) for B states and both actions (f, r and V expectations).
  Fixture& f = fixture("fixed5");
  for (auto _ : state) benchmark::DoNotOptimize(f.agent->q_values(f.batch.next_states));
}
BENCHMARK(BM_QValues);

// The pieces of one Q(s, a) call on its B x n_actions = 64 rows, besides V's samples above.
struct QRows {
  torch::Tensor s, a, s_next;
};
QRows q_rows(Fixture& f) {
  const int64_t n = 2, d = f.batch.next_states.size(1);
  QRows q;
  q.s = f.batch.next_states.unsqueeze(1).expand({kBatch, n, d}).reshape({kBatch * n, d});
  q.a = torch::eye(n).repeat({kBatch, 1});
  q.s_next = f.agent->dynamics().predict(q.s, q.a);
  return q;
}

void BM_QPieceDynamicsMc(benchmark::State& state) {
  Fixture& f = fixture("fixed5");
  const QRows q = q_rows(f);
  at::Generator g = ar::make_generator(1);
  torch::NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(f.agent->dynamics().predict_mc(q.s, q.a, kParticles, g));
}
BENCHMARK(BM_QPieceDynamicsMc);

void BM_QPieceReward(benchmark::State& state) {
  Fixture& f = fixture("fixed5");
  const QRows q = q_rows(f);
  torch::NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(f.agent->reward_model()->predict(q.s, q.a, q.s_next));
}
BENCHMARK(BM_QPieceReward);

void BM_QPieceTerminal(benchmark::State& state) {
  Fixture& f = fixture("fixed5");
  const QRows q = q_rows(f);
  const ar::TerminationFn term = ar::termination_fn("CartPole-v1");
  torch::NoGradGuard no_grad;
  for (auto _ : state) benchmark::DoNotOptimize(term(q.s_next));
}
BENCHMARK(BM_QPieceTerminal);

void rollout_bench(benchmark::State& state, const std::string& label, int64_t horizon) {
  Fixture& f = fixture(label);
  ar::RolloutOptions o = ar::rollout_options_from_label(label).particles(kParticles);
  if (horizon > 0) o = ar::RolloutOptions().strategy("fixed" + std::to_string(horizon)).particles(kParticles);
  // The agent's rollout for its normalizer state; a fresh one for a different fixed horizon.
  std::unique_ptr<ar::Rollout> own;
  ar::Rollout* rollout = &f.agent->rollout();
  if (horizon > 0) {
    own = std::make_unique<ar::Rollout>(o);
    rollout = own.get();
  }
  at::Generator g = ar::make_generator(3);
  const torch::Tensor active = f.batch.terminated.logical_not();
  int64_t simulated = 0;
  for (auto _ : state) {
    const ar::RolloutResult r = rollout->run(f.batch.next_states, active, f.agent->rollout_models(), g);
    simulated += r.size();
  }
  state.counters["simulated_per_rollout"] = benchmark::Counter(static_cast<double>(simulated), benchmark::Counter::kAvgIterations);
}

void BM_RolloutStep(benchmark::State& state) { rollout_bench(state, "fixed5", 1); }
BENCHMARK(BM_RolloutStep);
void BM_RolloutFixed5(benchmark::State& state) { rollout_bench(state, "fixed5", 0); }
BENCHMARK(BM_RolloutFixed5);
void BM_RolloutAdaptive(benchmark::State& state) { rollout_bench(state, "adaptive", 0); }
BENCHMARK(BM_RolloutAdaptive);

// Every rule forced to the same work: all active rows roll exactly 5 steps (thresholds that never
// fire, p = 0, a constant schedule), so the time per rollout compares the rules' own per-step
// costs at one horizon. Rules that read the normalizer get one refresh first.
void BM_RuleAtHorizon5(benchmark::State& state, const std::string& label) {
  Fixture& f = fixture("adaptive");
  ar::Rollout rollout(ar::RolloutOptions().strategy(label).particles(kParticles).max_horizon(5));
  at::Generator g = ar::make_generator(3);
  rollout.on_env_step(1, f.agent->replay(), f.agent->rollout_models(), g);
  const torch::Tensor active = f.batch.terminated.logical_not();
  int64_t stored = 0, depth = 0;
  for (auto _ : state) {
    const ar::RolloutResult r = rollout.run(f.batch.next_states, active, f.agent->rollout_models(), g);
    stored += r.size();
    if (r.expansion.defined()) depth += r.expansion.depth.sum().item<int64_t>();
  }
  // Transitions stored (M2AC stores fewer than it steps; steve stores none: its depth instead).
  state.counters["stored_per_rollout"] = benchmark::Counter(static_cast<double>(stored), benchmark::Counter::kAvgIterations);
  if (depth > 0) {
    state.counters["depth_per_rollout"] = benchmark::Counter(static_cast<double>(depth), benchmark::Counter::kAvgIterations);
  }
}
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, fixed, std::string("fixed5"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, adaptive, std::string("adaptive:c=1e12"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, random_stop, std::string("random-stop:p=0"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, mbpo, std::string("mbpo:x0=0:x1=1:h0=5:h1=5"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, macura, std::string("macura:xi=1e12"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, m2ac, std::string("m2ac:h=5"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, infoprop, std::string("infoprop:budget=1e12"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, steve, std::string("steve:h=5"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, adaptive_running, std::string("adaptive:c=1e12:norm=running"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, adaptive_value_space, std::string("adaptive:c=1e12:norm=value-space"));
BENCHMARK_CAPTURE(BM_RuleAtHorizon5, adaptive_rownoise, std::string("adaptive:c=1e12:norm=replay-rownoise"));

void BM_LearnStep(benchmark::State& state, const std::string& label) {
  // One Algorithm 3 update (models, V on real data, rollout, V on simulated data).
  Fixture& f = fixture(label);
  for (auto _ : state) benchmark::DoNotOptimize(f.agent->update());
}
BENCHMARK_CAPTURE(BM_LearnStep, none, std::string("none"));
BENCHMARK_CAPTURE(BM_LearnStep, fixed5, std::string("fixed5"));
BENCHMARK_CAPTURE(BM_LearnStep, adaptive, std::string("adaptive"));
BENCHMARK_CAPTURE(BM_LearnStep, adaptive_unnorm, std::string("adaptive-unnorm"));

// The two kernels of V's K-sample pass at the shapes of a rollout step's greedy Q (64 rows =
// B states x 2 actions, H = 256, K = 10, p = 0.05), apart from the dispatch around them, and the
// core's own FMA and division rates: how far each kernel is from what the core can do.
void BM_KernelDenseAffine(benchmark::State& state) {
  // The shared product base = W1 a0 + b1: [64, 256] x [256, 256].
  const int64_t rows = 64, h = 256;
  if (!ar::kernels::dense_affine_takes(h)) {
    state.SkipWithError("no AVX-512F/VL on this CPU (or AR_KERNEL_ISA caps it): dense_affine declines");
    return;
  }
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> x(rows * h), wt(h * h), bias(h), y(rows * h);
  for (auto* v : {&x, &wt, &bias}) {
    for (float& e : *v) e = u(rng);
  }
  for (auto _ : state) {
    ar::kernels::dense_affine(x.data(), rows, h, wt.data(), bias.data(), h, y.data());
    benchmark::DoNotOptimize(y.data());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * rows * h * h, benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
}
BENCHMARK(BM_KernelDenseAffine);

void BM_KernelMcHead(benchmark::State& state) {
  // The head after the shared product: per (sample, row) the dropped units' corrections, 256
  // tanh and the output dot product.
  const int64_t rows = 64, h = 256, k = kParticles;
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::bernoulli_distribution drop(0.05);
  std::vector<float> base(rows * h), a0(rows * h), w1t(h * h), w_out(h), mask(k * h), b_out(1), out(k * rows);
  for (auto* v : {&base, &a0, &w1t, &w_out, &b_out}) {
    for (float& e : *v) e = u(rng);
  }
  for (float& m : mask) m = drop(rng) ? 0.0f : 1.0f / 0.95f;
  std::vector<int32_t> idx;
  std::vector<int64_t> off(k + 1, 0);
  for (int64_t s = 0; s < k; ++s) {
    for (int64_t j = 0; j < h; ++j) {
      if (drop(rng)) idx.push_back(static_cast<int32_t>(j));
    }
    off[s + 1] = static_cast<int64_t>(idx.size());
  }
  for (auto _ : state) {
    ar::kernels::mc_dropout_head(base.data(), a0.data(), rows, h, w1t.data(), idx.data(), off.data(), k,
                                 w_out.data(), mask.data(), b_out.data(), 1, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  const double row_samples = static_cast<double>(rows * k);
  state.counters["row_samples/s"] = benchmark::Counter(row_samples, benchmark::Counter::kIsIterationInvariantRate,
                                                       benchmark::Counter::kIs1000);
  // The mean number of dropped units per sample, each a correction of 256 multiply-adds per row.
  state.counters["dropped_per_sample"] = static_cast<double>(idx.size()) / static_cast<double>(k);
  state.counters["tanh/s"] = benchmark::Counter(row_samples * h, benchmark::Counter::kIsIterationInvariantRate,
                                                benchmark::Counter::kIs1000);
}
BENCHMARK(BM_KernelMcHead);

typedef float V16f __attribute__((vector_size(64)));

// 16 independent chains of 512-bit multiply-adds: the core's FMA throughput (64 FLOP per cycle
// with two full-width FMA pipes).
__attribute__((target("avx512f,fma"), noipa)) float fma_chains(int64_t iters, float a, float b) {
  V16f acc[16];
  for (int c = 0; c < 16; ++c) acc[c] = V16f{} + static_cast<float>(c);
  const V16f va = V16f{} + a, vb = V16f{} + b;
  for (int64_t i = 0; i < iters; ++i) {
    for (int c = 0; c < 16; ++c) acc[c] = acc[c] * va + vb;
  }
  V16f sum{};
  for (int c = 0; c < 16; ++c) sum += acc[c];
  float out = 0;
  for (int l = 0; l < 16; ++l) out += sum[l];
  return out;
}

// 8 independent chains of 512-bit divisions: the division throughput that bounds the tanh (one
// division per 16 units).
__attribute__((target("avx512f"), noipa)) float div_chains(int64_t iters, float a) {
  V16f acc[8];
  for (int c = 0; c < 8; ++c) acc[c] = V16f{} + (1.0f + static_cast<float>(c));
  const V16f va = V16f{} + a;
  for (int64_t i = 0; i < iters; ++i) {
    for (int c = 0; c < 8; ++c) acc[c] = va / acc[c];
  }
  V16f sum{};
  for (int c = 0; c < 8; ++c) sum += acc[c];
  float out = 0;
  for (int l = 0; l < 16; ++l) out += sum[l];
  return out;
}

void BM_CoreFmaPeak(benchmark::State& state) {
  if (std::strcmp(ar::kernels::active_isa(), "avx512") != 0) {
    state.SkipWithError("the kernels do not run AVX-512 here");
    return;
  }
  const int64_t iters = 1 << 16;
  for (auto _ : state) benchmark::DoNotOptimize(fma_chains(iters, 0.999f, 0.001f));
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * 16 * 16 * iters, benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
}
BENCHMARK(BM_CoreFmaPeak);

void BM_CoreDivPeak(benchmark::State& state) {
  if (std::strcmp(ar::kernels::active_isa(), "avx512") != 0) {
    state.SkipWithError("the kernels do not run AVX-512 here");
    return;
  }
  const int64_t iters = 1 << 14;
  for (auto _ : state) benchmark::DoNotOptimize(div_chains(iters, 1.0001f));
  state.counters["divisions/s"] = benchmark::Counter(16.0 * 8 * iters, benchmark::Counter::kIsIterationInvariantRate,
                                                     benchmark::Counter::kIs1000);
}
BENCHMARK(BM_CoreDivPeak);

void BM_GemmCeiling(benchmark::State& state) {
  // One core's float32 GEMM rate on a large square product: the FLOP ceiling of docs/performance.md.
  const int64_t n = state.range(0);
  at::Generator g = ar::make_generator(5);
  const torch::Tensor a = torch::randn({n, n}, g), b = torch::randn({n, n}, g);
  torch::Tensor c = torch::empty({n, n});
  for (auto _ : state) torch::mm_out(c, a, b);
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * n * n * n, benchmark::Counter::kIsIterationInvariantRate,
                                                 benchmark::Counter::kIs1000);
}
BENCHMARK(BM_GemmCeiling)->Arg(1024);

}  // namespace

int main(int argc, char** argv) {
  ar::configure_threads(1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
