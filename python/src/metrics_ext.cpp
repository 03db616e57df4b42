// pixood._pixood.metrics: the evaluation's pixel metrics (pixood_tools, src/eval/pixel_metrics.h) on NumPy arrays.
// The metrics are not in the public headers; they are bound from the tools library, the one `pixood eval` uses.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <cstring>
#include <span>
#include <vector>

#include "bindings.h"
#include "eval/pixel_metrics.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace pixood::py {

namespace {

using eval::Compat;
using eval::PixelAccumulator;

template <typename T>
std::span<const T> flat(const nb::ndarray<nb::ro>& a, const char* what) {
  if (a.dtype() != nb::dtype<T>())
    throw ArgumentError(std::string(what) + ": wrong dtype (scores float32, labels uint8: 0, 1, other = void)");
  if (a.device_type() != nb::device::cpu::value) throw ArgumentError(std::string(what) + ": not in CPU memory");
  int64_t expect = 1;
  for (size_t i = a.ndim(); i-- > 0;) {
    if (a.shape(i) != 1 && a.stride(i) != expect)
      throw ArgumentError(std::string(what) + ": must be C-contiguous; use numpy.ascontiguousarray");
    expect *= static_cast<int64_t>(a.shape(i));
  }
  return {static_cast<const T*>(a.data()), a.size()};
}

Compat compat_of(const std::string& name) {
  const auto c = eval::compat_from_name(name);
  if (!c) throw ArgumentError("compat: '" + name + "' is none of exact, ood_metrics, smiyc");
  return *c;
}

nb::dict metrics_dict(const eval::PixelMetrics& m) {
  nb::dict d;
  d["compat"] = std::string(eval::compat_name(m.compat));
  d["positives"] = m.positives, d["negatives"] = m.negatives;
  d["ap"] = m.ap, d["auroc"] = m.auroc, d["fpr95"] = m.fpr95, d["tpr95_reached"] = m.tpr95_reached;
  d["fpr95_threshold"] = m.fpr95_threshold, d["best_f1"] = m.best_f1, d["best_f1_threshold"] = m.best_f1_threshold;
  d["curve_points"] = m.curve_points;
  return d;
}

void add(PixelAccumulator& acc, const nb::ndarray<nb::ro>& scores, const nb::ndarray<nb::ro>& labels,
         const std::string& frame) {
  const auto s = flat<float>(scores, "scores");
  const auto l = flat<uint8_t>(labels, "labels");
  if (s.size() != l.size())
    throw ArgumentError("scores has " + std::to_string(s.size()) + " values but labels " + std::to_string(l.size()));
  nb::gil_scoped_release release;
  acc.add_frame(s, l, frame);
}

}  // namespace

void bind_metrics(nb::module_& m) {
  nb::class_<PixelAccumulator>(m, "PixelAccumulator",
      "Streaming pooled pixel metrics over any number of frames, exact over float16-rounded scores (two 2^16-bin\n"
      "histograms, as pixood eval). merge() adds another accumulator's counts (per-shard states add exactly);\n"
      "picklable without SMIYC bins.")
      .def(nb::init<bool>(), "smiyc_bins"_a = false, "smiyc_bins: also keep the per-frame bins compat='smiyc' needs.")
      .def("add", &add, "scores"_a, "labels"_a, "frame"_a = "",
           nb::sig("def add(self, scores: numpy.typing.NDArray[numpy.float32], labels: "
                   "numpy.typing.NDArray[numpy.uint8], frame: str = '') -> None"),
           "Adds one frame: scores float32 and labels uint8 (0 negative, 1 positive, other void) of one size.\n"
           "A NaN score on a valid pixel raises pixood.Error naming the frame and leaves the accumulator as it was.")
      .def("merge", [](PixelAccumulator& self, const PixelAccumulator& other) {
        if (&self == &other) throw ArgumentError("merge: an accumulator cannot merge itself");
        self.merge(other);
      }, "other"_a, "Adds the other accumulator's frames after this one's.")
      .def("metrics", [](const PixelAccumulator& a, const std::string& compat) {
        const Compat c = compat_of(compat);
        eval::PixelMetrics r;
        {
          nb::gil_scoped_release release;
          r = a.metrics(c);
        }
        return metrics_dict(r);
      }, "compat"_a = "exact",
           "AP, AUROC, FPR95 (fractions; NaN where undefined), best F1 and thresholds. compat: 'exact' (sklearn /\n"
           "Fishyscapes), 'ood_metrics', 'smiyc' (needs smiyc_bins).")
      .def_prop_ro("frames", &PixelAccumulator::frames)
      .def_prop_ro("positives", &PixelAccumulator::positives)
      .def_prop_ro("negatives", &PixelAccumulator::negatives)
      .def_prop_ro("smiyc_bins", &PixelAccumulator::smiyc_bins)
      .def("counts", [](const PixelAccumulator& a) {
        auto* v = new std::vector<uint64_t>(2 * PixelAccumulator::kBins);
        for (size_t i = 0; i < v->size(); ++i)
          (*v)[i] = a.count(i >= PixelAccumulator::kBins, static_cast<uint16_t>(i % PixelAccumulator::kBins));
        nb::capsule owner(v, [](void* p) noexcept { delete static_cast<std::vector<uint64_t>*>(p); });
        return nb::ndarray<nb::numpy, uint64_t>(v->data(), {2, PixelAccumulator::kBins}, owner);
      }, "uint64 [2, 65536]: valid pixels per float16 order key, negatives then positives.")
      .def("__getstate__", [](const PixelAccumulator& a) {
        if (a.smiyc_bins()) throw ArgumentError("an accumulator with SMIYC bins cannot be pickled");
        std::vector<uint64_t> sparse;  // (index, count) of the non-empty bins
        for (size_t i = 0; i < 2 * PixelAccumulator::kBins; ++i) {
          const uint64_t c = a.count(i >= PixelAccumulator::kBins, static_cast<uint16_t>(i % PixelAccumulator::kBins));
          if (c) sparse.insert(sparse.end(), {i, c});
        }
        return nb::make_tuple(a.frames(), nb::bytes(sparse.data(), sparse.size() * sizeof(uint64_t)));
      })
      .def("__setstate__", [](PixelAccumulator& a, const nb::tuple& state) {
        new (&a) PixelAccumulator(false);
        const auto frames = nb::cast<int64_t>(state[0]);
        const auto bytes = nb::cast<nb::bytes>(state[1]);
        if (bytes.size() % (2 * sizeof(uint64_t)) != 0) throw ArgumentError("accumulator state: bad length");
        std::vector<uint64_t> sparse(bytes.size() / sizeof(uint64_t));
        std::memcpy(sparse.data(), bytes.c_str(), bytes.size());
        std::vector<uint64_t> counts(2 * PixelAccumulator::kBins, 0);
        for (size_t i = 0; i < sparse.size(); i += 2) {
          if (sparse[i] >= counts.size()) throw ArgumentError("accumulator state: bad bin index");
          counts[sparse[i]] = sparse[i + 1];
        }
        a.add_counts(counts, frames);
      });

  m.def("_metric", [](const nb::ndarray<nb::ro>& scores, const nb::ndarray<nb::ro>& labels, const std::string& compat) {
    const Compat c = compat_of(compat);
    PixelAccumulator acc(c == Compat::Smiyc);
    add(acc, scores, labels, "");
    eval::PixelMetrics r;
    {
      nb::gil_scoped_release release;
      r = acc.metrics(c);
    }
    return metrics_dict(r);
  }, "scores"_a, "labels"_a, "compat"_a = "exact", "Metrics of one set of pixels (one frame).");
}

}  // namespace pixood::py
