// What a `pixood detect --input` names: a video file, a stream URL, a camera device, or else an image / folder.
#pragma once
#include <string>

namespace pixood::video {

enum class SourceKind {
  NotVideo,  // an image or a folder (detect/detect_folder.h)
  File,      // a video file, told by its extension (.mp4, .mkv, .avi, .mov, .webm, .ts, ...)
  Url,       // a stream: scheme://... (rtsp, rtmp, http(s), udp, tcp, srt, file)
  Device,    // a camera: /dev/video*, or any /dev/ path that is a character device
};

SourceKind source_kind(const std::string& input);
inline bool is_video_input(const std::string& input) { return source_kind(input) != SourceKind::NotVideo; }
// The extensions read as video files, for messages: ".mp4, .mkv, ...".
std::string video_extensions_text();

}  // namespace pixood::video
