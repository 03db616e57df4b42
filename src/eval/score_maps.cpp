// Score-map lookup and reading with frame-naming errors.
#include "eval/score_maps.h"

#include <filesystem>
#include <map>

#include "core/check.h"
#include "core/tensor.h"
#include "io/npy.h"

namespace pixood::eval {

namespace fs = std::filesystem;

ScoreMaps::ScoreMaps(std::string dir, const std::vector<EvalFrame>& frames) : dir_(std::move(dir)) {
  PIXOOD_CHECK(fs::is_directory(dir_), "score folder '{}' is not a folder", dir_);
  std::map<std::string, int> seen;
  for (const EvalFrame& f : frames)
    if (++seen[f.name] == 2) ambiguous_.insert(f.name);
}

std::string ScoreMaps::locate(const EvalFrame& frame) const {
  const fs::path nested = fs::path(dir_) / (frame.id + ".anomaly.npy");
  if (fs::is_regular_file(nested)) return nested.string();
  const fs::path flat = fs::path(dir_) / (frame.name + ".anomaly.npy");
  if (fs::is_regular_file(flat)) {
    PIXOOD_CHECK(!ambiguous_.count(frame.name),
                 "frame {}: {} could belong to several frames named {}; put the maps at <scores>/<id>.anomaly.npy",
                 frame.id, flat.string(), frame.name);
    return flat.string();
  }
  if (nested == flat) fail("frame {}: no score map {}", frame.id, flat.string());
  fail("frame {}: no score map {} (nor {})", frame.id, flat.string(), nested.string());
}

std::vector<float> ScoreMaps::read(const EvalFrame& frame, int width, int height) const {
  const std::string path = locate(frame);
  Tensor t;
  try {
    t = read_npy(path);
  } catch (const Error& e) {
    fail("frame {}: {}", frame.id, e.what());
  }
  PIXOOD_CHECK(is_floating(t.dtype()) && t.dtype() != DType::BF16,
               "frame {}: score map {} holds {}, expected float16/32/64", frame.id, path, dtype_name(t.dtype()));
  PIXOOD_CHECK(t.rank() == 2 && t.dim(0) == height && t.dim(1) == width,
               "frame {}: score map {} has shape {}, the frame's labels are {}x{} (expected [{}, {}])", frame.id, path,
               shape_str(t.shape()), width, height, height, width);
  return t.to_f32_vector();
}

}  // namespace pixood::eval
