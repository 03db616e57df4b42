// `pixood bench`: per-stage latency, throughput, FLOP rates, memory and energy of the Detector on a fixed frame,
// optionally beside the original pipeline's structure (--baseline), laid out like Table 3 of the paper.
#include <fmt/format.h>

#include <memory>

#include "bench/report.h"
#include "bench/runner.h"
#include "cli_util.h"
#include "commands.h"
#include "eval/dataset_protocol.h"
#include "progress.h"

namespace pixood::cli {

namespace {

std::string command_line(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) s += (i ? " " : "") + std::string(argv[i]);
  return s;
}

void run_bench_command(bench::BenchOptions o, const std::string& json_path, int argc, char** argv) {
  o.command = command_line(argc, argv);
  PhaseProgress bars;
  const bench::BenchReport r = bench::run_bench(
      o, [&](const std::string& phase, int64_t done, int64_t total) { bars.tick(phase, done, total); });
  bars.finish();
  fmt::print("{}", bench::report_text(r));
  if (!json_path.empty()) {
    bench::write_report_json(json_path, r);
    fmt::print("wrote {}\n", json_path);
  }
}

}  // namespace

void add_bench_command(CLI::App& app, int argc, char** argv) {
  auto o = std::make_shared<bench::BenchOptions>();
  auto json = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("bench", "Latency (mean/p50/p90/p99/max), FPS, GFLOP/s, peak memory and energy per stage "
                                          "on a fixed frame; --baseline adds the original pipeline's structure");
  cmd->add_option("-m,--model", o->model, "Model file (.pixood)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-i,--image,--input", o->image, "Frame to decode and run each iteration (PNG/JPEG; default: a generated "
                                       "2048x1024 street-like frame, PNG-encoded in memory)");
  add_number_option(cmd, "--size", o->size, "Resolution label S (default: the model's)", 0);
  add_number_option(cmd, "--iters", o->iters, fmt::format("Timed iterations (default {})", o->iters), 1);
  add_number_option(cmd, "--warmup", o->warmup, fmt::format("Untimed warm-up iterations (default {})", o->warmup), 0);
  add_number_option(cmd, "--baseline-iters", o->baseline_iters, "Timed iterations of the baseline (default: --iters)", 0);
  add_precision_option(cmd, o->precision);
  add_scoring_option(cmd, o->scoring);
  add_classes_option(cmd, o->classes);
  add_backend_option(cmd, o->backend);
  add_attention_option(cmd, o->attention);
  add_threads_option(cmd, o->threads);
  add_number_option(cmd, "--sessions", o->sessions,
                    "Also time N Sessions on one Model at once, each in its own thread with --threads threads (default: "
                    "the cores divided among them), beside one Session with all their threads: frames/s and memory per "
                    "extra Session (default 1)",
                    1);
  add_number_option(cmd, "--soak", o->soak,
                    "Instead of the timed loop: this many frames through one Session, cycling over three frame sizes; "
                    "prints RSS after the warm-up and at the end and, per window, p50/p99 of the wall and the process "
                    "CPU time",
                    0);
  add_number_option(cmd, "--soak-window", o->soak_window,
                    fmt::format("Frames per --soak window (default {})", o->soak_window), 1);
  cmd->add_option("--json", *json, "Also write the results as JSON to this file");
  cmd->add_flag("--baseline", o->baseline, "Also time the original pipeline's structure (float64 serial scoring, "
                                           "single-threaded upsample) in the same run and print the speed-up");
  cmd->add_flag("--accuracy", o->accuracy, "Also run one frame in fp32 and print each stage's largest deviation "
                "from it (features, logits, similarities, scores, anomaly map)");
  std::string datasets;  // the registered ones (eval/dataset_protocol.h), as pixood eval lists them
  for (const std::string& n : eval::dataset_names()) datasets += (datasets.empty() ? "" : " | ") + n;
  cmd->add_option("--dataset", o->dataset, "With --accuracy: a labelled split (eval's " + datasets +
                  ") on which every other precision of the backend is compared with fp32: AP, FPR95, "
                  "the AP difference and max / mean |Δ anomaly|");
  cmd->add_option("--root", o->root, "With --dataset: its root folder")->check(CLI::ExistingDirectory);
  cmd->add_option("--subset,--split", o->subset, "With --dataset: the subset (as pixood eval's; default the dataset's)");
  cmd->add_option("--protocol", o->protocol, "With --dataset: one protocol (as pixood eval's; default the first)");
  cmd->add_option("--energy", o->energy.mode, "Energy sensor: auto, none, nvml, tegrastats, rapl")
      ->check(CLI::IsMember({"auto", "none", "nvml", "tegrastats", "rapl"}))
      ->capture_default_str();
  cmd->add_option("--tegrastats-log", o->energy.tegrastats_log,
                  "Read Jetson power from the lines appended to this tegrastats log during the run");
  add_number_option(cmd, "--gpu", o->energy.gpu_index, "NVML: GPU index (default 0)", 0, 1023);
  cmd->callback([o, json, argc, argv] {
    if (!json->empty()) check_output_file(*json, "--json");
    if (checks_only()) return;
    run_bench_command(*o, *json, argc, argv);
  });
}

}  // namespace pixood::cli
