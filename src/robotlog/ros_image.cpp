#include "robotlog/ros_image.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>

#include "core/check.h"
#include "io/image_codecs.h"
#include "robotlog/cdr.h"

namespace pixood::robotlog {

namespace {

// The definitions as ros2msg text: the type's fields, then each type it uses after a line of 80 '='.
constexpr std::string_view kHeaderDeps =
    "================================================================================\n"
    "MSG: std_msgs/Header\n"
    "builtin_interfaces/Time stamp\n"
    "string frame_id\n"
    "\n"
    "================================================================================\n"
    "MSG: builtin_interfaces/Time\n"
    "int32 sec\n"
    "uint32 nanosec\n";

const std::string kImageSchema = std::string(
    "std_msgs/Header header\n"
    "uint32 height\n"
    "uint32 width\n"
    "string encoding\n"
    "uint8 is_bigendian\n"
    "uint32 step\n"
    "uint8[] data\n"
    "\n") + std::string(kHeaderDeps);

const std::string kCompressedSchema = std::string(
    "std_msgs/Header header\n"
    "string format\n"
    "uint8[] data\n"
    "\n") + std::string(kHeaderDeps);

struct Encoding {
  std::string_view name;
  int channels, bytes_per_sample;
  bool swap_rb;
};
constexpr std::array<Encoding, 6> kEncodings = {{{"rgb8", 3, 1, false},
                                                 {"bgr8", 3, 1, true},
                                                 {"rgba8", 4, 1, false},
                                                 {"bgra8", 4, 1, true},
                                                 {"mono8", 1, 1, false},
                                                 {"mono16", 1, 2, false}}};

// Encodings of measurements rather than pictures (sensor_msgs/image_encodings.h's bits + U/S/F + C + channels:
// 16UC1 depth, 32FC1, ...), refused with that reason.
bool is_measurement(std::string_view e) {
  size_t i = 0;
  while (i < e.size() && e[i] >= '0' && e[i] <= '9') ++i;
  return i > 0 && i + 1 < e.size() && (e[i] == 'U' || e[i] == 'S' || e[i] == 'F') && e[i + 1] == 'C';
}

RosHeader read_header(CdrReader& r) {
  RosHeader h;
  h.sec = r.i32("header.stamp.sec");
  h.nanosec = r.u32("header.stamp.nanosec");
  h.frame_id = r.string("header.frame_id");
  return h;
}

void write_header(CdrWriter& w, const RosHeader& h) {
  w.i32(h.sec);
  w.u32(h.nanosec);
  w.string(h.frame_id);
}

RawImage decode_raw(const RosImage& m, uint32_t width, uint32_t height, uint32_t step, bool big_endian,
                    std::span<const std::byte> data, const std::string& what) {
  const auto* enc = std::find_if(kEncodings.begin(), kEncodings.end(),
                                 [&](const Encoding& e) { return e.name == m.encoding; });
  if (enc == kEncodings.end()) {
    if (is_measurement(m.encoding))
      fail("{}: encoding '{}' is a measurement image (depth or other sensor values), not a camera picture; pixood "
           "detects on {}", what, m.encoding, supported_encodings_text());
    fail("{}: image encoding '{}' is not supported (pixood reads {})", what, m.encoding, supported_encodings_text());
  }
  check_image_size(width, height, what);
  const uint64_t row = uint64_t{width} * static_cast<uint64_t>(enc->channels * enc->bytes_per_sample);
  PIXOOD_CHECK(step >= row, "{}: step {} is less than a {} row of {} pixels ({} bytes)", what, step, m.encoding, width,
               row);
  PIXOOD_CHECK(data.size() == uint64_t{step} * height,
               "{}: {} data bytes for {} rows of step {} (a {}x{} {} image needs {})", what, data.size(), height,
               step, width, height, m.encoding, uint64_t{step} * height);
  RawImage img;
  img.width = static_cast<int>(width);
  img.height = static_cast<int>(height);
  img.channels = enc->channels;
  img.bit_depth = 8 * enc->bytes_per_sample;
  const auto c = static_cast<size_t>(enc->channels);
  img.samples.resize(size_t{width} * height * c);
  const auto* src = reinterpret_cast<const uint8_t*>(data.data());
  for (size_t y = 0; y < height; ++y) {
    const uint8_t* in = src + y * step;
    uint16_t* out = img.samples.data() + y * width * c;
    if (enc->bytes_per_sample == 2) {
      for (size_t x = 0; x < width; ++x)
        out[x] = big_endian ? static_cast<uint16_t>((in[2 * x] << 8) | in[2 * x + 1])
                            : static_cast<uint16_t>(in[2 * x] | (in[2 * x + 1] << 8));
      continue;
    }
    for (size_t i = 0; i < width * c; ++i) out[i] = in[i];
    if (enc->swap_rb)
      for (size_t x = 0; x < width; ++x) std::swap(out[x * c], out[x * c + 2]);
  }
  return img;
}

}  // namespace

std::optional<RosImageKind> ros_image_kind(std::string_view name) {
  if (name == kImageType || name == "sensor_msgs/Image") return RosImageKind::Image;
  if (name == kCompressedImageType || name == "sensor_msgs/CompressedImage") return RosImageKind::Compressed;
  return std::nullopt;
}

std::string_view ros_type_name(RosImageKind k) { return k == RosImageKind::Image ? kImageType : kCompressedImageType; }

std::string_view ros_schema_text(RosImageKind k) {
  return k == RosImageKind::Image ? kImageSchema : kCompressedSchema;
}

std::string_view supported_encodings_text() { return "rgb8, bgr8, rgba8, bgra8, mono8, mono16"; }

RosImage decode_ros_image(RosImageKind kind, std::span<const std::byte> cdr, const std::string& what) {
  CdrReader r(cdr, what);
  RosImage m;
  m.header = read_header(r);
  if (kind == RosImageKind::Image) {
    const uint32_t height = r.u32("height");
    const uint32_t width = r.u32("width");
    m.encoding = r.string("encoding");
    const uint8_t big_endian = r.u8("is_bigendian");
    const uint32_t step = r.u32("step");
    const std::span<const std::byte> data = r.byte_sequence("data");
    m.image = decode_raw(m, width, height, step, big_endian != 0, data, what);
    return m;
  }
  m.encoding = r.string("format");
  const std::span<const std::byte> data = r.byte_sequence("data");
  std::string lower = m.encoding;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char ch) { return std::tolower(ch); });
  if (lower.find("compresseddepth") != std::string::npos)
    fail("{}: format '{}' is a compressed depth image, not a camera picture; pixood detects on JPEG and PNG camera "
         "images", what, m.encoding);
  const bool named = lower.empty() || lower.find("jpeg") != std::string::npos ||
                     lower.find("jpg") != std::string::npos || lower.find("png") != std::string::npos;
  PIXOOD_CHECK(named, "{}: compressed image format '{}' is not supported (pixood reads jpeg and png)", what,
               m.encoding);
  const std::span<const uint8_t> bytes(reinterpret_cast<const uint8_t*>(data.data()), data.size());
  m.image = decode_image(bytes, what);
  return m;
}

std::vector<std::byte> encode_ros_image(const RosHeader& header, const std::string& encoding, int width, int height,
                                        uint32_t step, bool big_endian, std::span<const std::byte> data) {
  PIXOOD_CHECK(width > 0 && height > 0 && data.size() == uint64_t{step} * static_cast<uint64_t>(height),
               "sensor_msgs/Image: {} bytes for {} rows of step {}", data.size(), height, step);
  CdrWriter w;
  write_header(w, header);
  w.u32(static_cast<uint32_t>(height));
  w.u32(static_cast<uint32_t>(width));
  w.string(encoding);
  w.u8(big_endian ? 1 : 0);
  w.u32(step);
  w.byte_sequence(data);
  return w.take();
}

std::vector<std::byte> encode_ros_map(const RosHeader& header, int width, int height, std::span<const float> map) {
  PIXOOD_CHECK(width > 0 && height > 0 && map.size() == static_cast<size_t>(width) * static_cast<size_t>(height),
               "32FC1 map: {} values for {}x{}", map.size(), width, height);
  CdrWriter w;
  write_header(w, header);
  w.u32(static_cast<uint32_t>(height));
  w.u32(static_cast<uint32_t>(width));
  w.string("32FC1");
  w.u8(std::endian::native == std::endian::big ? 1 : 0);
  w.u32(static_cast<uint32_t>(width) * 4);
  std::byte* out = w.reserve_byte_sequence(map.size_bytes());
  std::memcpy(out, map.data(), map.size_bytes());
  return w.take();
}

std::vector<std::byte> encode_ros_compressed(const RosHeader& header, const std::string& format,
                                             std::span<const std::byte> data) {
  CdrWriter w;
  write_header(w, header);
  w.string(format);
  w.byte_sequence(data);
  return w.take();
}

}  // namespace pixood::robotlog
