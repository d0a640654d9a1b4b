#pragma once
// A deterministic random-input driver (the repo's fuzzing without libFuzzer): inputs are the
// corpus lines, random mutations of them (byte flips, insertions, deletions, splices) and
// random strings over a syntax-biased alphabet, all from one seeded engine, so a failure is
// reproduced by its iteration number. `check(input)` must only throw std::invalid_argument;
// any other exception, a crash, or a sanitizer report fails the run.
//
//   fuzz_<name> CORPUS_FILE [ITERATIONS] [SEED]
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace ar::fuzz {

inline int run(int argc, char** argv, const std::string& alphabet, const std::function<void(const std::string&)>& check) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CORPUS_FILE [ITERATIONS] [SEED]\n", argv[0]);
    return 2;
  }
  std::vector<std::string> corpus;
  std::ifstream in(argv[1]);
  for (std::string line; std::getline(in, line);) corpus.push_back(line);
  if (corpus.empty()) {
    std::fprintf(stderr, "%s: corpus '%s' is empty or missing; expected one input per line\n", argv[0], argv[1]);
    return 2;
  }
  const long long iterations = argc > 2 ? std::stoll(argv[2]) : 20000;
  std::mt19937_64 gen(argc > 3 ? std::stoull(argv[3]) : 1);
  auto pick = [&](size_t n) { return static_cast<size_t>(gen() % (n == 0 ? 1 : n)); };
  auto random_text = [&] {
    std::string s;
    const size_t len = pick(40);
    for (size_t i = 0; i < len; ++i) s += pick(8) == 0 ? static_cast<char>(pick(256)) : alphabet[pick(alphabet.size())];
    return s;
  };
  for (long long it = 0; it < iterations; ++it) {
    std::string s;
    const size_t mode = pick(10);
    if (mode == 0) {
      s = random_text();
    } else {
      s = corpus[pick(corpus.size())];
      for (size_t m = 0, n = 1 + pick(4); m < n; ++m) {
        switch (pick(5)) {
          case 0: if (!s.empty()) s[pick(s.size())] = alphabet[pick(alphabet.size())]; break;
          case 1: s.insert(pick(s.size() + 1), 1, alphabet[pick(alphabet.size())]); break;
          case 2: if (!s.empty()) s.erase(pick(s.size()), 1 + pick(3)); break;
          case 3: { const std::string& c = corpus[pick(corpus.size())]; s += c.substr(std::min(c.size(), pick(8))); break; }
          default: if (!s.empty()) s[pick(s.size())] = static_cast<char>(pick(256)); break;
        }
      }
    }
    try {
      check(s);
    } catch (const std::invalid_argument&) {
      // The expected outcome for bad input.
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s: iteration %lld, input '%s': unexpected %s\n", argv[0], it, s.c_str(), e.what());
      return 1;
    }
  }
  std::printf("%s: %lld inputs, no failure\n", argv[0], iterations);
  return 0;
}

}  // namespace ar::fuzz
