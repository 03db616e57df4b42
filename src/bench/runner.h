// `pixood bench` as a library call: runs the Detector (and optionally the original pipeline's structure) on one
// fixed frame many times, and collects per-stage latency statistics, FLOP rates, peak memory and energy.
#pragma once
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "bench/accuracy.h"
#include "bench/energy/sensor.h"
#include "bench/fidelity.h"
#include "bench/flops.h"
#include "bench/machine.h"
#include "bench/memory.h"
#include "bench/sessions.h"
#include "bench/soak.h"
#include "bench/stats.h"
#include "pixood/options.h"

namespace pixood::bench {

struct BenchOptions {
  std::string model;
  std::string image;  // PNG/JPEG decoded every iteration; "" = a generated frame encoded as PNG
  int frame_width = 2048, frame_height = 1024;  // the generated frame (LostAndFound's size)
  int size = 0;       // resolution label; 0 = the model's
  int iters = 2000, warmup = 50;
  int baseline_iters = 0;  // 0 = iters
  Precision precision = Precision::FP32;
  Scoring scoring = Scoring::Lut;
  ClassSelection classes;
  BackendKind backend = BackendKind::Cpu;
  AttentionKernel attention = AttentionKernel::Own;
  int threads = 0;    // 0 = the process default
  int sessions = 1;   // > 1: also time N sessions on one model in N threads (throughput, memory)
  int soak = 0;       // > 0: instead of the timed loop, this many frames through one Session (bench/soak.h)
  int soak_window = 1000;
  bool baseline = false;
  bool accuracy = false;  // also compare every stage's output with fp32 on one frame
  // --accuracy with a labelled split (bench/fidelity.h): every other precision vs fp32 on its frames.
  std::string dataset, root, subset, protocol;
  EnergyOptions energy;
  std::string command;  // the command line, for the report
};

struct StageResult {
  std::string name;
  LatencyStats stats;
  double flop = 0;  // 0 for memory-bound stages (no FLOP count)
};

struct EnergyResult {
  std::optional<EnergyReading> reading;
  std::string absent_reason;                     // why there is no reading
  std::optional<double> j_per_frame;             // mean power × end-to-end (inference) time: the paper's figure
  std::optional<double> j_per_frame_whole;       // mean power × whole-frame time
  std::optional<double> j_per_frame_counter;     // Δcounter / frames (the whole loop: decode included)
  std::optional<double> total_j_per_frame;       // tegrastats total rail × inference time
};

struct PipelineResult {
  std::string name;  // "pixood" | "baseline"
  int frames = 0;
  std::vector<StageResult> stages;  // decode, preprocess, backbone, decoder, prototypes, scoring, upsample
  LatencyStats end_to_end;          // total − preprocess: inference only (the paper's figure)
  LatencyStats whole_frame;         // decode + preprocess + inference, wall time per iteration
  EnergyResult energy;
};

struct BenchReport {
  BenchOptions options;
  MachineInfo machine;
  std::string date;  // ISO 8601, local time
  int threads = 0;   // threads in effect (pixood's pool)
  // 1-minute load average before the first and after the last timed loop (-1: unknown): other processes on the
  // same cores inflate every figure.
  double load_before = -1, load_after = -1;
  std::string arch;  // backbone architecture name
  int label = 0;     // resolution label in effect
  std::string image_source;
  int image_width = 0, image_height = 0, input_width = 0, input_height = 0;
  size_t encoded_bytes = 0;
  std::vector<int> classes;
  StageWork work;
  MemoryUsage memory;  // after the pixood loop (before the baseline is loaded)
  PipelineResult pixood;
  PlanStats plans;  // after the pixood loop: its plans and (GPU backends) graph captures and replays
  std::optional<PipelineResult> baseline;
  std::vector<StageDeviation> accuracy;  // --accuracy: per stage vs fp32 (empty otherwise)
  std::optional<FidelityReport> fidelity;  // --accuracy --dataset: per precision on a labelled split
  std::optional<SessionsResult> sessions;  // --sessions N > 1
  std::optional<SoakResult> soak;          // --soak N: then `pixood` is empty (frames 0)
  std::string sensor;  // the energy sensor used, or ""
  std::vector<std::string> sensors_unavailable;
};

// phase ("warm-up", "pixood", "baseline warm-up", "baseline"), iterations done, iterations in the phase.
using ProgressFn = std::function<void(const std::string& phase, int64_t done, int64_t total)>;

// Throws pixood::Error for bad options (iters < 1, warmup < 0, a missing image, a bad model, --soak with
// --baseline, --accuracy or --sessions).
BenchReport run_bench(const BenchOptions& options, const ProgressFn& progress = {});

// A deterministic 8-bit RGB street-like frame (sky gradient, road, lane marks, mild noise), PNG-encoded.
std::vector<uint8_t> generated_frame_png(int width, int height);

}  // namespace pixood::bench
