#pragma once
// Command-line handling shared by the experiment mains.

#include <CLI/CLI.hpp>

#include <algorithm>
#include <string>
#include <vector>

namespace ar {

/// --config FILE: the main's flags from a TOML file (key = value, keys are the long flag names
/// without "--"); flags given on the command line override it, and a key the main does not have
/// is an error. Every main's output folder gets the resolved config.toml (resolved_config), so
/// `--config <out>/config.toml --out <elsewhere>` repeats a run.
inline void add_config_flag(CLI::App& app) {
  app.set_config("--config", "", "read flags from a TOML file (command-line flags override it; unknown keys are errors)");
  app.allow_config_extras(CLI::config_extras_mode::error);
}

/// Parses argv into `app` (adding --config first). Returns -1 when the main should go on;
/// otherwise the exit code: 0 after printing --help, 2 after printing CLI11's message for a bad
/// or missing flag, a config file that cannot be read or a key it does not know.
inline int parse_flags(CLI::App& app, int argc, char** argv) {
  add_config_flag(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  return -1;
}

/// Every flag's value after parsing (defaults included) as TOML, for <out>/config.toml. Options
/// left empty (no value and no default, e.g. compare_agents' --env, derived later) and the keys
/// in `omit` (SwitchFlags::config_omissions) are left out, so reading the file back derives them
/// the same way.
inline std::string resolved_config(const CLI::App& app, const std::vector<std::string>& omit = {}) {
  std::string text = "# The resolved flags of this folder's invocation: --config <this file> repeats it.\n";
  const std::string all = app.config_to_str(/*default_also=*/true, /*write_description=*/false);
  for (size_t start = 0; start < all.size();) {
    size_t end = all.find('\n', start);
    if (end == std::string::npos) end = all.size();
    const std::string line = all.substr(start, end - start);
    const size_t eq = line.find('=');
    const std::string value = eq == std::string::npos ? "" : line.substr(eq + 1);
    const std::string key = eq == std::string::npos ? line : line.substr(0, eq);
    const bool omitted = std::find(omit.begin(), omit.end(), key) != omit.end();
    if (!line.empty() && value != "\"\"" && !value.empty() && !omitted) text += line + "\n";
    start = end + 1;
  }
  return text;
}

}  // namespace ar
