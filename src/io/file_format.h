// File format detection by content (magic bytes and structure), never by file name.
#pragma once
#include <cstddef>
#include <span>
#include <string>
#include <string_view>

namespace pixood {

enum class FileFormat { Safetensors, PyTorchZip, PyTorchLegacy, Npy, Png, Jpeg, Unknown };

std::string_view format_name(FileFormat format);
FileFormat detect_format(std::span<const std::byte> bytes);
// Maps the file; throws pixood::Error if it cannot be read (missing, a directory, empty).
FileFormat detect_file_format(const std::string& path);

}  // namespace pixood
