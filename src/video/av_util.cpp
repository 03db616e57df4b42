#include "video/av_util.h"

extern "C" {
#include <libavutil/log.h>
}

#include <cstdarg>
#include <cstdlib>
#include <deque>
#include <mutex>
#include <string_view>

namespace pixood::video {

namespace {

std::mutex g_log_mutex;
std::deque<std::string> g_log_lines;  // FFmpeg's latest error lines, newest last
constexpr size_t kKeptLines = 3;

extern "C" void keep_errors(void* ctx, int level, const char* fmt, va_list args) {
  if (level > AV_LOG_ERROR) return;
  char line[512];
  int prefix = 0;  // no "[mov,mp4,... @ 0x55...]": the message names the file
  va_list copy;
  va_copy(copy, args);
  av_log_format_line2(ctx, level, fmt, copy, line, sizeof line, &prefix);
  va_end(copy);
  std::string text(line);
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  if (text.empty()) return;
  std::lock_guard<std::mutex> lock(g_log_mutex);
  if (!g_log_lines.empty() && g_log_lines.back() == text) return;
  g_log_lines.push_back(std::move(text));
  if (g_log_lines.size() > kKeptLines) g_log_lines.pop_front();
}

}  // namespace

void quiet_ffmpeg_log() {
  static std::once_flag once;
  std::call_once(once, [] {
    const char* env = std::getenv("PIXOOD_FFMPEG_LOG");
    const std::string_view v = env ? env : "";
    if (v.empty()) {
      av_log_set_callback(keep_errors);
      return;
    }
    av_log_set_level(v == "debug" ? AV_LOG_DEBUG : v == "verbose" ? AV_LOG_VERBOSE : v == "info" ? AV_LOG_INFO
                                                                                                  : AV_LOG_ERROR);
  });
}

std::string ffmpeg_detail() {
  std::lock_guard<std::mutex> lock(g_log_mutex);
  if (g_log_lines.empty()) return {};
  std::string s = "; FFmpeg: ";
  for (size_t i = 0; i < g_log_lines.size(); ++i) s += (i ? "; " : "") + g_log_lines[i];
  g_log_lines.clear();
  return s;
}

}  // namespace pixood::video
