// The two synthetic worlds: a city street (Cityscapes labelIds) and a railway line (RailSem19 ids), one frame per seed.
#pragma once
#include <cstdint>
#include <vector>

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

// Cityscapes labelIds the city scene uses.
namespace city_id {
inline constexpr uint8_t kUnlabeled = 0, kEgo = 1, kStatic = 4, kDynamic = 5, kRoad = 7, kSidewalk = 8, kParking = 9,
                         kBuilding = 11, kWall = 12, kFence = 13, kPole = 17, kTrafficLight = 19, kTrafficSign = 20,
                         kVegetation = 21, kTerrain = 22, kSky = 23, kPerson = 24, kCar = 26, kTruck = 27, kBus = 28;
}
// RailSem19 ids the rail scene uses (evaluation.md §3.2).
namespace rail_id {
inline constexpr uint8_t kRoad = 0, kSidewalk = 1, kConstruction = 2, kFence = 4, kPole = 5, kTrafficLight = 6,
                         kTrafficSign = 7, kVegetation = 8, kTerrain = 9, kSky = 10, kHuman = 11, kRailTrack = 12,
                         kCar = 13, kTrackbed = 15, kRailRaised = 17, kRailEmbedded = 18, kVoid = 255;
}

}  // namespace pixood::synth
