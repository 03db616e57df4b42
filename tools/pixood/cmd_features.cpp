// `pixood features`: backbone patch features of one image, written as [L, h, w, D] float32 .npy.
#include <fmt/format.h>

#include "cli_util.h"
#include "commands.h"
#include "pixood/backbone.h"
#include "inspect/features.h"

namespace pixood::cli {

namespace {

struct FeaturesArgs {
  std::string backbone, arch, image, out, dump_input, rounding = "paper", taps;
  std::string pos_interp;
  BackendKind backend = BackendKind::Cpu;
  Precision precision = Precision::FP32;
  int size = 0, repeat = 0, threads = 0, heads = 0;
};

void run_features(const FeaturesArgs& a) {
  BackboneOptions opt;
  opt.arch = a.arch;
  opt.heads = a.heads;
  if (!a.pos_interp.empty()) opt.pos_interp = parse_pos_interp(a.pos_interp);
  opt.backend = a.backend;
  opt.precision = a.precision;
  opt.threads = a.threads;
  Backbone bb = Backbone::load(a.backbone, opt);
  inspect::FeaturesRequest r;
  r.image = a.image;
  r.out = a.out;
  r.dump_input = a.dump_input;
  r.label = a.size;
  r.rounding = parse_rounding(a.rounding);
  if (!a.taps.empty()) r.taps = parse_number_list<int>(a.taps, "--taps");
  r.repeat = a.repeat;
  const inspect::FeaturesResult f = inspect::write_features(bb, r);
  fmt::print("grid: {} {}\n", f.grid_h, f.grid_w);
  if (a.repeat > 0) {
    fmt::print("backbone_ms: {:.3f}\n", f.backbone_ms);
    fmt::print("peak_rss_mb: {:.1f}\n", f.peak_rss_mb);
  }
}

}  // namespace

void add_features_command(CLI::App& app) {
  auto a = std::make_shared<FeaturesArgs>();
  auto* cmd = app.add_subcommand("features", "Extract normalised patch features of tapped backbone blocks (.npy [L, h, w, D])");
  cmd->add_option("--backbone", a->backbone, "Backbone checkpoint: original .pth or Hugging Face .safetensors")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("--arch", a->arch, "Named architecture (dinov2_vits14, dinov2_vits14_reg, dinov3_vits16, ...); default: from the file");
  cmd->add_option("-i,--image,--input", a->image, "Input image (PNG or JPEG)")->required()->check(CLI::ExistingFile);
  add_number_option(cmd, "--size", a->size, "Resolution label S: the longest side after resizing", 1)->required();
  cmd->add_option("--rounding", a->rounding, "Side rounding: paper (each side down to a multiple of the patch) or original (S must be a multiple)")
      ->check(CLI::IsMember(names_of(all_roundings())));
  cmd->add_option("--taps", a->taps, "Comma-separated 0-based block indices (default: last block of each quarter, 2,5,8,11 for ViT-S)");
  cmd->add_option("-o,--out,--output", a->out, "Output .npy, float32 [L, h, w, D]")->required();
  add_number_option(cmd, "--repeat", a->repeat, "Time N more forward passes after a warm-up; prints backbone_ms (median)",
                    0, 1'000'000);
  cmd->add_option("--dump-input", a->dump_input, "Also write the preprocessed [3, H, W] input tensor (.npy)");
  add_backend_option(cmd, a->backend);
  add_precision_option(cmd, a->precision);
  add_threads_option(cmd, a->threads);
  add_number_option(cmd, "--heads", a->heads,
                    "Attention heads (default: what the file states: config.json beside it, pixood's metadata in it, "
                    "DINOv3's RoPE periods; else a named architecture of its width, with a warning)",
                    0);
  cmd->add_option("--pos-interp", a->pos_interp, "DINOv2 position-grid resampling override")
      ->check(CLI::IsMember(names_of(all_pos_interps())));
  cmd->callback([a] {
    check_output_file(a->out, "--out");
    if (!a->dump_input.empty()) check_output_file(a->dump_input, "--dump-input");
    if (!a->taps.empty()) (void)parse_number_list<int>(a->taps, "--taps");
    if (checks_only()) return;
    run_features(*a);
  });
}

}  // namespace pixood::cli
