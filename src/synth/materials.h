// Surface materials of the synthetic world: each class's colour statistics and texture, as a pure function of the
// surface point (so a class looks the same in every frame, at every distance).
#pragma once
#include <cstdint>

#include "synth/noise.h"

namespace pixood::synth {

enum class Material : uint8_t {
  Flat,          // the part's colour with faint noise
  Lamp,          // emissive: not lit by the scene
  Asphalt, LaneMark, Paving, Curb, Concrete, Grass, Soil, Gravel, Leaves, Bark, Facade, Roof, Glass, Metal, Fence,
  CarBody, CarCabin, Rubber, Skin, Cloth, Hair, Hood,
  Ballast, Sleeper, RailSteel,
  // Only on inserted (anomalous) objects.
  PlasticCrate, WoodPlanks, Cardboard, Rock, Fur, CowHide, ConeOrange, BarrelMetal, Canvas,
};

enum class Face : uint8_t { Ground, Top, Side, Front, Billboard };

// What a surface point is made of.
struct Part {
  Material material = Material::Flat;
  Rgb colour = {0.5f, 0.5f, 0.5f};  // the instance's base colour
  uint32_t seed = 0;                // the instance's texture seed
  uint8_t label = 0;                // the scene's native label id
};

// Where on the part: u, v in metres (ground: world X, Z; faces: from the face's lower-left corner; billboards:
// from the shape's centre bottom), the part's extent, the pixel footprint in metres, geometric shading.
struct Surface {
  double u = 0, v = 0;
  double size_u = 1, size_v = 1;
  double footprint = 0.01;
  float shade = 1;
  Face face = Face::Ground;
};

// Albedo (display-referred, about [0, 1]) of `part` at `s`, before lighting and haze.
Rgb material_colour(const Part& part, const Surface& s);

}  // namespace pixood::synth
