// ROS 2 logs from Python (docs/robot-logs.md): Session.detect_mcap, robotlog::detect_mcap as a StreamFrames iterator
// (stream_run.h) of (log time in ns, topic, Detection), and McapWriter, robotlog::McapWriter with the
// sensor_msgs/msg/Image and CompressedImage messages pixood writes.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <fmt/format.h>

#include <cstring>
#include <map>

#include "bindings.h"
#include "robotlog/detect_mcap.h"
#include "robotlog/mcap_writer.h"
#include "robotlog/ros_image.h"
#include "stream_run.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace pixood::py {

namespace {

struct McapItem {
  uint64_t log_time;
  std::string topic;
  std::shared_ptr<Detection> d;
};
using McapFrames = StreamFrames<McapItem, robotlog::McapDetectResult>;

// A time bound as --start / --end take it: None (the log's own), a str (every digit kept), or seconds as a number.
std::string time_text(const nb::object& v, const char* name) {
  if (v.is_none()) return "";
  if (nb::isinstance<nb::str>(v)) return nb::cast<std::string>(v);
  if (nb::isinstance<nb::int_>(v) || nb::isinstance<nb::float_>(v)) {
    const double s = nb::cast<double>(v);
    if (!(s >= 0)) throw ArgumentError(fmt::format("{}: {} is not a time of 0 s or later", name, s));
    return fmt::format("{:.9f}", s);
  }
  throw ArgumentError(fmt::format("{}: a time is None, a str or a number of seconds", name));
}

std::vector<std::string> topic_list(const nb::object& topic) {
  if (nb::isinstance<nb::str>(topic)) return {nb::cast<std::string>(topic)};
  std::vector<std::string> out;
  try {
    out = nb::cast<std::vector<std::string>>(topic);
  } catch (const nb::cast_error&) {
    throw ArgumentError("topic: a topic name or a list of them");
  }
  if (out.empty()) throw ArgumentError("topic: at least one topic");
  return out;
}

struct PyMcapWriter {
  std::optional<robotlog::McapWriter> w;
  std::map<std::string, uint16_t> channels;
  std::map<uint16_t, uint32_t> sequence;

  robotlog::McapWriter& get() {
    if (!w) throw ArgumentError("this McapWriter is closed");
    return *w;
  }
  uint16_t channel(const std::string& topic, robotlog::RosImageKind kind) {
    robotlog::McapWriter& m = get();
    const std::string type(robotlog::ros_type_name(kind));
    const auto it = channels.find(topic);
    if (it != channels.end()) return it->second;
    const std::string_view text = robotlog::ros_schema_text(kind);
    const uint16_t schema = m.add_schema(type, "ros2msg", std::as_bytes(std::span(text)));
    return channels[topic] = m.add_channel(topic, schema, "cdr", {{"offered_qos_profiles", ""}});
  }
  void put(uint16_t c, uint64_t log_time, const std::vector<std::byte>& cdr) {
    get().write(c, sequence[c]++, log_time, log_time, cdr);
  }
};

robotlog::RosHeader header_of(uint64_t log_time, const nb::object& stamp, const std::string& frame_id) {
  uint64_t ns = log_time;
  if (!stamp.is_none()) {
    try {
      ns = nb::cast<uint64_t>(stamp);
    } catch (const nb::cast_error&) {
      throw ArgumentError("stamp: nanoseconds as an int (None: the log time)");
    }
  }
  return {static_cast<int32_t>(ns / 1'000'000'000), static_cast<uint32_t>(ns % 1'000'000'000), frame_id};
}

void write_image(PyMcapWriter& self, const std::string& topic, uint64_t log_time, const nb::ndarray<>& a,
                 const nb::object& stamp, const std::string& frame_id) {
  const robotlog::RosHeader h = header_of(log_time, stamp, frame_id);
  if (a.ndim() != 2 && a.ndim() != 3) throw ArgumentError("image: an array [H, W] or [H, W, C]");
  const size_t height = a.shape(0), width = a.shape(1), channels = a.ndim() == 3 ? a.shape(2) : 1;
  if (height == 0 || width == 0 || height > INT32_MAX || width > INT32_MAX)
    throw ArgumentError("image: height and width must be positive");
  std::string encoding;
  size_t sample = 1;
  if (a.dtype() == nb::dtype<float>() && channels == 1) {
    encoding = "32FC1", sample = 4;
  } else if (a.dtype() == nb::dtype<uint16_t>() && channels == 1) {
    encoding = "mono16", sample = 2;
  } else if (a.dtype() == nb::dtype<uint8_t>() && (channels == 1 || channels == 3 || channels == 4)) {
    encoding = channels == 1 ? "mono8" : channels == 3 ? "rgb8" : "rgba8";
  } else {
    throw ArgumentError("image: float32 [H, W] (32FC1), uint16 [H, W] (mono16) or uint8 [H, W], [H, W, 3], "
                        "[H, W, 4] (mono8, rgb8, rgba8)");
  }
  // Rows in C order whatever the array's strides (nanobind counts them in elements).
  const size_t row = width * channels * sample;
  std::vector<std::byte> data(row * height);
  const auto* base = static_cast<const std::byte*>(a.data());
  const bool c_order = (a.ndim() == 2 || a.stride(2) == 1) && a.stride(1) == static_cast<int64_t>(channels) &&
                       a.stride(0) == static_cast<int64_t>(width * channels);
  if (c_order) std::memcpy(data.data(), base, data.size());
  for (size_t y = 0; y < height && !c_order; ++y)
    for (size_t x = 0; x < width; ++x)
      for (size_t c = 0; c < channels; ++c) {
        const int64_t off = static_cast<int64_t>(y) * a.stride(0) + static_cast<int64_t>(x) * a.stride(1) +
                            (a.ndim() == 3 ? static_cast<int64_t>(c) * a.stride(2) : 0);
        std::memcpy(data.data() + (y * width + x) * channels * sample + c * sample,
                    base + off * static_cast<int64_t>(sample), sample);
      }
  const auto cdr = robotlog::encode_ros_image(h, encoding, static_cast<int>(width), static_cast<int>(height),
                                              static_cast<uint32_t>(row), false, data);
  self.put(self.channel(topic, robotlog::RosImageKind::Image), log_time, cdr);
}

void write_compressed(PyMcapWriter& self, const std::string& topic, uint64_t log_time, const nb::bytes& data,
                      const std::string& format, const nb::object& stamp, const std::string& frame_id) {
  const robotlog::RosHeader h = header_of(log_time, stamp, frame_id);
  const std::span<const std::byte> b(static_cast<const std::byte*>(data.data()), data.size());
  self.put(self.channel(topic, robotlog::RosImageKind::Compressed), log_time,
           robotlog::encode_ros_compressed(h, format, b));
}

}  // namespace

nb::object detect_mcap(nb::handle session, const std::string& path, const nb::object& topic, const nb::object& start,
                       const nb::object& end, int every, bool live, bool keep_going) {
  if (every < 1) throw ArgumentError("every: " + std::to_string(every) + " is not a positive number");
  robotlog::McapDetectOptions o;
  o.input = path, o.topics = topic_list(topic), o.every = every, o.live = live, o.keep_going = keep_going;
  o.start = time_text(start, "start"), o.end = time_text(end, "end");
  using Run = StreamRun<McapItem, robotlog::McapDetectResult>;
  auto* frames = new McapFrames(session, "detect_mcap", [o](Session& s, Run& run) {
    return robotlog::detect_mcap(s, o, [&run](const robotlog::McapFrameResult& f) {
      run.push({f.log_time, std::string(f.topic), std::make_shared<Detection>(*f.detection)});
    });
  });
  frames->to_python = [](McapItem&& f) { return nb::make_tuple(f.log_time, f.topic, PyDetection{std::move(f.d)}); };
  return nb::cast(frames, nb::rv_policy::take_ownership);
}

void bind_mcap(nb::module_& m) {
  nb::class_<McapFrames> c(m, "McapFrames",
                           "The messages of Session.detect_mcap as they are detected: iterate for (log time in ns, "
                           "topic, Detection). close() (or leaving the loop) stops the reader and frees the session.");
  bind_stream_protocol(c, "def __iter__(self) -> McapFrames", "def __next__(self) -> tuple[int, str, Detection]",
                       "def __enter__(self) -> McapFrames");
  c.def_prop_ro("stats", [](const McapFrames& f) -> std::optional<nb::dict> {
    if (!f.result) return std::nullopt;
    nb::dict d;
    d["selected"] = f.result->selected, d["detected"] = f.result->detected, d["dropped"] = f.result->dropped;
    d["indexed"] = f.result->indexed, d["seconds"] = f.result->seconds;
    nb::list skipped;
    for (const robotlog::McapDamage& s : f.result->skipped) skipped.append(s.message);
    d["skipped"] = skipped;
    return d;
  },
     "Once the messages ran out: selected (in the window, after every), detected, dropped (live), indexed (read\n"
     "through the log's index), skipped (keep_going: what was damaged) and the run's wall seconds; None before.");

  nb::class_<PyMcapWriter>(m, "McapWriter",
                           "Writes a ROS 2 log (MCAP: zstd chunks, indexed, the sensor_msgs schemas embedded) that "
                           "Foxglove and ros2 bag read. Use it as a context manager, or call close(): the file appears "
                           "only then (a writer left unclosed, or a with block that raised, leaves none).")
      .def(
          "__init__",
          [](PyMcapWriter* self, const std::string& path, const std::string& compression) {
            if (compression != "zstd" && compression != "lz4" && compression != "none")
              throw ArgumentError("compression: '" + compression + "' is not one of zstd, lz4, none");
            new (self) PyMcapWriter();
            robotlog::McapWriterOptions o;
            o.compression = compression == "none" ? "" : compression;
            self->w.emplace(path, o);
          },
          "path"_a, "compression"_a = "zstd")
      .def("write_image", &write_image, "topic"_a, "log_time"_a, "image"_a, "stamp"_a = nb::none(),
           "frame_id"_a = "",
           nb::sig("def write_image(self, topic: str, log_time: int, image: numpy.typing.NDArray, stamp: int | None "
                   "= None, frame_id: str = '') -> None"),
           "A sensor_msgs/msg/Image on `topic` at `log_time` (ns): float32 [H, W] as 32FC1 (an anomaly map),\n"
           "uint16 [H, W] mono16, uint8 [H, W] mono8, [H, W, 3] rgb8, [H, W, 4] rgba8. stamp: the header's stamp\n"
           "in ns (None: the log time).")
      .def("write_compressed_image", &write_compressed, "topic"_a, "log_time"_a, "data"_a, "format"_a = "png",
           "stamp"_a = nb::none(), "frame_id"_a = "",
           nb::sig("def write_compressed_image(self, topic: str, log_time: int, data: bytes, format: str = 'png', "
                   "stamp: int | None = None, frame_id: str = '') -> None"),
           "A sensor_msgs/msg/CompressedImage (the PNG or JPEG bytes as they are) on `topic` at `log_time` (ns).")
      .def("close", [](PyMcapWriter& w) {
        if (w.w) w.w->finish();
        w.w.reset();
      }, "Writes the summary and moves the file into place.")
      .def("__enter__", [](nb::handle self) { return self; })
      .def("__exit__", [](PyMcapWriter& w, nb::handle type, nb::handle, nb::handle) {
        if (w.w && type.is_none()) w.w->finish();
        w.w.reset();
      }, "type"_a.none(), "value"_a.none(), "traceback"_a.none())
      .def_prop_ro("messages", [](PyMcapWriter& w) { return w.get().messages(); }, "Messages written so far.");
}

}  // namespace pixood::py
