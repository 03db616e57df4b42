// Camera-facing shapes of the synthetic world (trees, poles, signs, people, masts, and the anomalous objects):
// a silhouette in local metres, the part hit, and its texture coordinates.
#pragma once
#include <cstdint>

#include "synth/materials.h"

namespace pixood::synth {

enum class Shape : uint8_t {
  Tree, Bush, Pole, StreetLamp, SignPlate, TrafficLight, SignalPost, Person, Mast,
  // Anomalous objects.
  Boulder, Tyre, Animal, Cone, Barrel, Sack,
};

struct ShapeParams {
  Shape shape = Shape::Pole;
  double width = 1, height = 1;  // metres: the shape lies within [−width/2, width/2] × [0, height]
  int variant = 0;               // per-shape style (sign type, lit lamp, facing side, …)
  uint32_t seed = 0;
  Rgb colour = {0.5f, 0.5f, 0.5f}, colour2 = {0.3f, 0.3f, 0.3f}, colour3 = {0.7f, 0.55f, 0.45f};
  Material material = Material::Flat;  // main material where the shape has a choice (animals)
  uint8_t label = 0, label2 = 0;       // the main part's label and the secondary part's (a post, a trunk)
};

struct ShapeHit {
  Part part;
  Surface surface;
};

// The shape at local (lx, ly): metres from its centre line (right +) and above its base. False where it is
// transparent. `footprint` (metres per pixel) keeps thin parts at least about one pixel wide.
bool shape_hit(const ShapeParams& s, double lx, double ly, double footprint, ShapeHit& hit);

}  // namespace pixood::synth
