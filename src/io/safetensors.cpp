// safetensors: header validation as strict as the official Rust loader, borrowed tensors, byte-exact writer.
#include "io/safetensors.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/check.h"
#include "core/limits.h"
#include "io/atomic_file.h"
#include "io/file_format.h"
#include "io/json_file.h"
#include "io/mapped_file.h"

namespace pixood {

namespace {

using nlohmann::json;

constexpr int kMaxJsonDepth = 8;

struct Entry {
  std::string key;
  DType dtype;
  Shape shape;
  uint64_t begin;
  uint64_t end;
};

uint64_t read_u64_le(const std::byte* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<uint8_t>(p[i]);
  return v;
}

uint64_t json_uint(const json& v, const std::string& file, const std::string& key, const char* what) {
  PIXOOD_CHECK(v.is_number_integer(), "safetensors file '{}': tensor '{}': {} holds {}, not an integer", file, key,
               what, v.dump());
  PIXOOD_CHECK(v.is_number_unsigned(), "safetensors file '{}': tensor '{}': {} holds the negative value {}", file, key,
               what, v.dump());
  return v.get<uint64_t>();
}

Entry parse_entry(const std::string& key, const json& info, const std::string& file) {
  PIXOOD_CHECK(info.is_object(), "safetensors file '{}': tensor '{}': header entry is not an object", file, key);
  Entry e{key, DType::F32, {}, 0, 0};
  const auto dt = info.find("dtype");
  PIXOOD_CHECK(dt != info.end() && dt->is_string(), "safetensors file '{}': tensor '{}': no string \"dtype\"", file,
               key);
  const auto dtype = dtype_from_name(dt->get_ref<const std::string&>());
  PIXOOD_CHECK(dtype.has_value(),
               "safetensors file '{}': tensor '{}': unknown or unsupported dtype '{}' (supported: F64 F32 F16 BF16 "
               "I64 I32 I16 I8 U16 U8 BOOL)",
               file, key, dt->get_ref<const std::string&>());
  e.dtype = *dtype;

  const auto shape = info.find("shape");
  PIXOOD_CHECK(shape != info.end() && shape->is_array(), "safetensors file '{}': tensor '{}': \"shape\" is not a list",
               file, key);
  PIXOOD_CHECK(within_limit(Limit::Rank, shape->size()), "safetensors file '{}': tensor '{}' has {} dimensions ({})",
               file, key, shape->size(), limit_note(Limit::Rank));
  uint64_t numel = 1;
  for (const json& d : *shape) {
    const uint64_t dim = json_uint(d, file, key, "shape");
    PIXOOD_CHECK(dim <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max()),
                 "safetensors file '{}': tensor '{}': dimension {} is too large", file, key, dim);
    PIXOOD_CHECK(dim == 0 || numel <= std::numeric_limits<uint64_t>::max() / dim,
                 "safetensors file '{}': tensor '{}': shape {} overflows", file, key, shape->dump());
    numel *= dim;
    e.shape.push_back(static_cast<int64_t>(dim));
  }
  PIXOOD_CHECK(numel <= std::numeric_limits<uint64_t>::max() / dtype_size(e.dtype),
               "safetensors file '{}': tensor '{}': shape {} overflows", file, key, shape->dump());
  PIXOOD_CHECK(within_limit(Limit::TensorBytes, numel * dtype_size(e.dtype)),
               "safetensors file '{}': tensor '{}': {} {} is {} bytes ({})", file, key, dtype_name(e.dtype),
               shape->dump(), numel * dtype_size(e.dtype), limit_note(Limit::TensorBytes));

  const auto offsets = info.find("data_offsets");
  PIXOOD_CHECK(offsets != info.end() && offsets->is_array() && offsets->size() == 2,
               "safetensors file '{}': tensor '{}': \"data_offsets\" is not a list of 2 integers", file, key);
  e.begin = json_uint((*offsets)[0], file, key, "data_offsets");
  e.end = json_uint((*offsets)[1], file, key, "data_offsets");
  PIXOOD_CHECK(e.end >= e.begin, "safetensors file '{}': tensor '{}': data_offsets [{}, {}] end before they begin",
               file, key, e.begin, e.end);
  const uint64_t nbytes = numel * dtype_size(e.dtype);
  PIXOOD_CHECK(e.end - e.begin == nbytes,
               "safetensors file '{}': tensor '{}': data_offsets [{}, {}] span {} bytes but {} {} needs {}", file, key,
               e.begin, e.end, e.end - e.begin, dtype_name(e.dtype), shape_str(e.shape), nbytes);
  return e;
}

std::map<std::string, std::string> parse_metadata(const json& m, const std::string& file) {
  std::map<std::string, std::string> out;
  if (m.is_null()) return out;
  PIXOOD_CHECK(m.is_object(), "safetensors file '{}': \"__metadata__\" is not an object", file);
  for (const auto& [k, v] : m.items()) {
    PIXOOD_CHECK(v.is_string(), "safetensors file '{}': metadata value for key '{}' is not a string: {}", file, k,
                 v.dump());
    out.emplace(k, v.get<std::string>());
  }
  return out;
}

// The order the official writer uses: its Dtype enum, declared by increasing alignment, sorted descending.
int write_rank(DType d) {
  switch (d) {
    case DType::Bool: return 0;
    case DType::U8: return 1;
    case DType::I8: return 2;
    case DType::I16: return 3;
    case DType::U16: return 4;
    case DType::F16: return 5;
    case DType::BF16: return 6;
    case DType::I32: return 7;
    case DType::F32: return 8;
    case DType::F64: return 9;
    case DType::I64: return 10;
  }
  return 0;
}

}  // namespace

SafetensorsFile parse_safetensors(std::span<const std::byte> bytes, std::shared_ptr<const void> keep_alive,
                                  const std::string& name) {
  PIXOOD_CHECK(bytes.size() >= 8, "safetensors file '{}': {} bytes is too short for the 8-byte header length", name,
               bytes.size());
  // Another format's magic reads as a huge header length: name the format instead.
  const FileFormat format = detect_format(bytes);
  PIXOOD_CHECK(format == FileFormat::Unknown || format == FileFormat::Safetensors,
               "'{}' is a {} file, not a safetensors file", name, format_name(format));
  const uint64_t n = read_u64_le(bytes.data());
  PIXOOD_CHECK(within_limit(Limit::HeaderBytes, n), "safetensors file '{}': header length {} is too large ({})", name,
               n, limit_note(Limit::HeaderBytes));
  PIXOOD_CHECK(n <= bytes.size() - 8,
               "safetensors file '{}': truncated or corrupt: header length {} is larger than the {} bytes that follow",
               name, n, bytes.size() - 8);
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()) + 8, static_cast<size_t>(n));
  PIXOOD_CHECK(!text.empty() && text.front() == '{', "safetensors file '{}': header does not start with '{{'", name);
  // Duplicate keys are refused: a file whose meaning depends on the reader is no file.
  const json header = parse_json(text, fmt::format("safetensors file '{}': header", name), kMaxJsonDepth);
  PIXOOD_CHECK(header.is_object(), "safetensors file '{}': header is not a JSON object", name);

  SafetensorsFile out;
  std::vector<Entry> entries;
  for (const auto& [key, info] : header.items()) {
    if (key == "__metadata__") {
      out.metadata = parse_metadata(info, name);
    } else {
      entries.push_back(parse_entry(key, info, name));
    }
  }

  const std::byte* data = bytes.data() + 8 + n;
  const uint64_t data_size = bytes.size() - 8 - n;
  for (const Entry& e : entries) {
    PIXOOD_CHECK(e.end <= data_size,
                 "safetensors file '{}': truncated or corrupt: tensor '{}': data_offsets [{}, {}] run past the end of "
                 "the {}-byte data section",
                 name, e.key, e.begin, e.end, data_size);
  }
  // The official loader requires the tensors to tile the data section exactly: no overlap, no hole, nothing after.
  std::vector<const Entry*> by_offset;
  for (const Entry& e : entries) by_offset.push_back(&e);
  std::sort(by_offset.begin(), by_offset.end(), [](const Entry* a, const Entry* b) {
    return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
  });
  uint64_t expected = 0;
  const Entry* prev = nullptr;
  for (const Entry* e : by_offset) {
    PIXOOD_CHECK(e->begin >= expected, "safetensors file '{}': tensor '{}' (bytes {}..{}) overlaps tensor '{}'", name,
                 e->key, e->begin, e->end, prev ? prev->key : "");
    PIXOOD_CHECK(e->begin == expected,
                 "safetensors file '{}': hole of {} bytes before tensor '{}' (the format allows no gaps)", name,
                 e->begin - expected, e->key);
    expected = e->end;
    prev = e;
  }
  PIXOOD_CHECK(expected == data_size, "safetensors file '{}': {} bytes after the last tensor are not part of any tensor",
               name, data_size - expected);

  for (const Entry& e : entries) {
    const std::byte* p = data + e.begin;
    if (reinterpret_cast<uintptr_t>(p) % dtype_size(e.dtype) == 0) {
      out.tensors.emplace(e.key, Tensor::borrow(e.dtype, e.shape, p, keep_alive));
    } else {
      Tensor t = Tensor::zeros(e.dtype, e.shape);
      std::memcpy(t.mutable_data(), p, t.nbytes());
      out.tensors.emplace(e.key, std::move(t));
    }
  }
  return out;
}

SafetensorsFile read_safetensors(const std::string& path) {
  auto file = MappedFile::open(path);
  const auto bytes = file->bytes();
  return parse_safetensors(bytes, std::move(file), path);
}

void write_safetensors(const std::string& path, const TensorMap& tensors,
                       const std::map<std::string, std::string>& metadata) {
  std::vector<std::pair<const std::string*, const Tensor*>> order;
  for (const auto& [key, t] : tensors) {
    PIXOOD_CHECK(key != "__metadata__", "cannot write '{}': '__metadata__' is reserved and cannot name a tensor", path);
    PIXOOD_CHECK(t.data() != nullptr, "cannot write '{}': tensor '{}' holds no data", path, key);
    order.emplace_back(&key, &t);
  }
  // TensorMap is already ordered by name (bytewise, like Rust's str ordering), so a stable sort keeps that tie-break.
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& a, const auto& b) { return write_rank(a.second->dtype()) > write_rank(b.second->dtype()); });

  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!metadata.empty()) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (const auto& [k, v] : metadata) m[k] = v;
    header["__metadata__"] = std::move(m);
  }
  uint64_t offset = 0;
  for (const auto& [key, t] : order) {
    nlohmann::ordered_json info;
    info["dtype"] = dtype_name(t->dtype());
    info["shape"] = t->shape();
    info["data_offsets"] = {offset, offset + t->nbytes()};
    offset += t->nbytes();
    header[*key] = std::move(info);
  }
  std::string text;
  try {
    text = header.dump();
  } catch (const nlohmann::json::exception& e) {
    fail("cannot write '{}': a tensor name or metadata string is not valid UTF-8 ({})", path, e.what());
  }
  text.append((8 - text.size() % 8) % 8, ' ');

  unsigned char len[8];
  for (int i = 0; i < 8; ++i) len[i] = static_cast<unsigned char>(static_cast<uint64_t>(text.size()) >> (8 * i));
  AtomicFile out(path);
  out.write(len, sizeof(len));
  out.write(text.data(), text.size());
  for (const auto& [key, t] : order) out.write(t->data(), t->nbytes());
  out.commit();
}

}  // namespace pixood
