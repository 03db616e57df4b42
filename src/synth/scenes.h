// The two synthetic worlds: a city street (Cityscapes labelIds) and a railway line (RailSem19 ids), one frame per seed.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include "synth/noise.h"
#include "synth/render.h"
#include "synth/scene_kit.h"

namespace pixood::synth {

struct SceneFrame {
  Rendered image;                       // labels: Cityscapes labelIds (city) or RailSem19 ids (rail)
  std::vector<InsertedObject> objects;  // anomaly id k ↔ objects[k − 1]
};

// A whole frame from `seed`. With `anomalies`, 1–3 unknown objects (at least one) stand on the drivable surface
// (city: the road; rail: the ego track); their pixels carry the void label (city 0 "unlabeled", rail 255).
SceneFrame render_city_frame(int width, int height, uint64_t seed, bool anomalies);
SceneFrame render_rail_frame(int width, int height, uint64_t seed, bool anomalies);

// Where a frame's anomaly objects go: 1..max_count of them at depths in [z_min, z_max] (nearer more often), each at
// `lateral(rng, Z)` with a nominal size in [size_lo, size_hi]; their pixels carry `label`.
struct ObjectPlacement {
  double z_min = 0, z_max = 0;
  int max_count = 1;
  std::function<double(Rng&, double Z)> lateral;
  double size_lo = 0, size_hi = 0;
  uint8_t label = 0;
};

// The frame loop both scene kinds share. Attempt k draws from Rng(mix64(rng_seed + k·0x51ed2701)): `build(scene,
// rng)` lays out the scene; with `anomalies`, objects go where `place(scene)` says, and a frame where none fits is
// drawn again (up to 20 times); then the frame is rendered.
template <class SceneT, class Build, class Place>
SceneFrame render_scene_frame(int width, int height, uint64_t rng_seed, uint64_t scene_seed, bool anomalies,
                              Build build, Place place) {
  for (uint64_t attempt = 0;; ++attempt) {
    Rng rng(mix64(rng_seed + attempt * 0x51ed2701ULL));
    SceneT scene;
    scene.seed = scene_seed;
    build(scene, rng);
    scene.prepare(width, height);
    SceneFrame frame;
    if (anomalies) {
      const ObjectPlacement p = place(scene);
      const int count = uniform_int(rng, 1, p.max_count);
      frame.objects = insert_objects(
          scene, rng, count, std::max(6, width * height / 16000),
          [&](Rng& r, double& X, double& Z, double& size) {
            Z = p.z_min + (p.z_max - p.z_min) * std::pow(r.uniform(), 1.5);  // nearer more often
            X = p.lateral(r, Z);
            size = uniform(r, p.size_lo, p.size_hi);
          },
          p.label);
      if (frame.objects.empty() && attempt < 20) continue;
    }
    frame.image = render(scene);
    return frame;
  }
}

// Cityscapes labelIds the city scene uses.
namespace city_id {
inline constexpr uint8_t kUnlabeled = 0, kEgo = 1, kStatic = 4, kDynamic = 5, kRoad = 7, kSidewalk = 8, kParking = 9,
                         kBuilding = 11, kWall = 12, kFence = 13, kPole = 17, kTrafficLight = 19, kTrafficSign = 20,
                         kVegetation = 21, kTerrain = 22, kSky = 23, kPerson = 24, kCar = 26, kTruck = 27, kBus = 28;
}
// RailSem19 ids the rail scene uses (docs/ground-truth.md#railsem19).
namespace rail_id {
inline constexpr uint8_t kRoad = 0, kSidewalk = 1, kConstruction = 2, kFence = 4, kPole = 5, kTrafficLight = 6,
                         kTrafficSign = 7, kVegetation = 8, kTerrain = 9, kSky = 10, kHuman = 11, kRailTrack = 12,
                         kCar = 13, kTrackbed = 15, kRailRaised = 17, kRailEmbedded = 18, kVoid = 255;
}

}  // namespace pixood::synth
