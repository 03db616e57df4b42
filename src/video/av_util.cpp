#include "video/av_util.h"

extern "C" {
#include <libavutil/log.h>
}

#include <cstdlib>
#include <mutex>
#include <string_view>

namespace pixood::video {

void quiet_ffmpeg_log() {
  static std::once_flag once;
  std::call_once(once, [] {
    const char* env = std::getenv("PIXOOD_FFMPEG_LOG");
    const std::string_view v = env ? env : "";
    av_log_set_level(v == "debug" ? AV_LOG_DEBUG : v == "verbose" ? AV_LOG_VERBOSE : v == "info" ? AV_LOG_INFO
                                                                                                  : AV_LOG_ERROR);
  });
}

}  // namespace pixood::video
