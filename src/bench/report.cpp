// Bench report formatting.
#include "bench/report.h"

#include <fmt/format.h>

#include <cctype>

#ifdef PIXOOD_BACKEND_CPU  // the cpu backend is in this build (src/CMakeLists.txt)
#include "backend/cpu/bf16_path.h"
#include "backend/cpu/int8_path.h"
#endif
#include "io/atomic_file.h"
#include "pixood/version.h"

namespace pixood::bench {

namespace {

using nlohmann::json;

constexpr const char* kEndToEndIncludes =
    "backbone + decoder + prototypes + scoring + upsample to the image size (the paper's figure: image loading and "
    "normalisation excluded; = total - preprocess)";
constexpr const char* kWholeFrameIncludes =
    "decode of the encoded image bytes + conversion to float + preprocess (resize, normalise) + inference to the "
    "anomaly map (wall time of each iteration)";

json stats_json(const LatencyStats& s, double flop = 0) {
  json j = {{"mean_ms", s.mean_ms}, {"p50_ms", s.p50_ms}, {"p90_ms", s.p90_ms}, {"p99_ms", s.p99_ms},
            {"max_ms", s.max_ms},   {"min_ms", s.min_ms}, {"stddev_ms", s.stddev_ms}, {"fps", s.fps},
            {"count", s.count}};
  if (flop > 0) {
    j["gflop"] = flop * 1e-9;
    j["gflop_per_s"] = s.mean_ms > 0 ? flop * 1e-6 / s.mean_ms : 0.0;
  }
  return j;
}

json energy_json(const EnergyResult& e, const std::vector<std::string>& unavailable) {
  json j;
  j["available"] = e.reading.has_value();
  if (!e.reading) {
    j["reason"] = e.absent_reason;
  } else {
    const EnergyReading& r = *e.reading;
    j["sensor"] = r.sensor;
    j["description"] = r.description;
    j["duration_s"] = r.duration_s;
    j["samples"] = r.samples;
    if (r.mean_power_w) j["mean_power_w"] = *r.mean_power_w;
    if (r.counter_energy_j) j["counter_energy_j"] = *r.counter_energy_j;
    if (e.j_per_frame) j["j_per_frame"] = *e.j_per_frame;
    if (e.j_per_frame_whole) j["j_per_frame_whole_frame"] = *e.j_per_frame_whole;
    if (e.j_per_frame_counter) j["j_per_frame_counter"] = *e.j_per_frame_counter;
    if (r.total_mean_power_w) {
      j["total_rail"] = r.total_rail;
      j["total_mean_power_w"] = *r.total_mean_power_w;
      if (e.total_j_per_frame) j["total_j_per_frame"] = *e.total_j_per_frame;
    }
    j["notes"] = r.notes;
    j["method"] = "j_per_frame = mean power x end-to-end mean time (the paper's); j_per_frame_counter = energy "
                  "counter increase / frames over the whole timed loop";
  }
  j["unavailable"] = unavailable;
  return j;
}

json pipeline_json(const PipelineResult& p, const StageWork& w, const std::vector<std::string>& unavailable) {
  json j;
  j["frames"] = p.frames;
  json stages = json::object();
  for (const StageResult& s : p.stages) stages[s.name] = stats_json(s.stats, s.flop);
  j["stages"] = stages;
  j["end_to_end"] = stats_json(p.end_to_end, w.total());
  j["end_to_end"]["includes"] = kEndToEndIncludes;
  j["end_to_end_whole_frame"] = stats_json(p.whole_frame);
  j["end_to_end_whole_frame"]["includes"] = kWholeFrameIncludes;
  j["energy"] = energy_json(p.energy, unavailable);
  return j;
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

std::string join(const std::vector<std::string>& v, const char* sep) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

std::string stage_row(const std::string& name, const LatencyStats& s, double flop) {
  const std::string work = flop > 0 ? fmt::format("{:8.2f} {:8.1f}", flop * 1e-9, flop * 1e-6 / s.mean_ms) : fmt::format("{:>8} {:>8}", "-", "-");
  return fmt::format("  {:<12} {:9.2f} {:9.2f} {:9.2f} {:9.2f} {:9.2f} {:9.2f} {}\n", name, s.mean_ms, s.p50_ms, s.p90_ms,
                     s.p99_ms, s.max_ms, s.fps, work);
}

std::string pipeline_text(const PipelineResult& p, const StageWork& w) {
  std::string t = fmt::format("  {:<12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8}\n", "stage", "mean ms", "p50",
                              "p90", "p99", "max", "FPS", "GFLOP", "GFLOP/s");
  for (const StageResult& s : p.stages) t += stage_row(s.name, s.stats, s.flop);
  t += stage_row("end to end", p.end_to_end, w.total());
  t += stage_row("whole frame", p.whole_frame, 0);
  t += "  end to end = the paper's figure: inference only (backbone .. upsample), image loading and normalisation excluded\n";
  t += "  whole frame = decode of the encoded image + preprocess + inference, wall time per iteration\n";
  return t;
}

std::string energy_text(const EnergyResult& e) {
  if (!e.reading) return fmt::format("  energy: not available ({})\n", e.absent_reason);
  const EnergyReading& r = *e.reading;
  std::string t = fmt::format("  energy: {}\n", r.description);
  if (r.mean_power_w)
    t += fmt::format("    mean power {:.2f} W over {:.2f} s ({} readings)\n", *r.mean_power_w, r.duration_s, r.samples);
  if (e.j_per_frame)
    t += fmt::format("    {:.4f} J/frame (mean power x end-to-end time, as the paper); {:.4f} J/frame over the whole frame\n",
                     *e.j_per_frame, *e.j_per_frame_whole);
  if (e.j_per_frame_counter)
    t += fmt::format("    {:.4f} J/frame from the energy counter ({:.2f} J over {:.2f} s / frames; whole loop)\n",
                     *e.j_per_frame_counter, *r.counter_energy_j, r.duration_s);
  if (r.total_mean_power_w && e.total_j_per_frame)
    t += fmt::format("    total rail {}: mean {:.2f} W, {:.4f} J/frame\n", r.total_rail, *r.total_mean_power_w, *e.total_j_per_frame);
  for (const std::string& n : r.notes) t += fmt::format("    note: {}\n", n);
  return t;
}

std::string energy_cell(const EnergyResult& e) {
  if (e.j_per_frame) return fmt::format("{:.3f}", *e.j_per_frame);
  if (e.j_per_frame_counter) return fmt::format("{:.3f}", *e.j_per_frame_counter);
  return "n/a";
}

}  // namespace

namespace {

bool device_backend(const BenchOptions& o) { return o.backend == BackendKind::Cuda || o.backend == BackendKind::CudaEmu; }

constexpr const char* kEmulatedNote =
    "cuda-emu runs the CUDA backend's kernels on the CPU under an emulation of the GPU: its times are the "
    "emulation's, never GPU figures";

bool cpu_bf16(const BenchOptions& o) { return o.backend == BackendKind::Cpu && o.precision == Precision::BF16; }

// The cpu backend's bf16 and int8 paths here (empty in a build without it, which has no cpu run to report).
struct CpuPaths {
  std::string bf16, int8;
};
CpuPaths cpu_paths() {
#ifdef PIXOOD_BACKEND_CPU
  return {std::string(cpu::bf16_path_name(cpu::bf16_path())), std::string(cpu::int8_path_name(cpu::int8_path()))};
#else
  return {};
#endif
}

bool cpu_int8(const BenchOptions& o) { return o.backend == BackendKind::Cpu && o.precision == Precision::INT8; }

// Which paths the CPU backend runs here: for bf16, native bf16 GEMMs or fp32 kernels on rounded operands (about
// fp32 speed); for int8, its products (VNNI / AMX with 8-bit weights, or 16-bit pairs with 7-bit weights) and the
// bf16 its attention and prototypes use.
std::string bf16_path_note(const BenchOptions& o) {
  if (cpu_int8(o))
    return fmt::format(" ({}; attention and prototypes: {})", cpu_paths().int8, cpu_paths().bf16);
  return cpu_bf16(o) ? fmt::format(" ({})", cpu_paths().bf16) : std::string();
}

double mb(int64_t bytes) { return static_cast<double>(bytes) / (1024.0 * 1024.0); }

json sessions_json(const SessionsResult& r) {
  return {{"sessions", r.sessions}, {"threads_per_session", r.threads_per_session},
          {"frames_per_session", r.frames_per_session}, {"one_session_fps", r.one_session_fps},
          {"one_session_threads", r.threads_per_session * r.sessions}, {"one_session", stats_json(r.one_session)},
          {"all_sessions_fps", r.all_sessions_fps}, {"per_frame", stats_json(r.per_frame)},
          {"rss_mb", {{"model_open", mb(r.rss_model)}, {"one_session", mb(r.rss_one_session)},
                      {"all_sessions", mb(r.rss_all_sessions)}}},
          {"weights_mb", mb(static_cast<int64_t>(r.weights_bytes))}};
}

std::string sessions_text(const SessionsResult& r) {
  std::string t = fmt::format("\nsessions: {} Sessions on one Model, {} thread(s) each, {} frames each, at once:\n",
                              r.sessions, r.threads_per_session, r.frames_per_session);
  t += fmt::format("  one Session, {} threads: {:.2f} frames/s (mean {:.2f} ms)\n", r.threads_per_session * r.sessions,
                   r.one_session_fps, r.one_session.mean_ms);
  t += fmt::format("  {} Sessions:{:>10} {:.2f} frames/s in all ({:.2f}x), per frame mean {:.2f} ms, p99 {:.2f} ms\n",
                   r.sessions, "", r.all_sessions_fps, r.all_sessions_fps / r.one_session_fps, r.per_frame.mean_ms,
                   r.per_frame.p99_ms);
  t += fmt::format("  memory (RSS): {:.1f} MB with the Model open, {:.1f} MB with one Session, {:.1f} MB with {} "
                   "({:.1f} MB per extra Session); weights {:.1f} MB, held once\n",
                   mb(r.rss_model), mb(r.rss_one_session), mb(r.rss_all_sessions), r.sessions,
                   r.sessions > 1 ? mb(r.rss_all_sessions - r.rss_one_session) / (r.sessions - 1) : 0.0,
                   mb(static_cast<int64_t>(r.weights_bytes)));
  return t;
}

json soak_json(const SoakResult& r) {
  json w = json::array();
  for (const SoakWindow& x : r.windows)
    w.push_back({{"first_frame", x.first_frame}, {"frames", x.stats.count}, {"p50_ms", x.stats.p50_ms},
                 {"p99_ms", x.stats.p99_ms}, {"mean_ms", x.stats.mean_ms}, {"cpu_p50_ms", x.cpu.p50_ms},
                 {"cpu_p99_ms", x.cpu.p99_ms}, {"rss_end_mb", mb(x.rss_end)}});
  json sizes = json::array();
  for (const auto& [w_, h_] : r.sizes) sizes.push_back({w_, h_});
  return {{"frames", r.frames}, {"warmup_frames", r.warmup_frames}, {"sizes", sizes},
          {"rss_after_warmup_mb", mb(r.rss_after_warmup)}, {"rss_end_mb", mb(r.rss_end)},
          {"rss_growth_mb", mb(r.rss_growth())}, {"windows", w}};
}

std::string soak_text(const SoakResult& r) {
  std::string sizes;
  for (const auto& [w, h] : r.sizes) sizes += fmt::format("{}{}x{}", sizes.empty() ? "" : ", ", w, h);
  std::string t = fmt::format("soak: {} frames through one Session after {} warm-up frames, cycling over {}\n",
                              r.frames, r.warmup_frames, sizes);
  t += "| frames | p50 ms | p99 ms | mean ms | CPU p50 ms | CPU p99 ms | RSS at end MB |\n"
       "|---|---|---|---|---|---|---|\n";
  for (const SoakWindow& w : r.windows)
    t += fmt::format("| {}-{} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} | {:.2f} |\n", w.first_frame,
                     w.first_frame + w.stats.count - 1, w.stats.p50_ms, w.stats.p99_ms, w.stats.mean_ms, w.cpu.p50_ms,
                     w.cpu.p99_ms, mb(w.rss_end));
  const SoakWindow& a = r.windows.front();
  const SoakWindow& b = r.windows.back();
  t += fmt::format("RSS: {:.2f} MB after the warm-up, {:.2f} MB at the end, growth {:.3f} MB (largest window end "
                   "minus after warm-up); p99 last window / first: {:.3f} wall, {:.3f} CPU (process CPU time per "
                   "frame, which preemption does not lengthen)\n",
                   mb(r.rss_after_warmup), mb(r.rss_end), mb(r.rss_growth()), b.stats.p99_ms / a.stats.p99_ms,
                   a.cpu.p99_ms > 0 ? b.cpu.p99_ms / a.cpu.p99_ms : 0.0);
  return t;
}

}  // namespace

json report_json(const BenchReport& r) {
  const BenchOptions& o = r.options;
  json j;
  j["tool"] = "pixood bench";
  j["version"] = version();
  j["date"] = r.date;
  j["command"] = o.command;
  j["machine"] = {{"cpu_model", r.machine.cpu_model}, {"physical_cores", r.machine.physical_cores},
                  {"logical_cpus", r.machine.logical_cpus}, {"isa", r.machine.isa}, {"board", r.machine.board},
                  {"os", r.machine.os}, {"load_average_1min_before", r.load_before},
                  {"load_average_1min_after", r.load_after}};
  j["settings"] = {{"model", o.model}, {"arch", r.arch}, {"image", r.image_source}, {"image_width", r.image_width},
                   {"image_height", r.image_height}, {"encoded_bytes", r.encoded_bytes},
                   {"input_width", r.input_width}, {"input_height", r.input_height},
                   {"grid", {r.work.grid_h, r.work.grid_w}}, {"head_grid", {r.work.head_h, r.work.head_w}},
                   {"tokens", r.work.tokens}, {"label", r.label}, {"precision", name(o.precision)}, {"scoring", name(o.scoring)},
                   {"classes", r.classes}, {"backend", name(o.backend)}, {"attention", name(o.attention)}, {"threads", r.threads}, {"iters", o.iters},
                   {"warmup", o.warmup}, {"baseline", o.baseline},
                   {"baseline_iters", o.baseline ? (o.baseline_iters > 0 ? o.baseline_iters : o.iters) : 0},
                   {"energy_mode", o.energy.mode}, {"percentiles", kPercentileDefinition}};
  if (cpu_bf16(o) || cpu_int8(o)) j["settings"]["bf16_path"] = cpu_paths().bf16;
  if (cpu_int8(o)) j["settings"]["int8_path"] = cpu_paths().int8;
  j["flops"] = {{"backbone_gflop", r.work.backbone * 1e-9}, {"decoder_gflop", r.work.decoder * 1e-9},
                {"prototypes_gflop", r.work.prototypes * 1e-9}, {"total_gflop", r.work.total() * 1e-9},
                {"counted", "linear layers and attention matmuls (docs/vit.md#work-counted); prototypes 2*P*sum(K)*D"}};
  if (r.soak) {
    j["soak"] = soak_json(*r.soak);
    return j;
  }
  const json p = pipeline_json(r.pixood, r.work, r.sensors_unavailable);
  if (o.backend == BackendKind::CudaEmu) j["emulated"] = kEmulatedNote;
  if (device_backend(o))
    j["graph"] = {{"plans_captured", r.plans.graphs_captured}, {"frames_replayed", r.plans.graph_replays},
                  {"frames", o.warmup + r.pixood.frames}, {"capture_failures", r.plans.graph_failures},
                  {"capture_error", r.plans.graph_error}};
  j["stages"] = p["stages"];
  j["end_to_end"] = p["end_to_end"];
  j["end_to_end_whole_frame"] = p["end_to_end_whole_frame"];
  j["energy"] = p["energy"];
  j["memory"] = {{"peak_rss_mb", static_cast<double>(r.memory.peak_rss_bytes) / (1024.0 * 1024.0)},
                 {"source", r.memory.source}};
  if (!r.accuracy.empty()) {
    json a = json::object();
    for (const StageDeviation& d : r.accuracy) {
      a[d.stage] = {{"max_abs", d.max_abs}, {"max_ref", d.max_ref}, {"mean_abs", d.mean_abs}};
      if (d.argmax_agree >= 0) a[d.stage]["argmax_agreement"] = d.argmax_agree;
    }
    j["accuracy_vs_fp32"] = a;
  }
  if (r.fidelity) {
    json rows = json::array();
    for (const PrecisionFidelity& f : r.fidelity->rows)
      rows.push_back({{"precision", name(f.precision)}, {"ap", f.ap}, {"fpr95", f.fpr95}, {"auroc", f.auroc},
                      {"ap_delta_points", f.ap_delta_points}, {"max_abs_anomaly", f.max_abs},
                      {"mean_abs_anomaly", f.mean_abs}, {"within_bound", f.within_bound}});
    j["fidelity"] = {{"dataset", r.fidelity->dataset}, {"subset", r.fidelity->subset},
                     {"protocol", r.fidelity->protocol}, {"frames", r.fidelity->frames},
                     {"pixels", r.fidelity->pixels}, {"bound_ap_points", kFidelityApPoints},
                     {"bound_mean_abs", kFidelityMeanAbs}, {"precisions", rows}};
  }
  if (r.sessions) j["sessions"] = sessions_json(*r.sessions);
  if (r.baseline) {
    j["baseline"] = pipeline_json(*r.baseline, r.work, r.sensors_unavailable);
    j["baseline"]["description"] =
        "the original pipeline's structure: the same backbone, decoder and prototypes, then float64 N-P scoring "
        "serialised class by class (the SciPy code path) and a single-threaded upsample";
    j["speedup"] = {{"end_to_end", r.baseline->end_to_end.mean_ms / r.pixood.end_to_end.mean_ms},
                    {"end_to_end_whole_frame", r.baseline->whole_frame.mean_ms / r.pixood.whole_frame.mean_ms},
                    {"end_to_end_p50", r.baseline->end_to_end.p50_ms / r.pixood.end_to_end.p50_ms}};
  }
  return j;
}

std::string report_text(const BenchReport& r) {
  const BenchOptions& o = r.options;
  const MachineInfo& m = r.machine;
  std::string t;
  t += fmt::format("pixood bench {} ({})\n", version(), r.date);
  t += fmt::format("machine: {}, {} cores ({} logical){}; ISA {}; {}\n", m.cpu_model, m.physical_cores, m.logical_cpus,
                   m.board.empty() ? "" : ", board " + m.board, m.isa.empty() ? "-" : join(m.isa, " "), m.os);
  t += fmt::format("model: {} ({}), frame {} -> network input {}x{} ({}x{} patches, {} tokens{})\n", o.model, r.arch,
                   r.image_source, r.input_width, r.input_height, r.work.grid_w, r.work.grid_h, r.work.tokens,
                   r.work.head_h != r.work.grid_h ? fmt::format(", scored on {}x{}", r.work.head_w, r.work.head_h) : "");
  std::string classes;
  for (int c : r.classes) {
    if (!classes.empty()) classes += ',';
    classes += std::to_string(c);
  }
  t += fmt::format("settings: {} {}{}, scoring {}, classes {}, {} thread(s), {}\n", name(o.backend),
                   name(o.precision), bf16_path_note(o), name(o.scoring), classes, r.threads,
                   r.soak ? fmt::format("soak of {} frames", o.soak)
                          : fmt::format("{} iterations after {} warm-up", o.iters, o.warmup));
  if (r.load_before >= 0) {
    const bool busy = r.load_before > 0.5 * m.logical_cpus;
    t += fmt::format("load average (1 min): {:.2f} before, {:.2f} after{}\n", r.load_before, r.load_after,
                     busy ? " -- other processes share these cores: the figures are inflated and noisy" : "");
  }
  t += fmt::format("percentiles: {}\n\n", kPercentileDefinition);
  if (r.soak) return t + soak_text(*r.soak);
  if (o.backend == BackendKind::CudaEmu) t += fmt::format("NOTE: {}\n\n", kEmulatedNote);
  t += fmt::format("pixood ({} frames):\n{}", r.pixood.frames, pipeline_text(r.pixood, r.work));
  if (device_backend(o)) {
    const PlanStats& g = r.plans;
    t += g.graph_failures > 0
             ? fmt::format("  CUDA graph: capture FAILED ({}): the frames ran kernel by kernel\n", g.graph_error)
         : g.graphs_captured > 0 ? fmt::format("  CUDA graph: captured; {} of {} frames (warm-up included) replayed it\n",
                                               g.graph_replays, o.warmup + r.pixood.frames)
                                 : std::string("  CUDA graph: none (graphs off: PIXOOD_CUDA_GRAPHS=0)\n");
  }
  t += fmt::format("  peak memory: {:.1f} MB ({})\n", static_cast<double>(r.memory.peak_rss_bytes) / (1024.0 * 1024.0),
                   r.memory.source);
  t += energy_text(r.pixood.energy);
  if (r.sessions) t += sessions_text(*r.sessions);
  if (!r.accuracy.empty()) {
    t += fmt::format("\naccuracy: {} vs fp32 on the same backend, one frame (every stage's output; scoring in float64):\n",
                     name(o.precision));
    for (const StageDeviation& d : r.accuracy) {
      t += fmt::format("  {:<10} max |diff| {:.3g} (of max |fp32| {:.3g}), mean |diff| {:.3g}{}\n", d.stage, d.max_abs,
                       d.max_ref, d.mean_abs,
                       d.argmax_agree >= 0 ? fmt::format(", arg-max class agrees on {:.2f} % of patches", 100 * d.argmax_agree)
                                           : "");
    }
  }
  if (r.fidelity) t += fidelity_text(*r.fidelity);
  if (r.baseline) {
    const PipelineResult& b = *r.baseline;
    t += fmt::format("\nbaseline: the original pipeline's structure, float64 serial scoring, single-threaded upsample ({} frames):\n{}",
                     b.frames, pipeline_text(b, r.work));
    t += energy_text(b.energy);
    t += "\nTable 3 layout (end to end, the paper's figure):\n";
    t += "| Platf. | Model | Res. | Prec. | Baseline ms / FPS | pixood ms / FPS | Baseline J | pixood J |\n";
    t += "|---|---|---|---|---|---|---|---|\n";
    t += fmt::format("| {} ({} thr.) | {} | {} px | {} | {:.2f} / {:.1f} | {:.2f} / {:.1f} | {} | {} |\n", m.cpu_model,
                     r.threads, r.arch, r.label, upper(std::string(name(o.precision))), b.end_to_end.mean_ms,
                     b.end_to_end.fps, r.pixood.end_to_end.mean_ms, r.pixood.end_to_end.fps, energy_cell(b.energy),
                     energy_cell(r.pixood.energy));
    // Means, as the paper's table; the p50 ratio beside it resists the outliers of a shared machine.
    t += fmt::format("speed-up: {:.2f}x end to end, {:.2f}x whole frame (means); {:.2f}x end to end (p50)\n",
                     b.end_to_end.mean_ms / r.pixood.end_to_end.mean_ms, b.whole_frame.mean_ms / r.pixood.whole_frame.mean_ms,
                     b.end_to_end.p50_ms / r.pixood.end_to_end.p50_ms);
  }
  return t;
}

void write_report_json(const std::string& path, const BenchReport& report) {
  const std::string s = report_json(report).dump(1) + "\n";
  AtomicFile f(path);
  f.write(s.data(), s.size());
  f.commit();
}

}  // namespace pixood::bench
