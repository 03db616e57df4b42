// The ROS 2 camera messages pixood reads and writes, in CDR (robotlog/cdr.h): sensor_msgs/msg/Image and
// sensor_msgs/msg/CompressedImage, with their ros2msg schemas for the logs pixood writes.
//
// Decoding gives a RawImage as io's PNG reader would for the same pixels — rgb8 and bgr8 → 3 channels, rgba8 and
// bgra8 → 4 (alpha dropped later by to_rgb, as for an RGBA PNG), mono8 → 1, mono16 → one 16-bit channel (byte
// order from is_bigendian) — so a frame detects exactly as the same image saved as a PNG. Rows are read `step`
// bytes apart (padding skipped). CompressedImage data is decoded by content (JPEG or PNG). Depth and other
// measurement encodings (16UC1, 32FC1, ...) and formats (compressedDepth) are refused by name.
#pragma once
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "pixood/image.h"

namespace pixood::robotlog {

enum class RosImageKind { Image, Compressed };

inline constexpr std::string_view kImageType = "sensor_msgs/msg/Image";
inline constexpr std::string_view kCompressedImageType = "sensor_msgs/msg/CompressedImage";

// From a schema name ("sensor_msgs/msg/Image"; the ROS 1 spelling "sensor_msgs/Image" too); nullopt otherwise.
std::optional<RosImageKind> ros_image_kind(std::string_view schema_name);
std::string_view ros_type_name(RosImageKind kind);
// The ros2msg schema text (the message definition and those it uses, as rosbag2 embeds them).
std::string_view ros_schema_text(RosImageKind kind);
// The encodings decode_ros_image accepts, for messages: "rgb8, bgr8, rgba8, bgra8, mono8, mono16".
std::string_view supported_encodings_text();

struct RosHeader {  // std_msgs/msg/Header
  int32_t sec = 0;
  uint32_t nanosec = 0;
  std::string frame_id;
};

struct RosImage {
  RosHeader header;
  std::string encoding;  // Image: the encoding; CompressedImage: the format field
  RawImage image;
};

// `what` names the message in errors ("drive.mcap: /camera/image_raw message 3 (log time ...)").
RosImage decode_ros_image(RosImageKind kind, std::span<const std::byte> cdr, const std::string& what);

// sensor_msgs/msg/Image: `data` holds `height` rows of `step` bytes in `encoding`; big_endian is the data's
// is_bigendian flag. The CDR itself is little-endian.
std::vector<std::byte> encode_ros_image(const RosHeader& header, const std::string& encoding, int width, int height,
                                        uint32_t step, bool big_endian, std::span<const std::byte> data);
// A float map [height, width] as encoding 32FC1 (little-endian floats, step 4·width).
std::vector<std::byte> encode_ros_map(const RosHeader& header, int width, int height, std::span<const float> map);
std::vector<std::byte> encode_ros_compressed(const RosHeader& header, const std::string& format,
                                             std::span<const std::byte> data);

}  // namespace pixood::robotlog
