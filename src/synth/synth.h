// `pixood synth`: a procedural world (city streets or railway lines) written in the real dataset layouts, with
// an optional anomaly split of unknown objects on the drivable surface (docs/synthetic-world.md).
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace pixood {

enum class SynthKind { City, Rail };
// "city" | "rail"; throws naming the valid kinds.
SynthKind parse_synth_kind(const std::string& name);
// The default frame size: city 640×320 (Cityscapes' 2:1), rail 640×360 (RailSem19's 16:9).
int synth_default_width(SynthKind kind);
int synth_default_height(SynthKind kind);

// One generated frame.
struct SynthFrame {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;       // [H, W, 3]
  std::vector<uint8_t> labels;    // [H, W] city: Cityscapes labelIds; rail: RailSem19 ids (255 void)
  std::vector<uint8_t> anomaly;   // [H, W] 0 = none, k = the k-th inserted object
  std::vector<uint8_t> drivable;  // [H, W] 1 where the scene without the objects shows the drivable surface
                                  // (city: the road; rail: the ego track's rails, sleepers and ballast)
  std::vector<uint8_t> object_label_ids;  // per inserted object: its LostAndFound labelId (2–24)
  std::vector<std::string> object_kinds;  // per inserted object: "boulder", "plastic crate", …
};

// Deterministic in (kind, size, seed, anomalies); anomaly frames hold at least one object.
SynthFrame render_synth_frame(SynthKind kind, int width, int height, uint64_t seed, bool anomalies);

// LostAndFound labels of a city anomaly frame (docs/ground-truth.md). labelIds: 0 background (off the road, the
// ego vehicle), 1 free space (road), the object's labelId on object pixels. labelTrainIds: 255, 1, 2 likewise.
std::vector<uint8_t> laf_label_ids(const SynthFrame& frame);
std::vector<uint8_t> laf_train_ids(const SynthFrame& frame);
// The OSDaR-AR-style obstacle mask: 255 on object pixels, 0 elsewhere.
std::vector<uint8_t> obstacle_mask(const SynthFrame& frame);

struct SynthOptions {
  SynthKind kind = SynthKind::City;
  std::string out;          // output folder: created; an existing one must be empty or hold an earlier synth run
  int frames = 60;          // training frames
  int val_frames = -1;      // validation frames; −1: max(1, frames / 5)
  bool anomalies = false;   // also write the anomaly split under <out>/anomalies
  int anomaly_frames = -1;  // −1: max(1, frames / 3)
  uint64_t seed = 0;
  int width = 0, height = 0;  // 0: the kind's default
};

struct SynthSummary {
  int train = 0, val = 0, anomaly = 0;
  int width = 0, height = 0;
  std::string root;          // the training dataset's root (= out)
  std::string anomaly_root;  // <out>/anomalies, or empty
};

// Checks the options and returns the counts and sizes a run would write (nothing is written).
SynthSummary plan_synthetic_world(const SynthOptions& options);
// Writes every frame (in parallel; the bytes do not depend on the thread count) plus README.md, synth.json and,
// for rail, rs19-config.json and splits/{train,val}.txt. `progress(done, total)` is called after each frame, one
// call at a time. Errors: a bad option, an unwritable or foreign non-empty output folder.
SynthSummary write_synthetic_world(const SynthOptions& options,
                                   const std::function<void(int done, int total)>& progress = {});

}  // namespace pixood
