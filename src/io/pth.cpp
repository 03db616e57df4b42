// torch.save zip reader: data.pkl through the restricted unpickler, tensors resolved against data/<key> storages.
#include "io/pth.h"

#include <cstring>
#include <map>
#include <memory>

#include "core/check.h"
#include "core/limits.h"
#include "io/file_format.h"
#include "io/mapped_file.h"
#include "io/pickle.h"
#include "io/text_util.h"
#include "io/zip_archive.h"

namespace pixood {

namespace {

// Strided views are copied; with stride 0 (an expanded tensor) a copy can be far larger than the file. Copies may
// total the archive's size plus this much, so that a tiny crafted file cannot demand gigabytes.
constexpr uint64_t kMaxExpansionBytes = uint64_t{64} << 20;

struct Storage {
  std::shared_ptr<Tensor> bytes;  // U8, owned and 64-byte aligned
  DType dtype;
};

class Checkpoint {
 public:
  Checkpoint(ZipArchive zip, std::string prefix, const std::string& name, uint64_t archive_bytes)
      : zip_(std::move(zip)), prefix_(std::move(prefix)), name_(name), copy_budget_(archive_bytes + kMaxExpansionBytes) {}

  Tensor resolve(const std::string& key, const TensorRef& ref);

 private:
  const Storage& storage(const std::string& key, const TensorRef& ref);

  ZipArchive zip_;
  std::string prefix_;
  const std::string& name_;
  std::map<std::string, Storage> storages_;
  uint64_t copy_budget_;
};

const Storage& Checkpoint::storage(const std::string& key, const TensorRef& ref) {
  auto it = storages_.find(ref.storage_key);
  if (it != storages_.end()) {
    PIXOOD_CHECK(it->second.dtype == ref.dtype,
                 "checkpoint '{}': tensor '{}' views storage '{}' as {} but another tensor views it as {}", name_, key,
                 printable(ref.storage_key), dtype_name(ref.dtype), dtype_name(it->second.dtype));
    return it->second;
  }
  const std::string entry = prefix_ + "/data/" + ref.storage_key;
  PIXOOD_CHECK(zip_.contains(entry), "checkpoint '{}': tensor '{}' needs storage '{}', but the archive has no '{}'",
               name_, key, printable(ref.storage_key), printable(entry));
  uint64_t want = 0;
  PIXOOD_CHECK(!__builtin_mul_overflow(static_cast<uint64_t>(ref.storage_numel), dtype_size(ref.dtype), &want),
               "checkpoint '{}': storage '{}' size overflows", name_, printable(ref.storage_key));
  PIXOOD_CHECK(within_limit(Limit::TensorBytes, want), "checkpoint '{}': storage '{}' is {} bytes ({})", name_,
               printable(ref.storage_key), want, limit_note(Limit::TensorBytes));
  const uint64_t have = zip_.entry_size(entry);
  PIXOOD_CHECK(have == want, "checkpoint '{}': storage '{}' should hold {} {} elements ({} bytes) but has {} bytes",
               name_, printable(ref.storage_key), ref.storage_numel, dtype_name(ref.dtype), want, have);
  auto buffer = std::make_shared<Tensor>(Tensor::zeros(DType::U8, {static_cast<int64_t>(have)}));
  zip_.read_into(entry, {static_cast<std::byte*>(buffer->mutable_data()), static_cast<size_t>(have)});
  return storages_.emplace(ref.storage_key, Storage{std::move(buffer), ref.dtype}).first->second;
}

Tensor Checkpoint::resolve(const std::string& key, const TensorRef& ref) {
  const Storage& st = storage(key, ref);
  const size_t esize = dtype_size(ref.dtype);
  // The highest element index the view touches must lie inside the storage.
  int64_t numel = 1;
  uint64_t last = static_cast<uint64_t>(ref.storage_offset);
  bool overflow = false;
  for (size_t d = 0; d < ref.size.size(); ++d) {
    overflow |= __builtin_mul_overflow(numel, ref.size[d], &numel);
    if (ref.size[d] > 0) {
      uint64_t span = 0;
      overflow |= __builtin_mul_overflow(static_cast<uint64_t>(ref.size[d] - 1), static_cast<uint64_t>(ref.stride[d]),
                                         &span);
      overflow |= __builtin_add_overflow(last, span, &last);
    }
  }
  PIXOOD_CHECK(!overflow, "checkpoint '{}': tensor '{}': size {} with stride {} overflows", name_, key,
               shape_str(ref.size), shape_str(ref.stride));
  if (numel == 0) return Tensor::zeros(ref.dtype, ref.size);
  PIXOOD_CHECK(last < static_cast<uint64_t>(ref.storage_numel),
               "checkpoint '{}': tensor '{}' (offset {}, size {}, stride {}) reaches element {} of storage '{}', which "
               "holds {}",
               name_, key, ref.storage_offset, shape_str(ref.size), shape_str(ref.stride), last,
               printable(ref.storage_key), ref.storage_numel);

  const std::byte* base = static_cast<const std::byte*>(st.bytes->data());
  bool contiguous = true;
  int64_t expect = 1;
  for (size_t d = ref.size.size(); d-- > 0;) {
    if (ref.size[d] != 1 && ref.stride[d] != expect) contiguous = false;
    expect *= ref.size[d];
  }
  if (contiguous) {
    return Tensor::borrow(ref.dtype, ref.size, base + static_cast<size_t>(ref.storage_offset) * esize, st.bytes);
  }
  // Strided view: gather element by element in row-major order. Strides of size-1 dims are never used and were not
  // bounds-checked, so they are zeroed; the others are below the storage size, so the index arithmetic cannot overflow.
  std::vector<int64_t> stride = ref.stride;
  for (size_t d = 0; d < stride.size(); ++d) {
    if (ref.size[d] == 1) stride[d] = 0;
  }
  uint64_t copy_bytes = 0;
  PIXOOD_CHECK(!__builtin_mul_overflow(static_cast<uint64_t>(numel), esize, &copy_bytes) && copy_bytes <= copy_budget_,
               "checkpoint '{}': tensor '{}' (size {}, stride {}) would expand to {} bytes, more than the {} left for "
               "copies of strided tensors",
               name_, key, shape_str(ref.size), shape_str(ref.stride), copy_bytes, copy_budget_);
  copy_budget_ -= copy_bytes;
  Tensor out = Tensor::zeros(ref.dtype, ref.size);
  auto* dst = static_cast<std::byte*>(out.mutable_data());
  const size_t rank = ref.size.size();
  std::vector<int64_t> index(rank, 0);
  int64_t src = ref.storage_offset;
  for (int64_t n = 0; n < numel; ++n) {
    std::memcpy(dst + static_cast<size_t>(n) * esize, base + static_cast<size_t>(src) * esize, esize);
    for (size_t d = rank; d-- > 0;) {
      src += stride[d];
      if (++index[d] < ref.size[d]) break;
      src -= stride[d] * ref.size[d];
      index[d] = 0;
    }
  }
  return out;
}

std::string with_article(std::string_view kind) {
  if (kind == "None") return "None";
  return (kind == "int" ? "an " : "a ") + std::string(kind);
}

bool all_tensors(const PickleValue& dict) {
  for (const auto& [k, v] : dict.entries) {
    if (v->kind != PickleValue::Kind::Tensor) return false;
  }
  return true;
}

const PickleValue& select_state_dict(const PickleValue& root, const std::string& name) {
  PIXOOD_CHECK(root.kind == PickleValue::Kind::Dict, "checkpoint '{}' holds {}, not a dict of tensors", name,
               with_article(kind_name(root.kind)));
  if (all_tensors(root)) return root;
  for (const char* key : {"model", "state_dict", "teacher"}) {
    const PickleValue* v = root.find(key);
    if (v != nullptr && v->kind == PickleValue::Kind::Dict) return *v;
  }
  return root;
}

std::string key_text(const PickleValue& k) {
  return k.kind == PickleValue::Kind::Str ? "'" + printable(k.s) + "'" : fmt::format("({})", kind_name(k.kind));
}

std::string find_archive_prefix(const ZipArchive& zip, const std::string& name) {
  std::string prefix;
  int found = 0;
  for (const std::string& entry : zip.entry_names()) {
    const size_t slash = entry.find('/');
    if (slash == std::string::npos || slash == 0 || entry.compare(slash, std::string::npos, "/data.pkl") != 0) {
      continue;
    }
    prefix = entry.substr(0, slash);
    ++found;
  }
  PIXOOD_CHECK(found == 1, "checkpoint '{}': {} (a torch.save zip has exactly one <archive>/data.pkl)", name,
               found == 0 ? "no <archive>/data.pkl entry" : "several <archive>/data.pkl entries");
  return prefix;
}

}  // namespace

TensorMap parse_pth(std::span<const std::byte> bytes, const std::string& name) {
  const FileFormat format = detect_format(bytes);
  PIXOOD_CHECK(format != FileFormat::PyTorchLegacy,
               "checkpoint '{}' uses the legacy (pre-1.6) torch.save format, which pixood does not read; re-save it "
               "with a recent PyTorch: torch.save(torch.load(path), new_path)",
               name);
  PIXOOD_CHECK(bytes.size() >= 4 && std::memcmp(bytes.data(), "PK\x03\x04", 4) == 0,
               "'{}' is not a PyTorch zip checkpoint (its content looks like: {})", name, format_name(format));
  ZipArchive zip = ZipArchive::open_memory(bytes, name);
  const std::string prefix = find_archive_prefix(zip, name);
  PIXOOD_CHECK(!zip.contains(prefix + "/constants.pkl"),
               "checkpoint '{}' is a TorchScript archive (torch.jit.save); save the model's state_dict() with "
               "torch.save instead",
               name);
  if (zip.contains(prefix + "/byteorder")) {
    const auto order = zip.read(prefix + "/byteorder", 16);
    const std::string_view s(reinterpret_cast<const char*>(order.data()), order.size());
    PIXOOD_CHECK(s == "little", "checkpoint '{}' was saved with byte order '{}'; only little-endian is supported",
                 name, printable(s));
  }
  if (zip.contains(prefix + "/version")) {
    const auto v = zip.read(prefix + "/version", 16);
    std::string_view s(reinterpret_cast<const char*>(v.data()), v.size());
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.remove_suffix(1);
    bool numeric = !s.empty();
    for (char c : s) numeric = numeric && c >= '0' && c <= '9';
    PIXOOD_CHECK(numeric, "checkpoint '{}': '{}/version' holds '{}', not a version number", name, printable(prefix),
                 printable(s));
  }
  // A state_dict pickle is ~100 bytes per tensor: the header limit is far beyond any real checkpoint's.
  const uint64_t pickle_size = zip.entry_size(prefix + "/data.pkl");
  PIXOOD_CHECK(within_limit(Limit::HeaderBytes, pickle_size), "checkpoint '{}': '{}/data.pkl' is {} bytes ({})", name,
               printable(prefix), pickle_size, limit_note(Limit::HeaderBytes));
  const auto pickle_bytes = zip.read(prefix + "/data.pkl", pickle_size);
  const PickleValue::Ptr root = unpickle(pickle_bytes, name + ":" + prefix + "/data.pkl");
  const PickleValue& dict = select_state_dict(*root, name);

  TensorMap out;
  Checkpoint ckpt(std::move(zip), prefix, name, bytes.size());
  for (const auto& [k, v] : dict.entries) {
    PIXOOD_CHECK(k->kind == PickleValue::Kind::Str, "checkpoint '{}': state dict key {} is not a string", name,
                 key_text(*k));
    PIXOOD_CHECK(v->kind == PickleValue::Kind::Tensor,
                 "checkpoint '{}': entry '{}' is {}, not a tensor (the state dict must hold only tensors)", name,
                 printable(k->s), with_article(kind_name(v->kind)));
    out.emplace(k->s, ckpt.resolve(k->s, v->tensor));
  }
  return out;
}

TensorMap read_pth(const std::string& path) {
  const auto file = MappedFile::open(path);
  return parse_pth(file->bytes(), path);
}

}  // namespace pixood
