// pixood._pixood.tools: the per-frame work of `pixood detect` and `pixood eval` (pixood_tools), so that the Ray
// runner (pixood/ray/) writes the CLI's files and reads the CLI's ground truth with the CLI's own code.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <filesystem>
#include <memory>
#include <mutex>

#include "bindings.h"
#include "eval/dataset_protocol.h"
#include "eval/run_eval.h"
#include "eval/shards.h"
#include "io/json_file.h"
#include "pixood/numbers.h"
#include "detect/detect_folder.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace pixood::py {

namespace {

struct PyFrameWriter {
  std::unique_ptr<detect::FrameWriter> writer;
  std::vector<std::string> suffixes;
  std::unique_ptr<std::mutex> mutex = std::make_unique<std::mutex>();
};

struct PyDataset {
  std::unique_ptr<eval::EvalDataset> d;
};

nb::dict summary_dict(const eval::EvalSummary& r) {
  nb::dict d;
  d["shard"] = r.shard, d["frames"] = r.frames, d["runs"] = r.runs, d["subset"] = r.subset;
  d["report"] = r.report, d["state"] = r.state;
  nb::list rows;
  for (const eval::EvalRow& row : r.rows) {
    nb::dict e;
    e["run"] = row.run, e["protocol"] = row.protocol, e["compat"] = row.compat, e["ap"] = row.ap;
    e["fpr95"] = row.fpr95, e["auroc"] = row.auroc, e["constant_ap"] = row.constant_ap;
    rows.append(e);
  }
  d["rows"] = rows;
  return d;
}

// What the writer's redrawable pictures depend on, as detect_folder keys them.
std::string redraw_key(const PyFrameWriter& w) { return detect::detect_redraw_key(w.writer->threshold()); }

}  // namespace

void bind_tools(nb::module_& m) {
  nb::class_<PyFrameWriter>(m, "FrameWriter",
                            "Writes one frame's outputs exactly as `pixood detect` does (STEM.anomaly.npy, "
                            "STEM.overlay.png, optional heatmap / classes pictures), each file atomically.")
      .def("__init__", [](PyFrameWriter* self, PyModel& model, PySession& session, float threshold, bool save_heatmap,
                          bool save_classes) {
        detect::DetectFolderOptions o;
        o.threshold = threshold, o.save_heatmap = save_heatmap, o.save_classes = save_classes;
        Session& s = session.s.get();
        if (!s.options().class_map) throw ArgumentError("FrameWriter: the session needs class_map=True");
        new (self) PyFrameWriter();
        self->writer = std::make_unique<detect::FrameWriter>(model.m.get().info(), s.classes(), o);
        self->suffixes = detect::detect_output_suffixes(o);
      }, "model"_a, "session"_a, "threshold"_a = -1.0f, "save_heatmap"_a = false, "save_classes"_a = false)
      .def_prop_ro("threshold", [](const PyFrameWriter& w) { return w.writer->threshold(); })
      .def_prop_ro("suffixes", [](const PyFrameWriter& w) { return w.suffixes; }, "The files a frame gets.")
      .def("run", [](PyFrameWriter& w, PySession& session, const std::string& input, const std::string& stem) {
        Session& s = session.get();
        nb::gil_scoped_release release;
        std::lock_guard<std::mutex> lock(*w.mutex);
        return w.writer->run(s, input, stem).total_ms;
      }, "session"_a, "input"_a, "stem"_a, "Detects `input` and writes STEM.<suffix> files; returns total ms.");

  nb::class_<detect::RunJournal>(m, "RunJournal",
                               "The resume record of a detect output folder (detect/run_journal.h), as pixood detect keeps "
                               "it: a frame is done while the settings, its input and its output files are unchanged.")
      .def("__init__", [](detect::RunJournal* self, const std::string& output, const std::string& settings_json) {
        nlohmann::json settings;
        try {
          settings = parse_json(settings_json, "RunJournal: settings");
        } catch (const Error& e) {
          throw ArgumentError(e.what());
        }
        std::filesystem::create_directories(output);
        new (self) detect::RunJournal(output, settings);
      }, "output"_a, "settings_json"_a)
      .def_prop_ro("settings_changed", &detect::RunJournal::settings_changed)
      .def("state", [](const detect::RunJournal& j, const PyFrameWriter& w, const std::string& rel, const std::string& input,
                       const std::string& stem) {
        switch (j.state(rel, input, stem, w.writer->outputs(), redraw_key(w))) {
          case detect::RunJournal::State::Done: return "done";
          case detect::RunJournal::State::Redraw: return "redraw";
          case detect::RunJournal::State::Todo: break;
        }
        return "todo";
      }, "writer"_a, "rel"_a, "input"_a, "stem"_a, "'done', 'redraw' (only the threshold's pictures are stale) or 'todo'.")
      .def_static("stamp", [](const std::string& path) { return detect::file_stamp_json(path).dump(); }, "path"_a,
                  "The input's stamp, to take before its work starts and pass to record().")
      .def("record", [](detect::RunJournal& j, const PyFrameWriter& w, const std::string& rel, const std::string& stamp,
                        const std::string& stem) {
        j.record(rel, parse_json(stamp, "RunJournal.record: stamp"), stem, w.writer->outputs(), redraw_key(w));
      }, "writer"_a, "rel"_a, "stamp"_a, "stem"_a, "Records a frame whose outputs the writer wrote.");

  m.def("list_inputs", [](const std::string& input, const std::string& output, const std::vector<std::string>& suffixes) {
    detect::FolderListing l;
    {
      nb::gil_scoped_release release;
      l = detect::list_inputs(input, output, suffixes);
      detect::refuse_bad_files(l);  // nothing skipped silently: the CLI refuses them too (without --keep-going)
    }
    nb::list out;
    for (const detect::FolderItem& it : l.items) out.append(nb::make_tuple(it.input.string(), it.rel, it.stem.string()));
    return out;
  }, "input"_a, "output"_a, "suffixes"_a,
     "The inputs of `pixood detect --input` (a file or a folder tree) as (image, rel, stem) tuples, in order; an "
     "Error naming unsupported or unreadable entries (other formats, FIFOs, symlink loops), as pixood detect.");

  m.def("run_eval", [](const std::string& dataset, const std::string& root, const std::vector<std::string>& models,
                       const std::string& out, const std::string& protocol, const std::string& subset,
                       const std::string& roi, const std::string& mask_map, const std::string& mask_suffix,
                       const std::string& laf_root, const std::string& sizes, const std::string& scoring,
                       const std::string& classes, const std::string& backend, const std::string& precision,
                       const std::string& compat, bool segments, const std::string& track, int worst, int threads,
                       int64_t shard_begin, int64_t shard_end) {
    // The text forms parsed here, once (lists by pixood::split_list); errors name the argument.
    eval::EvalOptions o;
    o.dataset = dataset, o.root = root, o.models = models, o.out = out, o.subset = subset;
    o.roi = roi, o.mask_suffix = mask_suffix, o.laf_root = laf_root;
    o.segments = segments, o.worst = worst, o.threads = threads, o.shard_begin = shard_begin, o.shard_end = shard_end;
    if (!protocol.empty()) o.protocols = parsed([&] { return split_list(protocol, "protocol"); });
    if (!mask_map.empty()) o.mask_map = parsed([&] { return eval::MaskMap::parse(mask_map); });
    if (!sizes.empty()) o.sizes = parsed([&] { return parse_number_list<int>(sizes, "sizes", 1); });
    o.scorings = parsed([&] { return parse_list(scoring, "scoring", parse_scoring); });
    o.compat = parsed([&] { return parse_list(compat, "compat", eval::parse_compat); });
    if (!track.empty()) o.track = parsed([&] { return eval::parse_track(track); });
    o.classes = parsed([&] { return ClassSelection::parse(classes); });
    o.backend = parsed([&] { return parse_backend(backend); });
    o.precision = parsed([&] { return parse_precision(precision); });
    eval::EvalSummary r;
    {
      nb::gil_scoped_release release;
      r = eval::run_eval(o);
    }
    return summary_dict(r);
  }, "dataset"_a, "root"_a, "models"_a, "out"_a, "protocol"_a = "", "subset"_a = "", "roi"_a = "",
     "mask_map"_a = "", "mask_suffix"_a = "", "laf_root"_a = "", "sizes"_a = "", "scoring"_a = "lut",
     "classes"_a = "", "backend"_a = "cpu", "precision"_a = "fp32", "compat"_a = "exact", "segments"_a = false,
     "track"_a = "", "worst"_a = 5, "threads"_a = 0, "shard_begin"_a = -1, "shard_end"_a = -1,
     "`pixood eval` (its options by their CLI names): the report folder `out`, or with shard_begin / shard_end "
     "one shard's pixel pass (state only). Returns the summary as a dict.");

  m.def("merge_eval_shards", [](const std::string& out, const std::vector<std::string>& shard_outs) {
    nb::gil_scoped_release release;
    return eval::merge_shards(out, shard_outs);
  }, "out"_a, "shard_outs"_a,
     "Joins the shards' states (in frame order) into out/state/, for run_eval(out=out) to finish; returns the "
     "chunk files merged.");

  nb::class_<PyDataset>(m, "EvalDataset", "A benchmark's frames and ground truth, as `pixood eval` lists them.")
      .def("__init__", [](PyDataset* self, const std::string& kind, const std::string& root, const std::string& subset,
                          const std::string& mask_map, const std::string& mask_suffix, const std::string& laf_root,
                          const std::string& roi, const std::vector<std::string>& protocols) {
        eval::EvalDatasetOptions o;
        o.subset = subset, o.mask_suffix = mask_suffix, o.laf_root = laf_root;
        o.roi_path = roi;
        if (!mask_map.empty()) o.mask_map = parsed([&] { return eval::MaskMap::parse(mask_map); });
        const eval::DatasetProtocol& definition = *parsed([&] { return &eval::find_dataset(kind); });
        new (self) PyDataset();
        nb::gil_scoped_release release;
        self->d = std::make_unique<eval::EvalDataset>(eval::EvalDataset::open(definition.name(), root, o));
        eval::check_protocols(definition, protocols);
        if (self->d->needs_derived_roi(protocols)) self->d->set_roi(self->d->derive_roi());
      }, "kind"_a, "root"_a, "subset"_a = "", "mask_map"_a = "", "mask_suffix"_a = "", "laf_root"_a = "",
         "roi"_a = "", "protocols"_a = std::vector<std::string>{})
      .def_prop_ro("protocols", [](const PyDataset& d) { return d.d->protocols(); })
      .def_prop_ro("subset", [](const PyDataset& d) { return d.d->subset(); })
      .def_prop_ro("frames", [](const PyDataset& d) {
        nb::list out;
        for (const eval::EvalFrame& f : d.d->frames()) {
          nb::dict e;
          e["id"] = f.id, e["name"] = f.name, e["image_path"] = f.image_path, e["label_path"] = f.label_path;
          out.append(e);
        }
        return out;
      }, "The frames in evaluation order: dicts of id, name, image_path, label_path.")
      .def("ground_truth", [](const PyDataset& d, size_t i, const std::vector<std::string>& protocols) {
        if (i >= d.d->frames().size()) throw ArgumentError("ground_truth: frame index out of range");
        std::vector<eval::GroundTruth> gt;
        {
          nb::gil_scoped_release release;
          gt = d.d->ground_truth(i, protocols);
        }
        nb::list out;
        for (eval::GroundTruth& g : gt) {
          auto* keep = new std::vector<uint8_t>(std::move(g.labels));
          nb::capsule owner(keep, [](void* p) noexcept { delete static_cast<std::vector<uint8_t>*>(p); });
          out.append(nb::ndarray<nb::numpy, uint8_t>(keep->data(), {size_t(g.height), size_t(g.width)}, owner));
        }
        return out;
      }, "index"_a, "protocols"_a, "uint8 [H, W] ground truth (0, 1, 255 void) of frame `index` per protocol.");
}

}  // namespace pixood::py
