#include "inspect/verify_model.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cstdlib>
#include <filesystem>

#include "core/check.h"
#include "io/regular_file.h"
#include "model/model_integrity.h"
#include "model/pixood_file.h"
#include "pixood/detector.h"

namespace pixood::inspect {

namespace {

std::string mib(uint64_t bytes) { return fmt::format("{:.1f} MiB", static_cast<double>(bytes) / (1 << 20)); }

std::string join(const std::vector<int>& v) { return fmt::format("{}", fmt::join(v, ",")); }

// Runs one step; on an Error reports it FAILED and rethrows, so the command ends with the error.
template <class F>
auto step(const std::function<void(const VerifyStep&)>& report, const char* name, F&& f) {
  try {
    return f();
  } catch (const Error&) {
    report({name, "FAILED", ""});
    throw;
  }
}

}  // namespace

bool verify_model(const VerifyOptions& a, const std::function<void(const VerifyStep&)>& report) {
  if (a.skip_backbone_digest) ::setenv("PIXOOD_BACKBONE_DIGEST", "skip", 1);
  const BackboneDigest mode = backbone_digest_from_env();
  require_regular_file(a.model, "model");  // missing, a folder, a FIFO: said as such
  report({"model", "", fmt::format("{} ({} bytes)", a.model, std::filesystem::file_size(a.model))});
  const SafetensorsFile f = step(report, "format", [&] {
    SafetensorsFile file = read_safetensors(a.model);
    PIXOOD_CHECK(file.metadata.count("pixood") != 0, "{}: not a pixood model (no 'pixood' metadata entry)", a.model);
    return file;
  });
  const IntegrityCheck ic = step(report, "digests", [&] { return check_integrity(f, a.model); });
  if (ic.has_digest) {
    report({"digests", "ok",
            fmt::format("settings sha256 {}..., {} tensors ({}) each match their sha256",
                        ic.settings_sha256.substr(0, 16), ic.tensors, mib(ic.tensor_bytes))});
  } else {
    report({"digests", "NONE",
            "written before pixood recorded digests: corruption cannot be detected (--rewrite OUT adds them)"});
  }
  const PixoodFile m = step(report, "values", [&] { return model_from_safetensors(f, a.model); });
  size_t protos = 0;
  for (const Tensor& p : m.prototypes) protos += static_cast<size_t>(p.dim(0));
  report({"values", "ok",
          fmt::format("{} classes, {} decoder layers, {} prototypes, LUT {}x{}: weights finite, tables and LUT in "
                      "range",
                      m.classes.size(), m.decoder.size(), protos, m.np.lut.n_sim, m.np.lut.n_logit)});
  if (m.backbone.path.empty()) {
    report({"backbone", "ok", fmt::format("embedded ({} tensors, covered by the digests above)",
                                          m.backbone.embedded.size())});
  } else {
    const BackboneFileCheck c = step(report, "backbone", [&] {
      check_backbone_recorded(ic.has_digest, m.backbone, a.model);
      return check_backbone_file(resolve_backbone_file(a.model, m), m.backbone, a.model, mode);
    });
    if (!c.recorded) {
      report({"backbone", "NONE", fmt::format("'{}' ({}): the model records no size or digest for it", c.path,
                                              mib(c.size))});
    } else if (!c.digest_checked) {
      report({"backbone", "ok",
              fmt::format("'{}': size {} bytes matches; sha256 NOT checked (skipped by {})", c.path, c.size,
                          a.skip_backbone_digest ? "--skip-backbone-digest" : "PIXOOD_BACKBONE_DIGEST=skip")});
    } else {
      report({"backbone", "ok", fmt::format("'{}': size {} bytes and sha256 {}... match", c.path, c.size,
                                            c.sha256.substr(0, 16))});
    }
  }
  // Everything a detector checks across model and backbone: taps, widths, the backbone's own keys and values.
  step(report, "opens", [&] {
    DetectorOptions o;
    o.backend = BackendKind::Ref;
    const Detector d = Detector::open(a.model, o);
    const BackboneInfo& b = d.info().backbone;
    report({"opens", "ok",
            fmt::format("{} ({} {}, D={}, depth {}, {} heads, patch {}), taps {}", b.arch, name(b.family), b.format,
                        b.embed_dim, b.depth, b.heads, b.patch, join(d.info().taps))});
    return 0;
  });
  if (!a.rewrite.empty()) {
    write_model(a.rewrite, m);
    report({"rewrite", "ok", fmt::format("wrote {} (with digests)", a.rewrite)});
  }
  return ic.has_digest;
}

}  // namespace pixood::inspect
