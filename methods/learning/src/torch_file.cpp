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
#include "pickle.hpp"

namespace calibench::learning {

namespace {

using pickle::StorageSource;
using pickle::Unpickler;
using pickle::Value;
using pickle::ValueArena;
using pickle::ValuePtr;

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
