#pragma once
// Command-line handling shared by the experiment mains.

#include <CLI/CLI.hpp>

namespace ar {

// Parses argv into `app`. Returns -1 when the main should go on; otherwise the exit code: 0 after
// printing --help, 2 after printing CLI11's message for a bad or missing flag.
inline int parse_flags(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return -1;
}

}  // namespace ar
