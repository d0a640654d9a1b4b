#pragma once
/// \file
/// Result files written atomically: a reader (or a crash) never sees half a file.

#include <string>
#include <vector>

namespace ar {

/// Writes `content` to `path` via a temporary file in the same directory, fsync and rename, so
/// `path` holds either its old content or all of the new. Creates missing parent directories.
/// Throws std::runtime_error naming the path and the system error on failure; the temporary
/// file is removed then and an existing `path` is left untouched.
void write_file_atomic(const std::string& path, const std::string& content);

/// `<dir of the running executable>/../share/adaptive_rollout/<name>`: where the build tree
/// (build/experiments/x -> build/share/adaptive_rollout/) and an installed prefix (bin/x ->
/// share/adaptive_rollout/) keep the mains' data files, such as their default gnuplot scripts.
/// Empty when the executable's path cannot be read (no /proc).
std::string executable_data_file(const std::string& name);

/// Builds CSV text: a header line and rows of already formatted cells, comma-separated.
/// Throws std::invalid_argument when a row's cell count differs from the header's.
class CsvWriter {
 public:
  explicit CsvWriter(std::vector<std::string> header);
  /// Appends one row; cells are written verbatim (format numbers with `cell`).
  void add_row(const std::vector<std::string>& cells);
  /// Formats a double with up to 17 significant digits (round-trips exactly).
  static std::string cell(double v);
  static std::string cell(long long v);
  const std::string& text() const { return text_; }
  /// write_file_atomic(path, text()).
  void save(const std::string& path) const;

 private:
  size_t columns_;
  std::string text_;
};

}  // namespace ar
