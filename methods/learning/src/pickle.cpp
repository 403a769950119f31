// The unpickler of PyTorch checkpoints (pickle.hpp): protocol 2 opcodes, PyTorch's tensor
// rebuild functions and persistent storage ids.
#include "pickle.hpp"

namespace calibench::learning::pickle {

thread_local std::vector<std::weak_ptr<Value>>* g_values = nullptr;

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

namespace {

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

}  // namespace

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

}  // namespace calibench::learning::pickle
