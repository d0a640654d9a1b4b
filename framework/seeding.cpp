#include "framework/seeding.h"

#include "models/state.h"

#include <ATen/CPUGeneratorImpl.h>

#include <mutex>
#include <stdexcept>
#include <string>

namespace ar {

uint64_t derive_seed(uint64_t seed, RngStream stream) {
  // splitmix64 (Steele, Lea, Flood 2014) applied twice: once to the seed, once to the mix.
  auto mix = [](uint64_t z) {
    z += 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  return mix(mix(seed) ^ static_cast<uint64_t>(stream));
}

at::Generator make_generator(uint64_t seed) { return at::detail::createCPUGenerator(seed); }

RunRngs::RunRngs(uint64_t s)
    : seed(s),
      env_seed(derive_seed(s, RngStream::kEnv)),
      exploration(make_generator(derive_seed(s, RngStream::kExploration))),
      model_init(make_generator(derive_seed(s, RngStream::kModelInit))),
      dropout(make_generator(derive_seed(s, RngStream::kDropout))),
      replay(make_generator(derive_seed(s, RngStream::kReplay))),
      eval_env_seed(derive_seed(s, RngStream::kEvalEnv)),
      evaluation(make_generator(derive_seed(s, RngStream::kEvaluation))),
      probe_seed(derive_seed(s, RngStream::kProbe)) {}

double uniform01(at::Generator& gen) {
  auto* impl = at::check_generator<at::CPUGeneratorImpl>(gen);
  std::lock_guard<std::mutex> lock(gen.mutex());
  return static_cast<double>(impl->random64() >> 11) * 0x1.0p-53;
}

int64_t uniform_int(at::Generator& gen, int64_t n) {
  if (n < 1) throw std::invalid_argument("uniform_int: n = " + std::to_string(n) + " is invalid; expected >= 1");
  auto* impl = at::check_generator<at::CPUGeneratorImpl>(gen);
  std::lock_guard<std::mutex> lock(gen.mutex());
  // Rejection sampling keeps every value equally likely.
  const uint64_t un = static_cast<uint64_t>(n);
  const uint64_t limit = UINT64_MAX - UINT64_MAX % un;
  uint64_t r;
  do {
    r = impl->random64();
  } while (r >= limit);
  return static_cast<int64_t>(r % un);
}

void RunRngs::serialize(StateArchive& archive) {
  archive.expect("seed", std::to_string(seed));
  archive.generator("exploration", exploration);
  archive.generator("model_init", model_init);
  archive.generator("dropout", dropout);
  archive.generator("replay", replay);
  archive.generator("evaluation", evaluation);
}

}  // namespace ar
