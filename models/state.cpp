#include "models/state.h"

#include <torch/serialize.h>

#include <ATen/core/Generator.h>

#include <cstdio>
#include <filesystem>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace ar {
namespace {

constexpr const char* kNamesKey = "names";
constexpr const char* kFormat = "adaptive-rollout state 1";

std::string describe(const torch::Tensor& t) {
  std::ostringstream os;
  os << t.sizes() << " " << t.dtype();
  return os.str();
}

torch::Tensor bytes_tensor(const std::string& s) {
  auto t = torch::empty({static_cast<int64_t>(s.size())}, torch::kUInt8);
  if (!s.empty()) std::memcpy(t.data_ptr<uint8_t>(), s.data(), s.size());
  return t;
}

std::string tensor_bytes(const torch::Tensor& t) {
  const auto c = t.contiguous();
  return std::string(reinterpret_cast<const char*>(c.data_ptr<uint8_t>()), static_cast<size_t>(c.numel()));
}

}  // namespace

StateArchive::StateArchive() = default;

StateArchive StateArchive::read(const std::string& path) {
  std::vector<torch::Tensor> tensors;
  try {
    torch::load(tensors, path);
  } catch (const std::exception& e) {
    throw std::runtime_error("StateArchive: cannot read '" + path + "': " + e.what());
  }
  StateArchive a;
  a.mode_ = Mode::kVerify;
  a.path_ = path;
  if (tensors.empty() || tensors[0].scalar_type() != torch::kUInt8) {
    throw std::runtime_error("StateArchive: '" + path + "' is not a state archive (no name table)");
  }
  // The name table: the format line, then one "<T|U> <key>" line per tensor that follows.
  std::istringstream names(tensor_bytes(tensors[0]));
  std::string line;
  std::getline(names, line);
  if (line != kFormat) {
    throw std::runtime_error("StateArchive: '" + path + "' starts with '" + line + "'; expected '" + kFormat + "'");
  }
  size_t i = 1;
  while (std::getline(names, line)) {
    if (line.size() < 3 || (line[0] != 'T' && line[0] != 'U') || line[1] != ' ' || i >= tensors.size()) {
      throw std::runtime_error("StateArchive: '" + path + "' has a malformed name table at entry " + std::to_string(i));
    }
    const std::string key = line.substr(2);
    if (line[0] == 'U') a.undefined_.insert(key);
    if (!a.entries_.emplace(key, tensors[i++]).second) {
      throw std::runtime_error("StateArchive: '" + path + "' names '" + key + "' twice");
    }
  }
  if (i != tensors.size()) throw std::runtime_error("StateArchive: '" + path + "' holds more tensors than names");
  return a;
}

void save_atomic(const std::string& path, const std::function<void(const std::string& tmp)>& write, const std::string& who) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty() && !std::filesystem::is_directory(parent, ec)) {
    std::filesystem::create_directories(parent, ec);
    if (ec) throw std::runtime_error(who + ": cannot create the folder of '" + path + "': " + ec.message());
  }
  std::string tmp = path + ".tmp.XXXXXX";
  const int fd = ::mkstemp(tmp.data());
  if (fd < 0) throw std::runtime_error(who + ": cannot create a temporary file next to '" + path + "'");
  // mkstemp's 0600 would hide the file from the group sharing a sweep.
  const bool chmodded = ::fchmod(fd, 0644) == 0;
  ::close(fd);
  if (!chmodded) {
    std::remove(tmp.c_str());
    throw std::runtime_error(who + ": cannot set the permissions of a temporary file next to '" + path + "'");
  }
  try {
    write(tmp);
    // The rename below must not expose a file whose data is still in the page cache only.
    const int wfd = ::open(tmp.c_str(), O_RDONLY);
    const bool synced = wfd >= 0 && ::fsync(wfd) == 0;
    if (wfd >= 0) ::close(wfd);
    if (!synced) throw std::runtime_error("fsync failed");
  } catch (const std::exception& e) {
    std::remove(tmp.c_str());
    throw std::runtime_error(who + ": cannot write '" + path + "': " + e.what());
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error(who + ": cannot rename the temporary file onto '" + path + "'");
  }
  // The rename itself reaches the disk with the folder's entry.
  const int dfd = ::open(parent.empty() ? "." : parent.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void StateArchive::save(const std::string& path) const {
  std::string names = std::string(kFormat) + "\n";
  std::vector<torch::Tensor> tensors{torch::Tensor()};
  for (const auto& [key, t] : entries_) {
    names += (undefined_.count(key) ? "U " : "T ") + key + "\n";
    tensors.push_back(t);
  }
  tensors[0] = bytes_tensor(names);
  save_atomic(path, [&](const std::string& tmp) { torch::save(tensors, tmp); }, "StateArchive");
}

void StateArchive::set_mode(Mode mode) {
  if (mode == Mode::kSave || mode_ == Mode::kSave) {
    throw std::logic_error("StateArchive::set_mode: only a read archive switches, between verify and load");
  }
  mode_ = mode;
  visited_.clear();
}

std::string StateArchive::full(const std::string& key) const { return prefix_ + key; }

void StateArchive::fail(const std::string& full_key, const std::string& what) const {
  throw std::runtime_error("checkpoint '" + path_ + "': " + full_key + " " + what);
}

void StateArchive::put(const std::string& key, torch::Tensor t) {
  const std::string k = full(key);
  if (k.empty() || k.find('\n') != std::string::npos) {
    throw std::logic_error("StateArchive: key '" + k + "' is invalid; expected a non-empty name without newlines");
  }
  if (!entries_.emplace(k, std::move(t)).second) {
    throw std::logic_error("StateArchive: key '" + k + "' visited twice (two serialize() calls share a scope)");
  }
}

const torch::Tensor& StateArchive::stored(const std::string& full_key) {
  const auto it = entries_.find(full_key);
  if (it == entries_.end()) fail(full_key, "is missing; expected a checkpoint of this configuration");
  if (!visited_.insert(full_key).second) {
    throw std::logic_error("StateArchive: key '" + full_key + "' visited twice (two serialize() calls share a scope)");
  }
  return it->second;
}

void StateArchive::tensor(const std::string& key, const torch::Tensor& t) {
  if (saving()) return put(key, t.detach().clone());
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  if (undefined_.count(k) || s.scalar_type() != t.scalar_type() || s.sizes() != t.sizes()) {
    fail(k, "is " + (undefined_.count(k) ? std::string("undefined") : describe(s)) + "; expected " + describe(t));
  }
  if (loading()) {
    torch::NoGradGuard no_grad;
    // copy_ writes through views (the flat Adam buffer) and bumps version counters (caches).
    t.copy_(s);
  }
}

void StateArchive::replace(const std::string& key, torch::Tensor& t) {
  if (saving()) {
    if (!t.defined()) {
      put(key, torch::empty({0}));
      undefined_.insert(full(key));
      return;
    }
    return put(key, t.detach().clone());
  }
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  if (loading()) t = undefined_.count(k) ? torch::Tensor() : s.clone();
}

void StateArchive::rows(const std::string& key, const torch::Tensor& t, int64_t& rows) {
  if (saving()) return put(key, t.narrow(0, 0, rows).clone());
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  if (undefined_.count(k) || s.dim() != t.dim() || s.scalar_type() != t.scalar_type() || s.size(0) > t.size(0) ||
      s.sizes().slice(1) != t.sizes().slice(1)) {
    fail(k, "is " + (undefined_.count(k) ? std::string("undefined") : describe(s)) + "; expected at most " +
                std::to_string(t.size(0)) + " rows of " + describe(t.narrow(0, 0, 0)));
  }
  if (loading()) {
    rows = s.size(0);
    torch::NoGradGuard no_grad;
    t.narrow(0, 0, rows).copy_(s);
  }
}

template <typename T>
void StateArchive::scalar(const std::string& key, T& v, torch::ScalarType type) {
  if (saving()) {
    auto t = torch::empty({}, type);
    if (type == torch::kFloat64) t.data_ptr<double>()[0] = static_cast<double>(v);
    else t.data_ptr<int64_t>()[0] = static_cast<int64_t>(v);
    return put(key, t);
  }
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  if (undefined_.count(k) || s.scalar_type() != type || s.dim() != 0) {
    fail(k, "is " + describe(s) + "; expected a scalar " + describe(torch::empty({}, type)));
  }
  if (loading()) {
    if (type == torch::kFloat64) v = static_cast<T>(s.data_ptr<double>()[0]);
    else v = static_cast<T>(s.data_ptr<int64_t>()[0]);
  }
}

void StateArchive::value(const std::string& key, int64_t& v) { scalar(key, v, torch::kInt64); }
void StateArchive::value(const std::string& key, uint64_t& v) { scalar(key, v, torch::kInt64); }
void StateArchive::value(const std::string& key, double& v) { scalar(key, v, torch::kFloat64); }
void StateArchive::value(const std::string& key, bool& v) {
  int64_t i = v ? 1 : 0;
  scalar(key, i, torch::kInt64);
  if (loading()) v = i != 0;
}

void StateArchive::text(const std::string& key, std::string& v) {
  if (saving()) return put(key, bytes_tensor(v));
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  if (undefined_.count(k) || s.scalar_type() != torch::kUInt8 || s.dim() != 1) fail(k, "is " + describe(s) + "; expected text");
  if (loading()) v = tensor_bytes(s);
}

void StateArchive::expect(const std::string& key, const std::string& v) {
  if (saving()) return put(key, bytes_tensor(v));
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  if (undefined_.count(k) || s.scalar_type() != torch::kUInt8 || s.dim() != 1) fail(k, "is " + describe(s) + "; expected text");
  const std::string got = tensor_bytes(s);
  if (got != v) fail(k, "is '" + got + "'; expected '" + v + "' (a checkpoint of another run)");
}

void StateArchive::generator(const std::string& key, at::Generator& gen) {
  if (saving()) return put(key, gen.get_state());
  const std::string k = full(key);
  const torch::Tensor& s = stored(k);
  const torch::Tensor now = gen.get_state();
  if (undefined_.count(k) || s.scalar_type() != now.scalar_type() || s.sizes() != now.sizes()) {
    fail(k, "is " + describe(s) + "; expected a generator state " + describe(now));
  }
  if (loading()) gen.set_state(s);
}

void StateArchive::module(const std::string& key, const torch::nn::Module& module) {
  Scope scope(*this, key);
  for (const auto& p : module.named_parameters()) tensor(p.key(), p.value());
  for (const auto& b : module.named_buffers()) tensor(b.key(), b.value());
}

StateArchive::Scope::Scope(StateArchive& archive, const std::string& name) : archive_(archive), previous_(archive.prefix_.size()) {
  archive_.prefix_ += name + ".";
}

StateArchive::Scope::~Scope() { archive_.prefix_.resize(previous_); }

void StateArchive::check_all_visited(const std::string& within) const {
  if (saving()) return;
  std::vector<std::string> extra;
  for (const auto& [key, t] : entries_) {
    if (!visited_.count(key) && key.compare(0, within.size(), within) == 0) extra.push_back(key);
  }
  if (extra.empty()) return;
  std::string list;
  for (size_t i = 0; i < extra.size() && i < 5; ++i) list += (i ? ", " : "") + extra[i];
  if (extra.size() > 5) list += ", ... (" + std::to_string(extra.size()) + " in all)";
  throw std::runtime_error("checkpoint '" + path_ + "' holds state this configuration does not have: " + list +
                           "; expected a checkpoint of this configuration");
}

std::vector<std::string> StateArchive::keys() const {
  std::vector<std::string> k;
  for (const auto& [key, t] : entries_) k.push_back(key);
  return k;
}

}  // namespace ar
