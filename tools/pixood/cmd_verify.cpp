// `pixood verify`: checks a .pixood file step by step (digests, values, backbone file, a full open) and prints
// each check; --rewrite re-saves it with digests (for files written before pixood recorded them).
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "core/check.h"
#include "model/model_integrity.h"
#include "model/pixood_model.h"
#include "pixood/detector.h"

namespace pixood::cli {

namespace {

struct VerifyArgs {
  std::string model, rewrite;
  bool skip_backbone_digest = false;
};

std::string mib(uint64_t bytes) { return fmt::format("{:.1f} MiB", static_cast<double>(bytes) / (1 << 20)); }

// Prints "name  ok  detail" or "name  FAILED" and rethrows, so the command ends with the error and exit code 1.
template <class F>
auto step(const char* name, F&& f) {
  try {
    return f();
  } catch (const Error&) {
    fmt::print("{:<9} FAILED\n", name);
    std::fflush(stdout);
    throw;
  }
}

void run_verify(const VerifyArgs& a) {
  if (a.skip_backbone_digest) ::setenv("PIXOOD_BACKBONE_DIGEST", "skip", 1);
  const BackboneDigest mode = backbone_digest_from_env();
  fmt::print("{:<9} {} ({} bytes)\n", "model", a.model, std::filesystem::file_size(a.model));
  const SafetensorsFile f = step("format", [&] {
    SafetensorsFile file = read_safetensors(a.model);
    PIXOOD_CHECK(file.metadata.count("pixood") != 0, "{}: not a pixood model (no 'pixood' metadata entry)", a.model);
    return file;
  });
  const IntegrityCheck ic = step("digests", [&] { return check_integrity(f, a.model); });
  if (ic.has_digest) {
    fmt::print("{:<9} ok  settings sha256 {}..., {} tensors ({}) each match their sha256\n", "digests",
               ic.settings_sha256.substr(0, 16), ic.tensors, mib(ic.tensor_bytes));
  } else {
    fmt::print("{:<9} NONE  written before pixood recorded digests: corruption cannot be detected (--rewrite OUT "
               "adds them)\n",
               "digests");
  }
  const PixoodModel m = step("values", [&] { return model_from_safetensors(f, a.model); });
  size_t protos = 0;
  for (const Tensor& p : m.prototypes) protos += static_cast<size_t>(p.dim(0));
  fmt::print("{:<9} ok  {} classes, {} decoder layers, {} prototypes, LUT {}x{}: weights finite, tables and LUT in "
             "range\n",
             "values", m.classes.size(), m.decoder.size(), protos, m.np.lut.n_sim, m.np.lut.n_logit);
  if (m.backbone.path.empty()) {
    fmt::print("{:<9} ok  embedded ({} tensors, covered by the digests above)\n", "backbone", m.backbone.embedded.size());
  } else {
    step("backbone", [&] {
      const std::string p = backbone_path_of(a.model, m);
      PIXOOD_CHECK(std::filesystem::is_regular_file(p), "{}: backbone file '{}' (resolved to '{}') does not exist",
                   a.model, m.backbone.path, p);
      const BackboneFileCheck c = check_backbone_file(p, m.backbone, a.model, mode);
      if (!c.recorded) {
        fmt::print("{:<9} NONE  '{}' ({}): the model records no size or digest for it\n", "backbone", p, mib(c.size));
      } else if (!c.digest_checked) {
        fmt::print("{:<9} ok  '{}': size {} bytes matches; sha256 NOT checked (skipped by {})\n", "backbone", p,
                   c.size, a.skip_backbone_digest ? "--skip-backbone-digest" : "PIXOOD_BACKBONE_DIGEST=skip");
      } else {
        fmt::print("{:<9} ok  '{}': size {} bytes and sha256 {}... match\n", "backbone", p, c.size,
                   c.sha256.substr(0, 16));
      }
      return 0;
    });
  }
  // Everything a detector checks across model and backbone: taps, widths, the backbone's own keys and values.
  step("opens", [&] {
    DetectorOptions o;
    o.backend = "ref";
    const Detector d = Detector::open(a.model, o);
    const BackboneInfo& b = d.info().backbone;
    fmt::print("{:<9} ok  {} ({} {}, D={}, depth {}, {} heads, patch {}), taps {}\n", "opens", b.arch, b.family,
               b.format, b.embed_dim, b.depth, b.heads, b.patch, join_ints(d.info().taps));
    return 0;
  });
  if (!a.rewrite.empty()) {
    write_model(a.rewrite, m);
    fmt::print("wrote {} (with digests)\n", a.rewrite);
  }
  fmt::print("{}\n", ic.has_digest ? "verified" : "valid, but without digests");
}

}  // namespace

void add_verify_command(CLI::App& app) {
  auto a = std::make_shared<VerifyArgs>();
  auto* cmd = app.add_subcommand("verify", "Check a .pixood model: its digests, every value, its backbone file's size and "
                                           "digest, and that it opens (prints each check)");
  cmd->add_option("model", a->model, "Model file (.pixood)")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--skip-backbone-digest", a->skip_backbone_digest,
                "Check only the size of a referenced backbone file, not its SHA-256 (for very large files; the "
                "output says so). Same as PIXOOD_BACKBONE_DIGEST=skip");
  cmd->add_option("--rewrite", a->rewrite, "Also write the model to this file with fresh digests (after every check "
                                           "passed; for files written before pixood recorded digests)");
  cmd->callback([a] {
    if (!a->rewrite.empty()) check_output_file(a->rewrite, "--rewrite");
    if (checks_only()) return;
    run_verify(*a);
  });
}

}  // namespace pixood::cli
