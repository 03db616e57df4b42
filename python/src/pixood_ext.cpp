// pixood._pixood: the public C++ API (include/pixood/) for Python. Thin: check and convert the arguments, call the
// library with the GIL released, hand the results back as NumPy arrays over the library's own memory.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <memory>
#include <mutex>
#include <optional>

#include "bindings.h"
#include "pixood/backbone.h"
#include "pixood/error.h"
#include "pixood/model.h"
#include "pixood/runtime.h"
#include "pixood/session.h"
#include "pixood/version.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace pixood::py {

namespace {

PyObject* g_error = nullptr;
PyObject* g_argument_error = nullptr;

nb::dict backbone_info(const BackboneInfo& b) {
  nb::dict d;
  d["arch"] = b.arch, d["family"] = std::string(name(b.family)), d["format"] = b.format, d["layout"] = b.layout;
  d["pos_interp"] = std::string(b.pos_interp ? name(*b.pos_interp) : "rope"), d["embed_dim"] = b.embed_dim, d["depth"] = b.depth, d["heads"] = b.heads;
  d["patch"] = b.patch, d["registers"] = b.registers, d["ln_eps"] = b.ln_eps;
  return d;
}

nb::dict model_info(const ModelInfo& i) {
  nb::dict d;
  d["path"] = i.path, d["classes"] = i.classes, d["eval_classes"] = i.eval_classes, d["taps"] = i.taps;
  d["label"] = i.label, d["rounding"] = std::string(name(i.rounding)), d["threshold"] = i.threshold;
  d["eval_scale_factor"] = i.eval_scale_factor, d["backbone"] = backbone_info(i.backbone);
  return d;
}

nb::dict stage_times(const StageTimes& t) {
  nb::dict d;
  for (const StageTimeField& f : kStageTimeFields) d[(std::string(f.name) + "_ms").c_str()] = t.*f.ms;
  d["total_ms"] = t.total_ms;
  return d;
}

// A view of `data` owned by the Detection (the array keeps it alive; no copy).
template <typename T>
nb::object result_array(const std::shared_ptr<Detection>& d, T* data, std::initializer_list<size_t> shape) {
  auto* keep = new std::shared_ptr<Detection>(d);
  nb::capsule owner(keep, [](void* p) noexcept { delete static_cast<std::shared_ptr<Detection>*>(p); });
  return nb::cast(nb::ndarray<nb::numpy, T>(data, shape, owner));
}

PySession make_session(PyModel& self, const std::string& backend, const std::string& precision,
                       const std::string& scoring, const std::optional<std::string>& classes, int label, int threads,
                       bool class_scores, bool class_map) {
  SessionOptions o;
  o.backend = parsed([&] { return parse_backend(backend); });
  o.precision = parsed([&] { return parse_precision(precision); });
  o.scoring = parsed([&] { return parse_scoring(scoring); });
  o.classes = parsed([&] { return ClassSelection::parse(classes.value_or("")); });
  o.label = label;
  o.threads = threads;
  o.class_scores = class_scores;
  o.class_map = class_map;
  const Model& model = self.m.get();
  PySession out;
  try {
    nb::gil_scoped_release release;
    out.s.value.emplace(model.session(o));
  } catch (const Error& e) {
    throw ArgumentError(e.what());
  }
  return out;
}

// The image as the API's view: uint8 [H, W, 3] (rows may be strided) or float32 [H, W, 3] (copied to planar into
// `planar`) or float32 [3, H, W] with layout "chw" (contiguous: no copy).
ImageView image_view(const nb::ndarray<nb::ro>& a, const std::string& layout, std::vector<float>& planar) {
  if (layout != "hwc" && layout != "chw") throw ArgumentError("layout: '" + layout + "' is neither 'hwc' nor 'chw'");
  const bool u8 = a.dtype() == nb::dtype<uint8_t>(), f32 = a.dtype() == nb::dtype<float>();
  if (!u8 && !f32) throw ArgumentError("image: dtype must be uint8 (RGB 0-255) or float32 (RGB in [0, 1])");
  if (a.device_type() != nb::device::cpu::value) throw ArgumentError("image: the array is not in CPU memory");
  if (a.ndim() != 3) throw ArgumentError("image: expected 3 dimensions, got " + std::to_string(a.ndim()));
  const bool chw = layout == "chw";
  if (chw && u8) throw ArgumentError("image: layout 'chw' needs float32 [3, H, W]");
  const size_t channels = a.shape(chw ? 0 : 2);
  if (channels != 3) throw ArgumentError("image: expected 3 channels (RGB), got " + std::to_string(channels));
  const size_t h = a.shape(chw ? 1 : 0), w = a.shape(chw ? 2 : 1);
  if (h == 0 || w == 0) throw ArgumentError("image: empty (" + std::to_string(h) + "x" + std::to_string(w) + ")");
  if (h > (1u << 30) || w > (1u << 30)) throw ArgumentError("image: too large");
  const int H = static_cast<int>(h), W = static_cast<int>(w);
  // Element strides as NumPy gives them; a dimension of size 1 has any stride.
  auto is = [&](size_t i, int64_t want) { return a.shape(i) == 1 || a.stride(i) == want; };
  const int64_t row = 3 * static_cast<int64_t>(w), plane = static_cast<int64_t>(h * w);
  if (u8) {
    // Pixels of a row contiguous; the rows may be a strided view (a crop of a larger frame).
    if (!is(2, 1) || !is(1, 3) || (h > 1 && a.stride(0) < row))
      throw ArgumentError("image: uint8 [H, W, 3] must have contiguous rows; use numpy.ascontiguousarray(image)");
    return ImageView::rgb8(static_cast<const uint8_t*>(a.data()), W, H, h > 1 ? a.stride(0) : row);
  }
  const auto* p = static_cast<const float*>(a.data());
  if (chw) {
    if (!is(2, 1) || !is(1, static_cast<int64_t>(w)) || a.stride(0) != plane)
      throw ArgumentError("image: float32 [3, H, W] must be C-contiguous; use numpy.ascontiguousarray(image)");
    return ImageView::planar(p, W, H);
  }
  if (!is(2, 1) || !is(1, 3) || !is(0, row))
    throw ArgumentError("image: float32 [H, W, 3] must be C-contiguous; use numpy.ascontiguousarray(image)");
  planar.resize(static_cast<size_t>(3 * plane));
  for (int64_t i = 0; i < plane; ++i)
    for (int c = 0; c < 3; ++c) planar[static_cast<size_t>(c * plane + i)] = p[3 * i + c];
  return ImageView::planar(planar.data(), W, H);
}

PyDetection detect(PySession& self, const nb::ndarray<nb::ro>& image, const std::string& layout) {
  Session& s = self.get();
  std::vector<float> planar;
  const ImageView view = image_view(image, layout, planar);
  auto d = std::make_shared<Detection>();
  {
    nb::gil_scoped_release release;
    s.detect(view, *d);
  }
  return PyDetection{std::move(d)};
}

struct PyBackbone {
  Handle<Backbone> b{std::nullopt, "backbone"};
  std::shared_ptr<std::mutex> mutex = std::make_shared<std::mutex>();  // a Backbone runs one call at a time
};

nb::object extract(PyBackbone& self, const nb::ndarray<nb::ro>& x, const std::vector<int>& taps) {
  Backbone& b = self.b.get();
  if (x.dtype() != nb::dtype<float>() || x.ndim() != 3 || x.shape(0) != 3)
    throw ArgumentError("input: expected float32 [3, H, W] (ImageNet-normalised RGB)");
  if (x.stride(2) != 1 || x.stride(1) != static_cast<int64_t>(x.shape(2)) ||
      x.stride(0) != static_cast<int64_t>(x.shape(1) * x.shape(2)))
    throw ArgumentError("input: must be C-contiguous; use numpy.ascontiguousarray(x)");
  if (taps.empty()) throw ArgumentError("taps: give at least one block index");
  const int h = static_cast<int>(x.shape(1)), w = static_cast<int>(x.shape(2));
  const auto grid = parsed([&] { return b.grid(h, w); });
  auto out = std::make_unique<std::vector<float>>();
  {
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(*self.mutex);
    b.extract(static_cast<const float*>(x.data()), h, w, taps, *out);
  }
  const size_t dim = out->size() / (taps.size() * static_cast<size_t>(grid.first) * static_cast<size_t>(grid.second));
  float* data = out->data();
  nb::capsule owner(out.release(), [](void* p) noexcept { delete static_cast<std::vector<float>*>(p); });
  return nb::cast(nb::ndarray<nb::numpy, float>(
      data, {taps.size(), static_cast<size_t>(grid.first), static_cast<size_t>(grid.second), dim}, owner));
}

// The image as load_rgb() gives it from a file: uint8 [H, W, 3] through to_rgb (value / 255), float32 [H, W, 3] or
// [3, H, W] ("chw") as given.
Image to_image(const nb::ndarray<nb::ro>& image, const std::string& layout) {
  std::vector<float> planar;
  const ImageView v = image_view(image, layout, planar);
  Image img;
  img.width = v.width, img.height = v.height;
  const size_t pixels = static_cast<size_t>(v.width) * static_cast<size_t>(v.height);
  if (v.format == PixelFormat::RGB8) {
    RawImage raw;
    raw.width = v.width, raw.height = v.height, raw.channels = 3, raw.bit_depth = 8;
    raw.samples.resize(3 * pixels);
    const auto* p = static_cast<const uint8_t*>(v.data);
    for (int y = 0; y < v.height; ++y)
      for (size_t x = 0; x < 3 * static_cast<size_t>(v.width); ++x)
        raw.samples[static_cast<size_t>(y) * 3 * static_cast<size_t>(v.width) + x] = p[y * v.stride() + static_cast<int64_t>(x)];
    return to_rgb(raw);
  }
  const auto* p = static_cast<const float*>(v.data);
  img.planes.assign(p, p + 3 * pixels);
  return img;
}

nb::object features(PyBackbone& self, const nb::ndarray<nb::ro>& image, int label, const std::vector<int>& taps,
                    const std::string& rounding, const std::string& layout) {
  Backbone& b = self.b.get();
  const Image img = to_image(image, layout);
  auto out = std::make_unique<std::vector<float>>();
  std::pair<int, int> grid;
  try {
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(*self.mutex);
    grid = b.features(img, label, taps, *out, parse_rounding(rounding));
  } catch (const Error& e) {
    throw ArgumentError(e.what());
  }
  const size_t cells = static_cast<size_t>(grid.first) * static_cast<size_t>(grid.second);
  const size_t dim = static_cast<size_t>(b.info().embed_dim), layers = out->size() / (cells * dim);
  float* data = out->data();
  nb::capsule owner(out.release(), [](void* p) noexcept { delete static_cast<std::vector<float>*>(p); });
  return nb::cast(nb::ndarray<nb::numpy, float>(
      data, {layers, static_cast<size_t>(grid.first), static_cast<size_t>(grid.second), dim}, owner));
}

}  // namespace

void translate_errors(nb::module_& m) {
  g_error = PyErr_NewExceptionWithDoc("pixood.Error", "A failure the library reports (bad file, bad key, bad data).",
                                      PyExc_RuntimeError, nullptr);
  nb::object bases = nb::make_tuple(nb::handle(g_error), nb::handle(PyExc_ValueError));
  g_argument_error = PyErr_NewExceptionWithDoc(
      "pixood.ArgumentError", "A bad argument: wrong dtype, shape or layout, an unknown option, a closed object.",
      bases.ptr(), nullptr);
  m.attr("Error") = nb::handle(g_error);
  m.attr("ArgumentError") = nb::handle(g_argument_error);
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const ArgumentError& e) {
      PyErr_SetString(g_argument_error, e.what());
    } catch (const Error& e) {
      PyErr_SetString(g_error, e.what());
    }
  });
}

void bind_api(nb::module_& m) {
  m.def("version", &pixood::version, "The library's version.");
  m.def("available_backends", [] {
    std::vector<std::string> out;
    for (const std::string& n : available_backend_names()) out.push_back(n);
    return out;
  }, "The usable backends, by registered name ('ref', 'cpu', 'cuda' with a GPU, plugins of $PIXOOD_BACKEND_PLUGINS).");
  m.def("backend_precisions", [](const std::string& backend) {
    std::vector<std::string> out;
    for (Precision p : parsed([&] { return backend_precisions(parse_backend(backend)); })) out.emplace_back(name(p));
    return out;
  }, "backend"_a, "The precisions a backend computes on this machine.");
  m.def("load_rgb", [](const std::string& path) {
    auto img = std::make_unique<Image>();
    {
      nb::gil_scoped_release release;
      *img = load_rgb(path);
    }
    const size_t h = static_cast<size_t>(img->height), w = static_cast<size_t>(img->width);
    float* data = img->planes.data();
    nb::capsule owner(img.release(), [](void* p) noexcept { delete static_cast<Image*>(p); });
    return nb::ndarray<nb::numpy, float>(data, {3, h, w}, owner);
  }, "path"_a, nb::sig("def load_rgb(path: str) -> numpy.typing.NDArray[numpy.float32]"),
     "Decodes a PNG or JPEG as the CLI does: float32 [3, H, W] RGB in [0, 1] (detect it with layout='chw').");
  m.def("set_default_threads", &set_default_threads, "threads"_a,
        "Sets the process's default thread count (what sessions with threads=0 use).");
  m.def("default_threads", &default_threads, "The process's default thread count.");
  m.def("max_threads", &max_threads,
        "The most threads any call takes (4 per hardware thread, at least 64); more is refused.");

  nb::class_<PyDetection>(m, "Detection", "The result of Session.detect: maps at the input image's size.")
      .def_prop_ro("width", [](const PyDetection& r) { return r.d->width; })
      .def_prop_ro("height", [](const PyDetection& r) { return r.d->height; })
      .def_prop_ro("anomaly", [](const PyDetection& r) {
        return result_array(r.d, r.d->anomaly.data(), {size_t(r.d->height), size_t(r.d->width)});
      }, nb::sig("def anomaly(self) -> numpy.typing.NDArray[numpy.float32]"),
         "float32 [H, W], 1 - max over the classes of F_c, higher = more anomalous (a view of the result's memory).")
      .def_prop_ro("class_scores", [](const PyDetection& r) -> nb::object {
        if (r.d->class_scores.empty()) return nb::none();
        return result_array(r.d, r.d->class_scores.data(),
                            {r.d->classes.size(), size_t(r.d->height), size_t(r.d->width)});
      }, nb::sig("def class_scores(self) -> numpy.typing.NDArray[numpy.float32] | None"),
         "float32 [len(classes), H, W] per-class scores F_c, or None unless the session has class_scores=True.")
      .def_prop_ro("class_map", [](const PyDetection& r) -> nb::object {
        if (r.d->class_map.empty()) return nb::none();
        return result_array(r.d, r.d->class_map.data(), {size_t(r.d->height), size_t(r.d->width)});
      }, nb::sig("def class_map(self) -> numpy.typing.NDArray[numpy.uint8] | None"),
         "uint8 [H, W] arg-max class of the logits, or None unless the session has class_map=True.")
      .def_prop_ro("classes", [](const PyDetection& r) { return r.d->classes; },
                   "The classes the max ran over, in order.")
      .def_prop_ro("grid", [](const PyDetection& r) { return std::make_pair(r.d->grid_h, r.d->grid_w); },
                   "The patch grid (h, w) the head ran on.")
      .def_prop_ro("times", [](const PyDetection& r) { return stage_times(r.d->times); },
                   "Milliseconds per stage: preprocess_ms, backbone_ms, ..., total_ms.");

  nb::class_<PySession>(m, "Session",
                        "One execution context over a Model (make it with Model.session). One thread at a time per "
                        "Session; sessions of one Model run in parallel from Python threads (the GIL is released).")
      .def("detect", &detect, "image"_a, "layout"_a = "hwc",
           nb::sig("def detect(self, image: numpy.typing.NDArray[numpy.uint8 | numpy.float32], layout: str = 'hwc') "
                   "-> Detection"),
           "Detects anomalies in one RGB image.\n\n"
           "image: uint8 [H, W, 3] (0-255; rows may be a strided view: no copy), float32 [H, W, 3] in [0, 1]\n"
           "(copied once to planar), or with layout='chw' float32 [3, H, W] C-contiguous (no copy).\n"
           "Returns a Detection whose maps are at the image's size. Raises ArgumentError for a wrong dtype,\n"
           "shape or layout and pixood.Error for failures of the library.")
      .def("detect_video", &detect_video, "path"_a, "every"_a = 1, "live"_a = false,
           nb::sig("def detect_video(self, path: str, every: int = 1, live: bool = False) -> VideoFrames"),
           "Detects the frames of a video file, stream URL or camera as `pixood detect --input` does, decoding\n"
           "ahead in a thread: iterate it for (time in seconds, Detection), every `every`-th decoded frame; with\n"
           "live=True the source's clock is kept and frames waiting when a newer one arrives are dropped.\n"
           "Raises pixood.Error for a bad input before any frame, and for corrupt or truncated data after the\n"
           "good frames before it; leaving the loop early stops the decoder. The session is busy meanwhile.")
      .def("detect_mcap", &detect_mcap, "path"_a, "topic"_a, "start"_a = nb::none(), "end"_a = nb::none(),
           "every"_a = 1, "live"_a = false, "keep_going"_a = false,
           nb::sig("def detect_mcap(self, path: str, topic: str | list[str], start: str | float | None = None, "
                   "end: str | float | None = None, every: int = 1, live: bool = False, keep_going: bool = False) "
                   "-> McapFrames"),
           "Detects the image topics of a ROS 2 log (MCAP) as `pixood detect --input LOG.mcap --topic T` does,\n"
           "decoding ahead in a thread: iterate it for (log time in ns, topic, Detection), in log time order.\n"
           "start / end: seconds from the log's first message or a ROS time (a str keeps every digit), every: the\n"
           "N-th message of each topic, live: keep the log's clock (dropping), keep_going: skip damaged chunks.\n"
           "Raises pixood.Error for a bad log or topic before any message, and for damage after the good messages\n"
           "before it. The session is busy meanwhile.")
      .def("close", [](PySession& s) { s.close(); }, "Releases the session's buffers; later calls raise.")
      .def("__enter__", [](nb::handle self) { return self; })
      .def("__exit__", [](PySession& s, nb::args) { s.close(); })
      .def_prop_ro("closed", [](const PySession& s) { return !s.s.value; })
      .def_prop_ro("classes", [](PySession& s) { return s.s.get().classes(); }, "The selected classes, in order.")
      .def_prop_ro("label", [](PySession& s) { return s.s.get().label(); }, "The resolution label in effect.")
      .def_prop_ro("options", [](PySession& s) {
        const SessionOptions& o = s.s.get().options();
        nb::dict d;
        d["backend"] = std::string(name(o.backend)), d["precision"] = std::string(name(o.precision));
        d["scoring"] = std::string(name(o.scoring)), d["classes"] = o.classes.text(), d["label"] = o.label;
        d["threads"] = o.threads, d["class_scores"] = o.class_scores, d["class_map"] = o.class_map;
        return d;
      }, "The options the session was made with.")
      .def_prop_ro("memory_bytes", [](PySession& s) { return s.s.get().memory_bytes(); },
                   "Bytes of the session's own buffers (the shared weights not counted).")
      .def_prop_ro("plan_stats", [](PySession& s) {
        const PlanStats p = s.s.get().plan_stats();
        nb::dict d;
        d["plans"] = p.plans, d["bytes"] = p.bytes, d["built"] = p.built, d["reused"] = p.reused;
        d["evicted"] = p.evicted;
        return d;
      }, "Per-input-size plans: kept, bytes, built, reused, evicted.");

  nb::class_<PyModel>(m, "Model", "A loaded .pixood model, shared by its sessions.")
      .def("__init__", [](PyModel* self, const std::string& path) {
        new (self) PyModel();
        nb::gil_scoped_release release;
        self->m.value.emplace(Model::open(path));
      }, "path"_a, "Opens a .pixood model file (and its backbone). Raises pixood.Error naming the file and key.")
      .def("session", &make_session, "backend"_a = "cpu", "precision"_a = "fp32", "scoring"_a = "lut",
           "classes"_a = nb::none(), "label"_a = 0, "threads"_a = 0, "class_scores"_a = false, "class_map"_a = false,
           "Makes a Session.\n\n"
           "backend: 'cpu' | 'ref' | 'cuda' | a registered plugin's name; precision: 'fp32' | 'bf16' | 'fp16' | 'int8'; scoring: 'lut' | 'exact' |\n"
           "'baseline'; classes: None (the model's), 'all', 'road', or indices / names like '0,1';\n"
           "label: resolution label S (0 = the model's); threads: this session's threads (0 = the default);\n"
           "class_scores / class_map: also fill Detection.class_scores / class_map.\n"
           "Raises ArgumentError for options the model or this build cannot honour.")
      .def_prop_ro("info", [](PyModel& s) { return model_info(s.m.get().info()); },
                   "The model's configuration: classes, taps, label, threshold, backbone, ...")
      .def_prop_ro("prepared_bytes", [](PyModel& s) { return s.m.get().prepared_bytes(); },
                   "Bytes of the weights prepared so far (all backends and precisions).")
      .def("close", [](PyModel& s) { s.m.value.reset(); },
           "Drops this handle (sessions made from it keep the model alive); later calls raise.")
      .def("__enter__", [](nb::handle self) { return self; })
      .def("__exit__", [](PyModel& s, nb::args) { s.m.value.reset(); })
      .def_prop_ro("closed", [](const PyModel& s) { return !s.m.value; });

  nb::class_<PyBackbone>(m, "Backbone", "A frozen DINOv2 / DINOv3 ViT (.pth or safetensors), for patch features.")
      .def_static("load", [](const std::string& path, const std::string& arch, int heads, const std::string& pos_interp,
                             const std::string& backend, const std::string& precision, int threads) {
        BackboneOptions o;
        o.arch = arch, o.heads = heads, o.threads = threads;
        if (!pos_interp.empty()) o.pos_interp = parsed([&] { return parse_pos_interp(pos_interp); });
        o.backend = parsed([&] { return parse_backend(backend); });
        o.precision = parsed([&] { return parse_precision(precision); });
        PyBackbone out;
        nb::gil_scoped_release release;
        out.b.value.emplace(Backbone::load(path, o));
        return out;
      }, "path"_a, "arch"_a = "", "heads"_a = 0, "pos_interp"_a = "", "backend"_a = "cpu", "precision"_a = "fp32",
         "threads"_a = 0, "Loads a backbone (arch '' = from the file).")
      .def_prop_ro("info", [](PyBackbone& s) { return backbone_info(s.b.get().info()); })
      .def("grid", [](PyBackbone& s, int height, int width) { return parsed([&] { return s.b.get().grid(height, width); }); },
           "height"_a, "width"_a, "The patch grid (h, w) of an H x W input.")
      .def("extract", &extract, "x"_a, "taps"_a,
           nb::sig("def extract(self, x: numpy.typing.NDArray[numpy.float32], taps: list[int]) -> "
                   "numpy.typing.NDArray[numpy.float32]"),
           "Patch features of get_intermediate_layers(taps, norm=True): x float32 [3, H, W] ImageNet-normalised,\n"
           "returns float32 [len(taps), h, w, D].")
      .def("features", &features, "image"_a, "label"_a, "taps"_a = std::vector<int>{}, "rounding"_a = "paper",
           "layout"_a = "hwc",
           nb::sig("def features(self, image: numpy.typing.NDArray, label: int, taps: list[int] = [], rounding: str "
                   "= 'paper', layout: str = 'hwc') -> numpy.typing.NDArray[numpy.float32]"),
           "`pixood features`: an RGB image (uint8 [H, W, 3], or float32 in [0, 1] [H, W, 3] / [3, H, W] with\n"
           "layout='chw') resized to resolution label `label` (rounding 'paper' | 'original'), ImageNet-normalised,\n"
           "through extract(). taps [] = the last block of each quarter. Returns float32 [len(taps), h, w, D].")
      .def("close", [](PyBackbone& s) { s.b.value.reset(); });
}

}  // namespace pixood::py

NB_MODULE(_pixood, m) {
  m.doc() = "pixood's C++ library (include/pixood/) for Python; import pixood, not this module.";
  pixood::py::translate_errors(m);
  pixood::py::bind_video(m);
  pixood::py::bind_mcap(m);
  pixood::py::bind_api(m);
  nb::module_ metrics = m.def_submodule("metrics", "Pixel-level anomaly metrics (AP, FPR95, AUROC).");
  pixood::py::bind_metrics(metrics);
  nb::module_ tools = m.def_submodule("tools", "pixood_tools' per-frame work for the Ray runner (pixood.ray).");
  pixood::py::bind_tools(tools);
}
