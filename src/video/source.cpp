// Input classification by name only (URL scheme, /dev/ path, extension): content sniffing happens when opening.
#include "video/source.h"

#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <filesystem>
#include <string_view>

namespace pixood::video {

namespace {

constexpr std::array<std::string_view, 16> kExtensions = {".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi",
                                                          ".ts",  ".mts", ".mpg", ".mpeg", ".flv", ".wmv",
                                                          ".h264", ".264", ".hevc", ".y4m"};

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

SourceKind source_kind(const std::string& input) {
  const size_t scheme = input.find("://");
  if (scheme != std::string::npos && scheme > 0 &&
      std::all_of(input.begin(), input.begin() + static_cast<std::ptrdiff_t>(scheme),
                  [](unsigned char c) { return std::isalnum(c) || c == '+' || c == '-' || c == '.'; }))
    return SourceKind::Url;
  if (input.rfind("/dev/video", 0) == 0) return SourceKind::Device;
  if (input.rfind("/dev/", 0) == 0) {
    struct stat st {};
    if (stat(input.c_str(), &st) == 0 && S_ISCHR(st.st_mode)) return SourceKind::Device;
  }
  const std::string ext = lower(std::filesystem::path(input).extension().string());
  if (std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end()) return SourceKind::File;
  return SourceKind::NotVideo;
}

std::string video_extensions_text() {
  std::string s;
  for (std::string_view e : kExtensions) s += (s.empty() ? "" : ", ") + std::string(e);
  return s;
}

}  // namespace pixood::video
