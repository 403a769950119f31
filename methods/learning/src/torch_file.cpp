#include "calibench/learning/torch_file.hpp"

#include <cstdint>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>

#include <caffe2/serialize/inline_container.h>
#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"

namespace calibench::learning {

namespace {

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
thread_local std::vector<std::weak_ptr<Value>>* g_values = nullptr;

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

ValuePtr make(Value::Kind kind) {
  auto v = std::make_shared<Value>();
  v->kind = kind;
  if (g_values != nullptr) g_values->push_back(v);
  return v;
}
ValuePtr make_int(std::int64_t i) {
  auto v = make(Value::Kind::kInt);
  v->i = i;
  return v;
}
ValuePtr make_string(Value::Kind kind, std::string s) {
  auto v = make(kind);
  v->s = std::move(s);
  return v;
}

// ---- storages ----

struct StorageType {
  const char* name;
  c10::ScalarType dtype;
};
constexpr StorageType kStorageTypes[] = {
    {"FloatStorage", c10::kFloat},  {"DoubleStorage", c10::kDouble},
    {"HalfStorage", c10::kHalf},    {"BFloat16Storage", c10::kBFloat16},
    {"LongStorage", c10::kLong},    {"IntStorage", c10::kInt},
    {"ShortStorage", c10::kShort},  {"CharStorage", c10::kChar},
    {"ByteStorage", c10::kByte},    {"BoolStorage", c10::kBool},
    {"UntypedStorage", c10::kByte},
};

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

std::vector<std::int64_t> int_tuple(const Value& v, const char* what, const std::string& name) {
  if (v.kind != Value::Kind::kTuple && v.kind != Value::Kind::kList) {
    throw DataError(name, std::string("PyTorch pickle: ") + what + " is not a tuple");
  }
  std::vector<std::int64_t> out;
  for (const auto& e : v.items) {
    if (e->kind != Value::Kind::kInt) {
      throw DataError(name, std::string("PyTorch pickle: ") + what + " holds a non-integer");
    }
    out.push_back(e->i);
  }
  return out;
}

ValuePtr Unpickler::persistent_load(const ValuePtr& pid) {
  // ('storage', storage_type, key, location, numel[, view_metadata])
  if (pid->kind != Value::Kind::kTuple || pid->items.size() < 5 ||
      pid->items[0]->kind != Value::Kind::kString || pid->items[0]->s != "storage") {
    fail("persistent id is not a ('storage', ...) tuple");
  }
  const Value& type = *pid->items[1];
  const Value& key = *pid->items[2];
  const Value& numel = *pid->items[4];
  if (type.kind != Value::Kind::kGlobal || key.kind != Value::Kind::kString ||
      numel.kind != Value::Kind::kInt) {
    fail("malformed storage persistent id");
  }
  const std::string type_name = type.s.substr(type.s.rfind('.') + 1);
  const StorageType* st = nullptr;
  for (const auto& t : kStorageTypes) {
    if (type_name == t.name) st = &t;
  }
  if (st == nullptr) fail("unsupported storage type " + type.s);
  auto it = storages_.find(key.s);
  if (it == storages_.end()) {
    auto s = make(Value::Kind::kStorage);
    s->tensor = storage_(key.s, st->dtype, numel.i);
    it = storages_.emplace(key.s, s).first;
  }
  // Legacy storage views: (view_key, offset, view_size).
  if (pid->items.size() >= 6 && pid->items[5]->kind == Value::Kind::kTuple) {
    const auto& view = pid->items[5]->items;
    if (view.size() != 3 || view[1]->kind != Value::Kind::kInt ||
        view[2]->kind != Value::Kind::kInt) {
      fail("malformed storage view metadata");
    }
    auto v = make(Value::Kind::kStorage);
    v->tensor = it->second->tensor.narrow(0, view[1]->i, view[2]->i);
    return v;
  }
  return it->second;
}

ValuePtr Unpickler::rebuild_tensor(const std::vector<ValuePtr>& args) {
  // _rebuild_tensor(_v2)(storage, storage_offset, size, stride, ...)
  if (args.size() < 4 || args[0]->kind != Value::Kind::kStorage ||
      args[1]->kind != Value::Kind::kInt) {
    fail("_rebuild_tensor: expected (storage, offset, size, stride, ...)");
  }
  const auto size = int_tuple(*args[2], "tensor size", name_);
  const auto stride = int_tuple(*args[3], "tensor stride", name_);
  if (size.size() != stride.size()) fail("tensor size and stride differ in length");
  const torch::Tensor& flat = args[0]->tensor;
  std::int64_t last = args[1]->i;
  bool empty = false;
  for (std::size_t d = 0; d < size.size(); ++d) {
    if (size[d] < 0 || stride[d] < 0) fail("negative tensor size or stride");
    if (size[d] == 0) empty = true;
    last += (size[d] - 1) * stride[d];
  }
  if (!empty && (args[1]->i < 0 || last >= flat.numel())) {
    fail(fmt::format("tensor reaches element {} of a storage of {}", last, flat.numel()));
  }
  auto t = make(Value::Kind::kTensor);
  t->tensor =
      empty ? torch::empty(size, flat.options()) : flat.as_strided(size, stride, args[1]->i);
  return t;
}

ValuePtr Unpickler::call(const ValuePtr& callable, const ValuePtr& args) {
  const std::string name = callable->kind == Value::Kind::kGlobal ? callable->s : std::string();
  const auto& a = args->items;
  if (name == "collections.OrderedDict" || name == "builtins.dict" || name == "__builtin__.dict") {
    auto d = make(Value::Kind::kDict);
    if (!a.empty() && a[0]->kind == Value::Kind::kList) {  // OrderedDict([(k, v), ...])
      for (const auto& kv : a[0]->items) {
        if (kv->items.size() == 2) set_item(d, kv->items[0], kv->items[1]);
      }
    }
    return d;
  }
  if (name == "torch._utils._rebuild_tensor_v2" || name == "torch._utils._rebuild_tensor") {
    return rebuild_tensor(a);
  }
  if (name == "torch._utils._rebuild_parameter" ||
      name == "torch._utils._rebuild_parameter_with_state" ||
      name == "torch.jit._pickle.restore_type_tag") {
    if (a.empty()) fail(name + " without arguments");
    return a[0];
  }
  auto o = make(Value::Kind::kObject);
  o->callable = callable;
  o->items = a;
  return o;
}

ValuePtr Unpickler::load() {
  try {
    return run();
  } catch (const std::logic_error& e) {  // std::stoll and friends on a malformed text field
    fail(std::string("malformed number in a text opcode: ") + e.what());
  }
}

ValuePtr Unpickler::run() {
  using K = Value::Kind;
  for (;;) {
    const std::uint8_t op = byte();
    switch (op) {
      case 0x80:
        byte();
        break;  // PROTO
      case 0x95:
        little<std::uint64_t>();
        break;  // FRAME
      case '.':
        return pop();  // STOP
      case '(':
        stack_.push_back(nullptr);
        break;  // MARK
      case '}':
        stack_.push_back(make(K::kDict));
        break;
      case ']':
        stack_.push_back(make(K::kList));
        break;
      case ')':
        stack_.push_back(make(K::kTuple));
        break;
      case 0x8f:
        stack_.push_back(make(K::kList));
        break;  // EMPTY_SET (kept as a list)
      case 'N':
        stack_.push_back(make(K::kNone));
        break;
      case 0x88:
      case 0x89: {
        auto v = make(K::kBool);
        v->b = op == 0x88;
        stack_.push_back(v);
        break;
      }
      case 'J':
        stack_.push_back(make_int(little<std::int32_t>()));
        break;
      case 'K':
        stack_.push_back(make_int(byte()));
        break;
      case 'M':
        stack_.push_back(make_int(little<std::uint16_t>()));
        break;
      case 0x8a:
        stack_.push_back(long_from_bytes(bytes(byte())));
        break;      // LONG1
      case 0x8b: {  // LONG4
        const auto n = little<std::uint32_t>();
        stack_.push_back(long_from_bytes(bytes(n)));
        break;
      }
      case 'I': {  // INT (text); "I01\n" / "I00\n" are True / False
        const std::string t = line();
        if (t == "01" || t == "00") {
          auto v = make(K::kBool);
          v->b = t == "01";
          stack_.push_back(v);
        } else {
          stack_.push_back(make_int(std::stoll(t)));
        }
        break;
      }
      case 'L': {  // LONG (text), "123L"
        std::string t = line();
        if (!t.empty() && t.back() == 'L') t.pop_back();
        stack_.push_back(make_int(std::stoll(t)));
        break;
      }
      case 'G': {  // BINFLOAT, big-endian
        const std::string b = bytes(8);
        std::uint64_t u = 0;
        for (int k = 0; k < 8; ++k) u = (u << 8) | std::uint8_t(b[static_cast<std::size_t>(k)]);
        auto v = make(K::kFloat);
        std::memcpy(&v->f, &u, 8);
        stack_.push_back(v);
        break;
      }
      case 'F': {  // FLOAT (text)
        auto v = make(K::kFloat);
        v->f = std::stod(line());
        stack_.push_back(v);
        break;
      }
      case 'X':
        stack_.push_back(make_string(K::kString, bytes(little<std::uint32_t>())));
        break;
      case 0x8c:
        stack_.push_back(make_string(K::kString, bytes(byte())));
        break;
      case 0x8d:
        stack_.push_back(make_string(K::kString, bytes(little<std::uint64_t>())));
        break;
      case 'U':
        stack_.push_back(make_string(K::kString, bytes(byte())));
        break;  // py2 str
      case 'T':
        stack_.push_back(make_string(K::kString, bytes(little<std::uint32_t>())));
        break;
      case 'C':
        stack_.push_back(make_string(K::kBytes, bytes(byte())));
        break;
      case 'B':
        stack_.push_back(make_string(K::kBytes, bytes(little<std::uint32_t>())));
        break;
      case 0x8e:
        stack_.push_back(make_string(K::kBytes, bytes(little<std::uint64_t>())));
        break;
      case 'V':
        stack_.push_back(make_string(K::kString, line()));
        break;  // UNICODE (text)
      case 't': {
        auto v = make(K::kTuple);
        v->items = pop_mark();
        stack_.push_back(v);
        break;
      }
      case 0x85:
      case 0x86:
      case 0x87: {
        auto v = make(K::kTuple);
        v->items.resize(op - 0x84u);
        for (std::size_t k = v->items.size(); k-- > 0;) v->items[k] = pop();
        stack_.push_back(v);
        break;
      }
      case 'l': {
        auto v = make(K::kList);
        v->items = pop_mark();
        stack_.push_back(v);
        break;
      }
      case 'd': {
        auto v = make(K::kDict);
        set_items(v, pop_mark());
        stack_.push_back(v);
        break;
      }
      case 'a': {
        ValuePtr v = pop();
        top()->items.push_back(v);
        break;
      }
      case 'e':
      case 0x90: {  // APPENDS, ADDITEMS
        std::vector<ValuePtr> items = pop_mark();
        auto& list = top()->items;
        list.insert(list.end(), items.begin(), items.end());
        break;
      }
      case 's': {
        ValuePtr value = pop(), key = pop();
        set_items(top(), {key, value});
        break;
      }
      case 'u': {
        std::vector<ValuePtr> kv = pop_mark();
        set_items(top(), kv);
        break;
      }
      case 'c': {  // GLOBAL
        const std::string module = line();
        const std::string name = line();
        stack_.push_back(make_string(K::kGlobal, module + "." + name));
        break;
      }
      case 0x93: {  // STACK_GLOBAL
        ValuePtr name = pop(), module = pop();
        stack_.push_back(make_string(K::kGlobal, module->s + "." + name->s));
        break;
      }
      case 'R': {  // REDUCE
        ValuePtr args = pop(), callable = pop();
        stack_.push_back(call(callable, args));
        break;
      }
      case 0x81: {  // NEWOBJ
        ValuePtr args = pop(), cls = pop();
        stack_.push_back(call(cls, args));
        break;
      }
      case 'b': {  // BUILD: OrderedDict._metadata and object state are not needed
        ValuePtr state = pop();
        if (top()->kind == K::kObject) top()->items.push_back(state);
        break;
      }
      case 'Q':
        stack_.push_back(persistent_load(pop()));
        break;     // BINPERSID
      case 'P': {  // PERSID (text id)
        fail("text persistent ids are not used by torch.save");
      }
      case 'q':
        memo_put(byte());
        break;
      case 'r':
        memo_put(little<std::uint32_t>());
        break;
      case 'p':
        memo_put(static_cast<std::size_t>(std::stoull(line())));
        break;
      case 0x94:
        memo_put(memo_.size());
        break;  // MEMOIZE
      case 'h':
        stack_.push_back(memo_get(byte()));
        break;
      case 'j':
        stack_.push_back(memo_get(little<std::uint32_t>()));
        break;
      case 'g':
        stack_.push_back(memo_get(static_cast<std::size_t>(std::stoull(line()))));
        break;
      case '0':
        pop();
        break;
      case '1':
        pop_mark();
        break;
      case '2':
        stack_.push_back(top());
        break;
      default:
        fail(fmt::format("unsupported pickle opcode 0x{:02x}", op));
    }
  }
}

// ---- containers ----

TorchFile extract_state(const ValuePtr& top, const std::string& name) {
  if (top->kind != Value::Kind::kDict) throw DataError(name, "top level is not a dict");
  TorchFile out;
  const Value* dict = top.get();
  for (const auto& [k, v] : top->dict) {
    if (k->kind == Value::Kind::kString) out.top_level_keys.push_back(k->s);
    if (k->kind == Value::Kind::kString && k->s == "epoch" && v->kind == Value::Kind::kInt) {
      out.epoch = v->i;
    }
  }
  for (const char* wrap : {"state_dict", "model", "model_state_dict"}) {
    for (const auto& [k, v] : top->dict) {
      if (k->kind == Value::Kind::kString && k->s == wrap && v->kind == Value::Kind::kDict) {
        dict = v.get();
        out.state_key = wrap;
        break;
      }
    }
    if (!out.state_key.empty()) break;
  }
  for (const auto& [k, v] : dict->dict) {
    if (k->kind != Value::Kind::kString) throw DataError(name, "a state-dict key is not a string");
    if (v->kind != Value::Kind::kTensor) {
      throw DataError(name, 0, k->s, "state-dict entry is not a tensor");
    }
    out.state.emplace_back(k->s, v->tensor.contiguous().clone());
  }
  if (out.state.empty()) throw DataError(name, "state dict is empty");
  return out;
}

std::size_t element_size(c10::ScalarType dtype) {
  return c10::elementSize(dtype);
}

std::uint64_t le(const std::string& b, std::size_t pos, int n) {
  std::uint64_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[pos + i]);
  return v;
}

/// LibTorch's zip reader allocates (and clears) a record's uncompressed size as the central
/// directory states it before it inflates anything, so a damaged size in a small file costs
/// gigabytes. Deflate expands at most 1032:1 (and torch.save stores records uncompressed), so
/// a record that claims more than 1032 times the archive is refused first. Entries this walk
/// cannot read are left to LibTorch's own checks.
void check_zip_record_sizes(const std::string& bytes, const std::string& name) {
  const std::size_t n = bytes.size();
  if (n < 22) return;
  std::size_t eocd = std::string::npos;
  for (std::size_t i = n - 22 + 1; i-- > 0 && n - i <= 22 + 65535;)
    if (le(bytes, i, 4) == 0x06054b50u) {
      eocd = i;
      break;
    }
  if (eocd == std::string::npos) return;
  const std::uint64_t entries = le(bytes, eocd + 10, 2);
  std::uint64_t pos = le(bytes, eocd + 16, 4);
  const std::uint64_t limit = 1032 * static_cast<std::uint64_t>(n) + 1024;
  for (std::uint64_t e = 0; e < entries; ++e) {
    if (pos + 46 > n || le(bytes, pos, 4) != 0x02014b50u) return;
    std::uint64_t size = le(bytes, pos + 24, 4);
    const std::uint64_t name_len = le(bytes, pos + 28, 2), extra_len = le(bytes, pos + 30, 2),
                        comment_len = le(bytes, pos + 32, 2);
    if (pos + 46 + name_len + extra_len > n) return;
    const std::string record = bytes.substr(pos + 46, name_len);
    if (size == 0xffffffffu) {  // the size is in the ZIP64 extra field
      for (std::uint64_t x = pos + 46 + name_len; x + 4 <= pos + 46 + name_len + extra_len;) {
        const std::uint64_t id = le(bytes, x, 2), len = le(bytes, x + 2, 2);
        if (id == 1 && len >= 8 && x + 12 <= n) size = le(bytes, x + 4, 8);
        x += 4 + len;
      }
    }
    if (size > limit)
      throw DataError(name, fmt::format("zip archive, record {}: claims {} bytes, more than an "
                                        "archive of {} bytes can hold",
                                        record, size, n));
    pos += 46 + name_len + extra_len + comment_len;
  }
}

TorchFile read_zip(const std::string& bytes, const std::string& name) {
  check_zip_record_sizes(bytes, name);
  std::unique_ptr<caffe2::serialize::PyTorchStreamReader> reader;
  auto stream = std::make_shared<std::istringstream>(bytes);
  try {
    reader = std::make_unique<caffe2::serialize::PyTorchStreamReader>(stream.get());
  } catch (const c10::Error& e) {
    throw DataError(
        name, std::string("not a readable PyTorch zip archive: ") + e.what_without_backtrace());
  }
  // LibTorch's zip reader throws c10::Error on a damaged record: turn it into a DataError.
  const auto has_record = [&](const std::string& record) {
    try {
      return reader->hasRecord(record);
    } catch (const c10::Error& e) {
      throw DataError(name, "zip archive, record " + record + ": " + e.what_without_backtrace());
    }
  };
  if (!has_record("data.pkl")) throw DataError(name, "zip archive has no data.pkl");
  const auto read_record = [&](const std::string& record) {
    try {
      auto [ptr, size] = reader->getRecord(record);
      return std::string(static_cast<const char*>(ptr.get()), size);
    } catch (const c10::Error& e) {
      throw DataError(name, "zip archive, record " + record + ": " + e.what_without_backtrace());
    }
  };
  const std::string pickle = read_record("data.pkl");
  StorageSource source = [&](const std::string& key, c10::ScalarType dtype, std::int64_t numel) {
    const std::string record = "data/" + key;
    if (!has_record(record)) throw DataError(name, "zip archive lacks storage " + record);
    const std::string raw = read_record(record);
    if (numel < 0 || static_cast<std::uint64_t>(numel) > raw.size())
      throw DataError(name, fmt::format("storage {} holds {} bytes, not {} elements", record,
                                        raw.size(), numel));
    const std::size_t need = static_cast<std::size_t>(numel) * element_size(dtype);
    if (raw.size() < need) {
      throw DataError(
          name, fmt::format("storage {} holds {} bytes, {} expected", record, raw.size(), need));
    }
    auto t = torch::empty({numel}, torch::TensorOptions().dtype(dtype));
    std::memcpy(t.data_ptr(), raw.data(), need);
    return t;
  };
  Unpickler u(pickle, 0, name, source);
  TorchFile out = extract_state(u.load(), name);
  out.format = TorchFileFormat::kZip;
  return out;
}

TorchFile read_legacy(const std::string& bytes, const std::string& name) {
  // Storages are created empty while unpickling and filled from the stream afterwards.
  std::map<std::string, torch::Tensor> storages;
  StorageSource source = [&](const std::string& key, c10::ScalarType dtype, std::int64_t numel) {
    // The storage's bytes follow in the file: a count it cannot hold is refused before the
    // tensor is allocated.
    if (numel < 0 || static_cast<std::uint64_t>(numel) > bytes.size() / element_size(dtype))
      throw DataError(name, fmt::format("legacy PyTorch file: storage {} of {} elements is larger "
                                        "than the file ({} bytes)",
                                        key, numel, bytes.size()));
    auto t = torch::empty({numel}, torch::TensorOptions().dtype(dtype));
    storages.emplace(key, t);
    return t;
  };
  std::size_t pos = 15;  // after the magic-number pickle (checked by read_torch_bytes)
  auto next = [&](const char* what) {
    Unpickler u(bytes, pos, name, source);
    ValuePtr v;
    try {
      v = u.load();
    } catch (const DataError& e) {
      throw DataError(name, std::string("legacy PyTorch file, ") + what + ": " + e.what());
    }
    pos = u.position();
    return v;
  };
  const ValuePtr protocol = next("protocol version");
  if (protocol->kind != Value::Kind::kInt || protocol->i != 1001) {
    throw DataError(name, "legacy PyTorch file: protocol version is not 1001");
  }
  const ValuePtr sys_info = next("sys_info");
  for (const auto& [k, v] : sys_info->dict) {
    if (k->s == "little_endian" && v->kind == Value::Kind::kBool && !v->b) {
      throw DataError(name, "legacy PyTorch file written on a big-endian machine");
    }
  }
  const ValuePtr top = next("object");
  const ValuePtr keys = next("storage keys");
  if (keys->kind != Value::Kind::kList) throw DataError(name, "storage keys are not a list");
  for (const auto& key : keys->items) {
    const auto it = storages.find(key->s);
    if (it == storages.end()) throw DataError(name, "storage key " + key->s + " is not used");
    if (bytes.size() - pos < 8) throw DataError(name, "truncated before storage " + key->s);
    std::int64_t numel = 0;
    std::memcpy(&numel, bytes.data() + pos, 8);
    pos += 8;
    torch::Tensor& t = it->second;
    if (numel != t.numel()) {
      throw DataError(name, fmt::format("storage {} has {} elements, the pickle says {}", key->s,
                                        numel, t.numel()));
    }
    const std::size_t n = static_cast<std::size_t>(numel) * element_size(t.scalar_type());
    if (bytes.size() - pos < n) {
      throw DataError(name, fmt::format("truncated in storage {} ({} bytes missing)", key->s,
                                        n - (bytes.size() - pos)));
    }
    std::memcpy(t.data_ptr(), bytes.data() + pos, n);
    pos += n;
  }
  TorchFile out = extract_state(top, name);
  out.format = TorchFileFormat::kLegacy;
  return out;
}

}  // namespace

TorchFile read_torch_bytes(const std::string& bytes, const std::string& name) {
  const ValueArena arena;  // frees self-referencing pickled values when the read ends
  static const std::string kMagic = std::string(
      "\x80\x02\x8a\x0a\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8"
      "\x50\x19",
      14);
  if (bytes.size() >= 4 && bytes.compare(0, 4, "PK\x03\x04") == 0) return read_zip(bytes, name);
  // The legacy stream opens with pickle.dump(0x1950a86a20f9469cfc6c, protocol=2): wider than
  // 64 bits, so it is matched as bytes (PROTO 2, LONG1 of 10 bytes, STOP).
  if (bytes.size() > kMagic.size() && bytes.compare(0, kMagic.size(), kMagic) == 0 &&
      bytes[kMagic.size()] == '.') {
    return read_legacy(bytes, name);
  }
  if (bytes.size() > 262 && bytes.compare(257, 5, "ustar") == 0) {
    throw DataError(name,
                    "a tar-format PyTorch file (torch < 0.4) is not supported: load it "
                    "with an old torch and save it again with torch.save");
  }
  throw DataError(name,
                  "not a PyTorch file: expected a zip archive (torch >= 1.6) or the "
                  "legacy torch.save format (torch 0.4 - 1.5)");
}

TorchFile read_torch_file(const fs::path& file) {
  if (!fs::exists(file)) throw DataError(file.string(), "file does not exist");
  return read_torch_bytes(read_file(file), file.string());
}

}  // namespace calibench::learning
