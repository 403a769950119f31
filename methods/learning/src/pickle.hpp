#pragma once
// PyTorch's pickles, read without Python (internal to the learning module): the Python values a
// checkpoint's pickle builds, and the unpickler that builds them. The two container formats
// around the pickles (the zip archive and the legacy stream) are torch_file.cpp's.
#include <cstdint>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <torch/torch.h>

#include "calibench/core/error.hpp"

namespace calibench::learning::pickle {

// ---- Python values ----

struct Value;
using ValuePtr = std::shared_ptr<Value>;

struct Value {
  enum class Kind {
    kNone,
    kBool,
    kInt,
    kFloat,
    kString,
    kBytes,
    kList,
    kTuple,
    kDict,
    kGlobal,
    kObject,
    kTensor,
    kStorage
  };
  Kind kind = Kind::kNone;
  bool b = false;
  std::int64_t i = 0;
  double f = 0.0;
  std::string s;                                    // string, bytes, global "module.name"
  std::vector<ValuePtr> items;                      // list, tuple, object arguments
  std::vector<std::pair<ValuePtr, ValuePtr>> dict;  // dict entries in insertion order
  ValuePtr callable;                                // object: what built it
  torch::Tensor tensor;                             // tensor; storage: its flat data
};

// A hostile pickle can make a list, dict or object hold itself (through the memo), a cycle of
// shared_ptrs that would never be freed. Every Value made while a file is read is noted here,
// and ValueArena's destructor empties the containers of those still alive, breaking any cycle.
/// The arena of the read in progress on this thread, or null.
extern thread_local std::vector<std::weak_ptr<Value>>* g_values;

/// Notes every Value made while it is alive (see above); nests.
class ValueArena {
 public:
  ValueArena() : outer_(g_values) { g_values = &values_; }
  ~ValueArena() {
    for (const auto& w : values_)
      if (const ValuePtr v = w.lock()) {
        v->items.clear();
        v->dict.clear();
        v->callable.reset();
      }
    g_values = outer_;
  }
  ValueArena(const ValueArena&) = delete;
  ValueArena& operator=(const ValueArena&) = delete;

 private:
  std::vector<std::weak_ptr<Value>> values_;
  std::vector<std::weak_ptr<Value>>* outer_;
};

ValuePtr make(Value::Kind kind);
ValuePtr make_int(std::int64_t i);
ValuePtr make_string(Value::Kind kind, std::string s);

/// Where the bytes of a storage come from: the zip record, or (legacy) the stream after the
/// pickles, filled once the storage keys are known.
using StorageSource =
    std::function<torch::Tensor(const std::string& key, c10::ScalarType dtype, std::int64_t numel)>;

// ---- the unpickler ----

class Unpickler {
 public:
  Unpickler(const std::string& data, std::size_t pos, std::string name, StorageSource storage)
      : data_(data), pos_(pos), name_(std::move(name)), storage_(std::move(storage)) {}

  ValuePtr load();
  std::size_t position() const { return pos_; }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw DataError(name_, fmt::format("PyTorch pickle, byte {}: {}", pos_, what));
  }
  std::uint8_t byte() {
    if (pos_ >= data_.size()) fail("unexpected end of data");
    return static_cast<std::uint8_t>(data_[pos_++]);
  }
  std::string bytes(std::size_t n) {
    if (n > data_.size() - pos_) fail("unexpected end of data");
    std::string out = data_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  template <typename T>
  T little() {
    const std::string b = bytes(sizeof(T));
    T v;
    std::memcpy(&v, b.data(), sizeof(T));
    return v;
  }
  std::string line() {
    const std::size_t end = data_.find('\n', pos_);
    if (end == std::string::npos) fail("unterminated text field");
    std::string out = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return out;
  }
  ValuePtr pop() {
    if (stack_.empty() || stack_.back() == nullptr) fail("stack underflow");
    ValuePtr v = stack_.back();
    stack_.pop_back();
    return v;
  }
  ValuePtr& top() {
    if (stack_.empty() || stack_.back() == nullptr) fail("stack underflow");
    return stack_.back();
  }
  /// Items above the topmost mark, which is removed.
  std::vector<ValuePtr> pop_mark() {
    std::size_t m = stack_.size();
    while (m > 0 && stack_[m - 1] != nullptr) --m;
    if (m == 0) fail("no mark on the stack");
    std::vector<ValuePtr> out(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m - 1);
    return out;
  }
  void memo_put(std::size_t k) { memo_[k] = top(); }
  ValuePtr memo_get(std::size_t k) {
    const auto it = memo_.find(k);
    if (it == memo_.end()) fail(fmt::format("memo entry {} is missing", k));
    return it->second;
  }
  ValuePtr long_from_bytes(const std::string& b) {
    if (b.size() > 8) fail("integer wider than 64 bits");  // e.g. the legacy magic number
    std::uint64_t u = 0;
    for (std::size_t k = 0; k < b.size(); ++k) u |= std::uint64_t(std::uint8_t(b[k])) << (8 * k);
    if (!b.empty() && b.size() < 8 && (std::uint8_t(b.back()) & 0x80)) u |= ~0ull << (8 * b.size());
    return make_int(static_cast<std::int64_t>(u));
  }
  void set_items(const ValuePtr& target, const std::vector<ValuePtr>& kv) {
    if (target->kind != Value::Kind::kDict) fail("SETITEM(S) on a value that is not a dict");
    for (std::size_t k = 0; k + 1 < kv.size(); k += 2) set_item(target, kv[k], kv[k + 1]);
  }
  static bool same_key(const Value& a, const Value& b) {
    if (a.kind != b.kind) return false;
    switch (a.kind) {
      case Value::Kind::kString:
      case Value::Kind::kBytes:
        return a.s == b.s;
      case Value::Kind::kInt:
        return a.i == b.i;
      case Value::Kind::kBool:
        return a.b == b.b;
      default:
        return &a == &b;
    }
  }
  static void set_item(const ValuePtr& dict, const ValuePtr& key, const ValuePtr& value) {
    for (auto& [k, v] : dict->dict) {
      if (same_key(*k, *key)) {
        v = value;
        return;
      }
    }
    dict->dict.emplace_back(key, value);
  }
  ValuePtr run();  ///< load() without the conversion of parse errors
  ValuePtr call(const ValuePtr& callable, const ValuePtr& args);
  ValuePtr persistent_load(const ValuePtr& pid);
  ValuePtr rebuild_tensor(const std::vector<ValuePtr>& args);

  const std::string& data_;
  std::size_t pos_;
  std::string name_;
  StorageSource storage_;
  std::vector<ValuePtr> stack_;  // nullptr is the mark
  std::map<std::size_t, ValuePtr> memo_;
  std::map<std::string, ValuePtr> storages_;
};

/// The integers of a tuple or list `v`, else DataError naming `name` and `what`.
std::vector<std::int64_t> int_tuple(const Value& v, const char* what, const std::string& name);

}  // namespace calibench::learning::pickle
