// `pixood fit`: trains the decoder and the prototypes, fits the Neyman–Pearson model, writes a .pixood model and
// its report (docs/fit.md).
#include <fmt/format.h>

#include <cstdio>
#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "data/training_dataset.h"
#include "fit/fit_model.h"
#include "progress.h"

namespace pixood::cli {

namespace {

struct FitArgs {
  std::string backbone, dataset, root, out, taps, rounding = "paper", split = "train", split_file, val_split,
      val_split_file, classes_file, knn_type = "condensation", eval_classes, cache;
  BackendKind backend = BackendKind::Cpu;
  int size = 1792, epochs = 30, batch = 4, prototypes = 1000, knn_epochs = 100, threads = 0, np_grid = 2000;
  double lr = 1e-4, weight_decay = 5e-4, knn_lr = 0.1;
  uint64_t seed = 42;
  bool embed_backbone = false, drop_empty_classes = false;
  int min_class_patches = 3;
};

// The options as the library takes them (the dataset description is added once the datasets are open).
FitOptions fit_options(const FitArgs& a) {
  FitOptions o;
  o.backbone = a.backbone;
  o.out = a.out;
  o.cache_dir = a.cache;
  if (!a.taps.empty()) o.taps = parse_number_list<int>(a.taps, "--taps");
  o.label = a.size;
  o.rounding = parse_rounding(a.rounding);
  o.eval_classes = a.eval_classes;
  o.decoder.epochs = a.epochs;
  o.decoder.batch = a.batch;
  o.decoder.lr = a.lr;
  o.decoder.weight_decay = a.weight_decay;
  o.prototypes.prototypes = a.prototypes;
  o.prototypes.type = parse_knn_type(a.knn_type);
  o.prototypes.epochs = a.knn_epochs;
  o.prototypes.lr = a.knn_lr;
  o.np_grid = a.np_grid;
  o.seed = a.seed;
  o.threads = a.threads;
  o.embed_backbone = a.embed_backbone;
  o.drop_empty_classes = a.drop_empty_classes;
  o.min_class_patches = a.min_class_patches;
  o.backend = a.backend;
  return o;
}

void run_fit(const FitArgs& a) {
  const DatasetKind kind = parse_dataset_kind(a.dataset);
  TrainingDatasetOptions topt;
  topt.split = a.split;
  topt.split_file = a.split_file;
  topt.classes_file = a.classes_file;
  const std::unique_ptr<TrainingDataset> train = TrainingDataset::open(kind, a.root, topt);
  std::unique_ptr<TrainingDataset> val;
  if (!a.val_split.empty() || !a.val_split_file.empty()) {
    TrainingDatasetOptions vopt = topt;
    vopt.split = a.val_split.empty() ? "val" : a.val_split;
    vopt.split_file = a.val_split_file;
    val = TrainingDataset::open(kind, a.root, vopt);
  }
  FitOptions o = fit_options(a);
  o.dataset = {{"kind", a.dataset}, {"split", a.split}, {"split_file", a.split_file},
               {"val_split", val ? (a.val_split.empty() ? "val" : a.val_split) : ""},
               {"val_split_file", a.val_split_file}, {"classes_file", a.classes_file}};
  fmt::print("training frames: {} ({} classes){}\n", train->size(), train->class_names().size(),
             val ? fmt::format(", validation frames: {}", val->size()) : "");
  std::fflush(stdout);
  PhaseProgress bars;
  o.progress = bars.callback();
  o.log = [&](const std::string& m) {
    bars.finish();
    fmt::print(stderr, "{}\n", m);
  };
  const FitSummary s = fit_model(*train, val.get(), o);
  bars.finish();
  const nlohmann::json& r = s.report;
  const auto pct = [](const nlohmann::json& v) { return v.is_null() ? std::string("n/a") : fmt::format("{:.2f} %", 100 * v.get<double>()); };
  fmt::print("model: {}\nreport: {} (+ {})\n", s.model_path, s.report_md, s.report_json);
  fmt::print("decoder mIoU ({}): {}; N-P mean per-class accuracy: {}; threshold {:.4f}\n",
             r["evaluation_split"].get<std::string>(), pct(r["decoder"]["miou"]),
             pct(r["neyman_pearson"]["mean_accuracy"]), r["threshold"]["value"].get<double>());
  fmt::print("total {:.1f} s\n", r["timings_s"]["total"].get<double>());
}

}  // namespace

void add_fit_command(CLI::App& app) {
  auto a = std::make_shared<FitArgs>();
  auto* cmd = app.add_subcommand("fit", "Train a PixOOD model (decoder, prototypes, Neyman-Pearson model) on labelled in-distribution images");
  cmd->add_option("--backbone", a->backbone, "Backbone checkpoint (.pth or .safetensors)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--dataset", a->dataset, "Dataset layout")->required()->check(CLI::IsMember({"cityscapes", "railsem19", "folder"}));
  cmd->add_option("--root", a->root, "Dataset root folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("-o,--out,--output", a->out, "Model file to write (.pixood); the report goes beside it")->required();
  add_number_option(cmd, "--size", a->size, "Resolution label S of training, stored in the model (the original: 1792)", 1);
  cmd->add_option("--taps", a->taps, "0-based tapped blocks, e.g. 2,5,8,11 (default: the last block of each quarter)");
  cmd->add_option("--rounding", a->rounding, "Side rounding to the patch size")->check(CLI::IsMember(names_of(all_roundings())));
  cmd->add_option("--split", a->split, "Training split (Cityscapes: the leftImg8bit/<split> folder)");
  cmd->add_option("--split-file", a->split_file, "Text file of training frame names to keep, one per line");
  cmd->add_option("--val-split", a->val_split,
                  "Validation split: metrics and the overlay threshold (default: none); its frames must not be "
                  "training frames");
  cmd->add_option("--val-split-file", a->val_split_file, "Text file of validation frame names");
  cmd->add_option("--classes-file", a->classes_file, "folder datasets: JSON with the class names, ignore values and id map");
  add_number_option(cmd, "--epochs", a->epochs, "Decoder epochs (the original: 30)", 0);
  add_number_option(cmd, "--batch", a->batch, "Frames per batch, decoder and prototypes (the original: 4)", 1);
  add_number_option(cmd, "--lr", a->lr, "Decoder AdamW learning rate, constant (the original: 1e-4)", 1e-12, 1e3);
  add_number_option(cmd, "--weight-decay", a->weight_decay, "Decoder AdamW weight decay (the original: 5e-4)", 0, 1e3);
  add_number_option(cmd, "--prototypes", a->prototypes, "Centres per class before the valid-centre selection", 1, 1000);
  cmd->add_option("--knn-type", a->knn_type, "Prototype objective")->check(CLI::IsMember({"condensation", "softkmeans"}));
  add_number_option(cmd, "--knn-epochs", a->knn_epochs, "Prototype epochs (the original: 100)", 0);
  add_number_option(cmd, "--knn-lr", a->knn_lr, "Prototype AdamW learning rate, cosine schedule (the original: 0.1)",
                    1e-12, 1e3);
  cmd->add_option("--eval-classes", a->eval_classes,
                  "Default classes of 1 - max stored in the model: road (train ids 0,1), all, or a list of ids/names "
                  "(default: road + sidewalk for Cityscapes names, the track classes for RailSem19 names)");
  cmd->add_option("--cache", a->cache, "Feature cache folder (default: <out>.cache); a rerun reuses the frames found there");
  add_number_option(cmd, "--np-grid", a->np_grid, "Calibration grid of the N-P tables (the original: 2000)", 2, 4000);
  add_number_option(cmd, "--seed", a->seed, "Seed of every random choice (the original: 42)");
  add_threads_option(cmd, a->threads,
                     "Threads (default: all cores); results are deterministic per seed and thread count");
  add_backend_option(cmd, a->backend, "Compute backend of the backbone and the head");
  cmd->add_flag("--embed-backbone", a->embed_backbone, "Embed the backbone's tensors in the model (default: reference the checkpoint by a relative path)");
  cmd->add_flag("--drop-empty-classes", a->drop_empty_classes, "Leave classes with fewer than --min-class-patches training patches out of the model (default: an error, as the original)");
  add_number_option(cmd, "--min-class-patches", a->min_class_patches,
                    "Training patches a class needs, checked before training (>= 3: its N-P covariance is singular "
                    "with fewer; default 3)",
                    3, 1 << 30);
  cmd->callback([a] {
    check_output_file(a->out, "--out");
    if (!a->cache.empty()) check_output_folder(a->cache, "--cache");
    if (!a->taps.empty()) (void)parse_number_list<int>(a->taps, "--taps");
    (void)parse_dataset_kind(a->dataset);
    check_fit_options(fit_options(*a));  // counts and rates in range before any data is read
    if (checks_only()) return;
    run_fit(*a);
  });
}

}  // namespace pixood::cli
