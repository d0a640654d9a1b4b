#pragma once
/// \file
/// Checkpoints: the whole state of an object graph (networks, optimizer moments, replay,
/// normalizers, rule state, generators, counters) as named tensors in one file.
///
/// Every stateful class has one `serialize(StateArchive&)` that both writes and reads its state
/// (Boost's symmetric form): saving stores each visited value, verifying checks that the file
/// holds every visited key with the expected dtype and shape and changes nothing, loading copies
/// the stored values in. Because the one function does all three, what is saved and what is
/// loaded cannot drift apart. Loading a checkpoint is verify-then-load, so a file that does not
/// match leaves the objects untouched.

#include <ATen/core/Generator.h>
#include <torch/nn/module.h>
#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace ar {

/// Writes a file atomically: `write(tmp)` fills a temporary file next to `path` (created 0644,
/// and the folder too when missing), which is fsynced, renamed onto `path`, and the folder
/// fsynced, so `path` holds either its old content or the whole new one. On any failure the
/// temporary is removed and std::runtime_error "<who>: cannot ... '<path>' ..." is thrown.
void save_atomic(const std::string& path, const std::function<void(const std::string& tmp)>& write, const std::string& who);

/// Named tensors and scalars visited by serialize() functions (see the file comment).
class StateArchive {
 public:
  enum class Mode {
    kSave,    ///< visiting stores values
    kVerify,  ///< visiting checks keys, dtypes and shapes; nothing is changed
    kLoad,    ///< visiting copies stored values into the visited objects
  };

  /// An empty archive in kSave mode.
  StateArchive();
  /// The archive `path` holds (written by save()), in kVerify mode. Throws std::runtime_error
  /// naming the path when it cannot be read or is not such an archive.
  static StateArchive read(const std::string& path);
  /// Writes the archive to `path` atomically (a temporary file in the same folder, fsync,
  /// renamed over it), creating missing parent folders. Throws std::runtime_error naming the path on an I/O error.
  void save(const std::string& path) const;

  Mode mode() const { return mode_; }
  /// The file a read archive came from (empty for one being saved), for messages.
  const std::string& path() const { return path_; }
  /// Switches a read archive between kVerify and kLoad (and clears what was visited).
  void set_mode(Mode mode);
  bool saving() const { return mode_ == Mode::kSave; }
  bool loading() const { return mode_ == Mode::kLoad; }

  /// A tensor whose storage stays (parameters, optimizer buffers): saving stores a copy; loading
  /// copies into it in place, so views of it (ar::Adam's flat buffer) stay connected. The stored
  /// tensor must have t's dtype and shape.
  void tensor(const std::string& key, const torch::Tensor& t);
  /// A tensor the owner reassigns, possibly undefined (statistics before their first refit):
  /// loading sets `t` to a copy of the stored tensor. `t` must be undefined or contiguous CPU.
  void replace(const std::string& key, torch::Tensor& t);
  /// The first `rows` rows of `t` (a ring buffer's filled part): saving stores t[0, rows);
  /// loading copies the stored rows into t's first rows and sets `rows`. The stored tensor must
  /// have t's dtype and trailing shape and at most t.size(0) rows.
  void rows(const std::string& key, const torch::Tensor& t, int64_t& rows);
  /// Scalars, stored exactly (int64, float64).
  void value(const std::string& key, int64_t& v);
  void value(const std::string& key, uint64_t& v);
  void value(const std::string& key, double& v);
  void value(const std::string& key, bool& v);
  /// Text, stored as bytes.
  void text(const std::string& key, std::string& v);
  /// What must be the same in the saved and the loading object (a name, a label, a size):
  /// saving stores it; verifying and loading throw std::runtime_error naming the key, the
  /// stored and the expected text when they differ.
  void expect(const std::string& key, const std::string& v);
  /// A CPU generator's full state (at::Generator::get_state / set_state).
  void generator(const std::string& key, at::Generator& gen);
  /// Every parameter and buffer of `module`, in place (tensor()), keyed by their names.
  void module(const std::string& key, const torch::nn::Module& module);
  /// `object.serialize(*this)` inside Scope(key).
  template <typename T>
  void object(const std::string& key, T& object) {
    Scope scope(*this, key);
    object.serialize(*this);
  }

  /// Keys visited inside a Scope's lifetime are prefixed with "<name>.".
  class Scope {
   public:
    Scope(StateArchive& archive, const std::string& name);
    ~Scope();
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    StateArchive& archive_;
    size_t previous_;
  };

  /// Verifying or loading: throws std::runtime_error naming the first stored keys (those that
  /// start with `within`, when given) that no serialize() visited (a checkpoint of another
  /// configuration). Saving: nothing.
  void check_all_visited(const std::string& within = "") const;
  /// The stored keys, sorted (for messages and tests).
  std::vector<std::string> keys() const;

 private:
  // The stored tensor for `key` (prefixed), marked visited; throws naming the key when absent.
  const torch::Tensor& stored(const std::string& full_key);
  std::string full(const std::string& key) const;
  [[noreturn]] void fail(const std::string& full_key, const std::string& what) const;
  void put(const std::string& key, torch::Tensor t);
  template <typename T>
  void scalar(const std::string& key, T& v, torch::ScalarType type);

  Mode mode_ = Mode::kSave;
  std::string path_;    // the file read, for messages
  std::string prefix_;  // "a.b." inside scopes
  std::map<std::string, torch::Tensor> entries_;
  std::set<std::string> undefined_;  // keys stored as undefined tensors (replace())
  std::set<std::string> visited_;
};

}  // namespace ar
