// Content sniffing for every format pixood reads.
#include "io/file_format.h"

#include <cstring>

#include "io/mapped_file.h"
#include "io/zip_archive.h"
#include "pixood/error.h"

namespace pixood {

namespace {

bool starts_with(std::span<const std::byte> bytes, std::string_view magic) {
  return bytes.size() >= magic.size() && std::memcmp(bytes.data(), magic.data(), magic.size()) == 0;
}

uint8_t byte_at(std::span<const std::byte> bytes, size_t i) { return static_cast<uint8_t>(bytes[i]); }

// u64 LE header length, then a JSON object that ends (before padding spaces) with '}'.
bool looks_like_safetensors(std::span<const std::byte> bytes) {
  if (bytes.size() < 10) return false;
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | byte_at(bytes, static_cast<size_t>(i));
  if (n < 2 || n > bytes.size() - 8 || byte_at(bytes, 8) != '{') return false;
  size_t end = 8 + static_cast<size_t>(n);
  while (end > 9 && byte_at(bytes, end - 1) == ' ') --end;
  return byte_at(bytes, end - 1) == '}';
}

// torch.save's zip layout: one top-level folder holding data.pkl.
bool looks_like_torch_zip(std::span<const std::byte> bytes) {
  if (!starts_with(bytes, std::string_view("PK\x03\x04", 4))) return false;
  try {
    const ZipArchive zip = ZipArchive::open_memory(bytes, "");
    for (const std::string& name : zip.entry_names()) {
      const size_t slash = name.find('/');
      if (slash != std::string::npos && slash > 0 && name.compare(slash, std::string::npos, "/data.pkl") == 0) {
        return true;
      }
    }
  } catch (const Error&) {
  }
  return false;
}

// Pre-1.6 torch.save starts with a pickled magic number: PROTO 2, LONG1 of 10 bytes 0x1950a86a20f9469cfc6c.
bool looks_like_torch_legacy(std::span<const std::byte> bytes) {
  static constexpr unsigned char kMagic[] = {0x80, 0x02, 0x8a, 0x0a, 0x6c, 0xfc, 0x9c,
                                             0x46, 0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19};
  return bytes.size() >= sizeof(kMagic) && std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) == 0;
}

}  // namespace

std::string_view format_name(FileFormat format) {
  switch (format) {
    case FileFormat::Safetensors: return "safetensors";
    case FileFormat::PyTorchZip: return "PyTorch zip checkpoint";
    case FileFormat::PyTorchLegacy: return "legacy PyTorch checkpoint";
    case FileFormat::Npy: return "NumPy .npy";
    case FileFormat::Png: return "PNG";
    case FileFormat::Jpeg: return "JPEG";
    case FileFormat::Unknown: return "unknown";
  }
  return "unknown";
}

FileFormat detect_format(std::span<const std::byte> bytes) {
  if (starts_with(bytes, "\x93NUMPY")) return FileFormat::Npy;
  if (starts_with(bytes, "\x89PNG\r\n\x1a\n")) return FileFormat::Png;
  if (starts_with(bytes, "\xff\xd8\xff")) return FileFormat::Jpeg;
  if (looks_like_torch_legacy(bytes)) return FileFormat::PyTorchLegacy;
  if (looks_like_torch_zip(bytes)) return FileFormat::PyTorchZip;
  if (looks_like_safetensors(bytes)) return FileFormat::Safetensors;
  return FileFormat::Unknown;
}

FileFormat detect_file_format(const std::string& path) { return detect_format(MappedFile::open(path)->bytes()); }

}  // namespace pixood
