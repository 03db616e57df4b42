// One synthetic frame by kind, and the anomaly label maps derived from it (LostAndFound, OSDaR-AR masks).
#include "core/check.h"
#include "io/text_util.h"
#include "synth/scenes.h"
#include "synth/synth.h"

namespace pixood {

SynthKind parse_synth_kind(const std::string& name) {
  if (name == "city") return SynthKind::City;
  if (name == "rail") return SynthKind::Rail;
  fail("unknown synth kind '{}' (expected city or rail)", printable(name));
}

int synth_default_width(SynthKind) { return 640; }
int synth_default_height(SynthKind kind) { return kind == SynthKind::City ? 320 : 360; }

SynthFrame render_synth_frame(SynthKind kind, int width, int height, uint64_t seed, bool anomalies) {
  PIXOOD_CHECK(width >= 32 && height >= 32 && width <= 8192 && height <= 8192,
               "synth: frame size {}x{} outside 32..8192", width, height);
  synth::SceneFrame f = kind == SynthKind::City ? synth::render_city_frame(width, height, seed, anomalies)
                                                : synth::render_rail_frame(width, height, seed, anomalies);
  PIXOOD_CHECK(!anomalies || !f.objects.empty(),
               "synth: no object fits on the drivable surface of a {}x{} frame (seed {}); use a larger frame", width,
               height, seed);
  SynthFrame out;
  out.width = f.image.width, out.height = f.image.height;
  out.rgb = std::move(f.image.rgb);
  out.labels = std::move(f.image.labels);
  out.anomaly = std::move(f.image.anomaly);
  out.drivable = std::move(f.image.drivable);
  for (const synth::InsertedObject& o : f.objects) {
    out.object_label_ids.push_back(synth::laf_label_id(o.kind));
    out.object_kinds.emplace_back(synth::object_kind_name(o.kind));
  }
  return out;
}

std::vector<uint8_t> laf_label_ids(const SynthFrame& frame) {
  std::vector<uint8_t> ids(frame.labels.size(), 0);
  for (size_t p = 0; p < ids.size(); ++p) {
    const uint8_t k = frame.anomaly[p];
    if (k > 0) {
      PIXOOD_CHECK(k <= frame.object_label_ids.size(), "laf_label_ids: object {} of {}", k, frame.object_label_ids.size());
      ids[p] = frame.object_label_ids[k - 1u];
    } else if (frame.drivable[p] && frame.labels[p] == synth::city_id::kRoad) {
      ids[p] = 1;
    }
  }
  return ids;
}

std::vector<uint8_t> laf_train_ids(const SynthFrame& frame) {
  std::vector<uint8_t> ids = laf_label_ids(frame);
  for (uint8_t& v : ids) v = v == 0 ? 255 : (v == 1 ? 1 : 2);
  return ids;
}

std::vector<uint8_t> obstacle_mask(const SynthFrame& frame) {
  std::vector<uint8_t> mask(frame.anomaly.size());
  for (size_t p = 0; p < mask.size(); ++p) mask[p] = frame.anomaly[p] ? 255 : 0;
  return mask;
}

}  // namespace pixood
