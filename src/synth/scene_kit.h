// Pieces shared by the city and rail scenes: random lighting, palettes, and the inserted (anomalous) objects with
// their placement on the drivable surface.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "core/rng.h"
#include "synth/render.h"

namespace pixood::synth {

inline double uniform(Rng& rng, double lo, double hi) { return lo + (hi - lo) * rng.uniform(); }
inline int uniform_int(Rng& rng, int lo, int hi) {  // [lo, hi]
  return lo + static_cast<int>(rng.next() % static_cast<uint64_t>(hi - lo + 1));
}
inline bool chance(Rng& rng, double p) { return rng.uniform() < p; }
inline uint32_t seed32(Rng& rng) { return static_cast<uint32_t>(rng.next() >> 32); }
// `c` with each channel scaled by 1 ± `amount` (one brightness factor plus a little per channel).
Rgb jitter(Rng& rng, Rgb c, double amount);

Lighting random_lighting(Rng& rng);

// The kinds of inserted objects: shapes and textures that belong to no training class.
enum class ObjectKind : uint8_t { PlasticCrate, WoodCrate, Cardboard, Boulder, Tyre, Animal, Cone, Barrel, Sack };
inline constexpr int kObjectKinds = 9;
const char* object_kind_name(ObjectKind kind);
// The LostAndFound labelId used for the kind (crates 2–4, random hazards 8–12, the animal 24 as an "emotional
// hazard"; evaluation.md §2.1).
uint8_t laf_label_id(ObjectKind kind);

struct InsertedObject {
  ObjectKind kind = ObjectKind::Boulder;
  double X = 0, Z = 0;            // ground contact point
  double width = 0, height = 0;   // metres
  int pixels = 0;                 // visible pixels
};

// Adds one object (boxes or a billboard, and its shadow) standing at (X, Z); `size` is its nominal size in metres
// (larger objects for railways). `index` is the object's 1-based anomaly id; `label` the scene label it carries.
InsertedObject add_object(Scene& scene, Rng& rng, ObjectKind kind, double X, double Z, double size, uint8_t index,
                          uint8_t label);

// Inserts up to `count` objects: `propose` draws a position and a nominal size; an object is kept only when it
// shows at least `min_pixels` pixels and every one of them lies over the drivable surface of the scene without
// the objects (else it is withdrawn and redrawn, up to 12 tries). Calls scene.prepare(). Returns those kept.
std::vector<InsertedObject> insert_objects(Scene& scene, Rng& rng, int count, int min_pixels,
                                           const std::function<void(Rng&, double& X, double& Z, double& size)>& propose,
                                           uint8_t label);

// A soft shadow under an object of the given footprint and height, cast away from the sun.
Shadow object_shadow(const Lighting& light, double X, double Z, double width, double depth, double height,
                     double strength = 1.0);

}  // namespace pixood::synth
