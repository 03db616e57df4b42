// Material textures: per-class colour, grain, tiles, windows, stones, leaves; fine detail fades with distance.
#include "synth/materials.h"

#include <cmath>

namespace pixood::synth {
namespace {

// 1 when a feature of `size` metres spans ≥ 3.5 pixels, 0 below 1.5 pixels: detail smaller than that averages out.
float detail(double size, double footprint) {
  return static_cast<float>(std::clamp((size / std::max(footprint, 1e-6) - 1.5) / 2.0, 0.0, 1.0));
}

// Distance (metres) from `x` to the nearest multiple of `period`.
double to_grid(double x, double period) {
  const double r = x - period * std::floor(x / period);
  return std::min(r, period - r);
}

// Mean-preserving modulation of `c` by noise n ∈ [−1, 1] with relative amplitude `a`.
Rgb vary(Rgb c, float n, float a) { return c * (1 + a * n); }

Rgb asphalt(const Part& p, const Surface& s) {
  const float patches = fbm(s.u, s.v, p.seed, 0.12, 2);
  const float grain = fbm(s.u, s.v, p.seed + 1, 4.0, 4, s.footprint);
  const float cracks = fbm(s.u, s.v, p.seed + 2, 0.6, 3, s.footprint);
  Rgb c = vary(p.colour, patches, 0.07f);
  c = vary(c, grain, 0.10f);
  if (std::fabs(cracks) < 0.03f) c = c * (1 - 0.35f * detail(0.05, s.footprint));
  return c;
}

Rgb lane_mark(const Part& p, const Surface& s) {
  const float wear = clamp01(0.5f + fbm(s.u, s.v, p.seed + 3, 1.5, 3, s.footprint));
  return mix(vary(p.colour, fbm(s.u, s.v, p.seed, 6.0, 2, s.footprint), 0.05f), {0.33f, 0.33f, 0.34f}, 0.35f * wear);
}

Rgb paving(const Part& p, const Surface& s) {
  const double tile = 0.3 + 0.1 * static_cast<double>(p.seed % 3);
  const auto tu = static_cast<int64_t>(std::floor(s.u / tile)), tv = static_cast<int64_t>(std::floor(s.v / tile));
  Rgb c = p.colour * (0.93f + 0.14f * hash_unit(p.seed, tu, tv));
  c = vary(c, fbm(s.u, s.v, p.seed + 1, 5.0, 3, s.footprint), 0.06f);
  const bool joint = to_grid(s.u, tile) < 0.012 || to_grid(s.v, tile) < 0.012;
  // Joints are sub-pixel far away: blend their average darkening in rather than aliasing them.
  const float d = detail(0.024, s.footprint);
  return c * (joint ? 1 - 0.4f * d : 1 - 0.08f * (1 - d));
}

Rgb concrete(const Part& p, const Surface& s) {
  Rgb c = vary(p.colour, fbm(s.u, s.v, p.seed, 0.4, 3), 0.06f);
  return vary(c, fbm(s.u, s.v, p.seed + 1, 8.0, 3, s.footprint), 0.07f);
}

Rgb grass(const Part& p, const Surface& s) {
  const float dry = clamp01(0.5f + 0.8f * fbm(s.u, s.v, p.seed, 0.15, 3));
  Rgb c = mix(p.colour, {0.50f, 0.47f, 0.26f}, 0.5f * dry);
  c = vary(c, fbm(s.u, s.v, p.seed + 1, 6.0, 4, s.footprint), 0.16f);
  if (fbm(s.u, s.v, p.seed + 2, 0.5, 2) < -0.6f) c = mix(c, {0.42f, 0.35f, 0.26f}, 0.6f);
  return c;
}

Rgb gravel(const Part& p, const Surface& s, double stone) {
  uint64_t id = 0;
  const float d = cell_noise(s.u / stone, s.v / stone, p.seed, &id);
  const float k = detail(stone, s.footprint);
  const float tone = static_cast<float>(id >> 40) / 16777216.0f;
  Rgb stone_colour = p.colour * (0.72f + 0.56f * tone);
  stone_colour = mix(stone_colour, {p.colour.r * 1.1f, p.colour.g * 0.9f, p.colour.b * 0.75f}, (id & 3) == 0 ? 0.5f : 0);
  const Rgb near = stone_colour * (d > 0.55f ? 0.55f : 1.0f - 0.25f * d);
  const Rgb far = vary(p.colour * 0.92f, fbm(s.u, s.v, p.seed + 1, 1.0, 3, s.footprint), 0.08f);
  return mix(far, near, k);
}

Rgb leaves(const Part& p, const Surface& s) {
  uint64_t id = 0;
  const double size = 0.12;
  const float d = cell_noise(s.u / size, s.v / size, p.seed, &id);
  const float k = detail(size, s.footprint);
  const float tone = static_cast<float>(id >> 40) / 16777216.0f;
  Rgb leaf = p.colour * (0.6f + 0.9f * tone);
  if ((id & 7) == 0) leaf = mix(leaf, {0.35f, 0.45f, 0.12f}, 0.6f);
  leaf = leaf * (d > 0.6f ? 0.45f : 1.0f);
  const Rgb far = vary(p.colour, fbm(s.u, s.v, p.seed + 1, 1.5, 3, s.footprint), 0.3f);
  Rgb c = mix(far, leaf, k);
  return vary(c, fbm(s.u, s.v, p.seed + 2, 0.6, 2), 0.25f);
}

Rgb facade(const Part& p, const Surface& s) {
  const uint32_t h = p.seed;
  const double floor_h = 2.9 + 0.4 * ((h >> 3) % 3) * 0.5;
  const double bay = 2.4 + 0.5 * ((h >> 5) % 4);
  const double win_w = bay * (0.38 + 0.08 * ((h >> 7) % 3)), win_h = 1.3 + 0.2 * ((h >> 9) % 3);
  Rgb wall = vary(p.colour, fbm(s.u, s.v, h, 0.8, 3, s.footprint), 0.05f);
  wall = vary(wall, fbm(s.u, s.v, h + 1, 0.07, 2), 0.06f);
  const double fl = std::floor(s.v / floor_h), in_v = s.v - fl * floor_h;
  const double in_u = s.u - bay * std::floor(s.u / bay) - (bay - win_w) / 2;
  const bool ground_floor = fl == 0 && ((h >> 11) & 1);
  const double top_margin = s.size_v - s.v;
  if (top_margin < 0.6) return wall * 0.85f;  // cornice
  if (std::fabs(in_v - floor_h + 0.05) < 0.12) return wall * 0.9f;  // floor band
  const double ww = ground_floor ? bay * 0.8 : win_w, wh = ground_floor ? 2.2 : win_h;
  const double wu = ground_floor ? s.u - bay * std::floor(s.u / bay) - bay * 0.1 : in_u;
  const double wv = in_v - (ground_floor ? 0.4 : 0.9);
  if (wu < 0 || wu > ww || wv < 0 || wv > wh || s.u < 0.6 || s.u > s.size_u - 0.6) return wall;
  const float k = detail(0.08, s.footprint);
  if (wu < 0.07 || wu > ww - 0.07 || wv < 0.07 || wv > wh - 0.07) return mix(wall, {0.78f, 0.77f, 0.74f}, 0.7f * k);
  const float pane = hash_unit(h, static_cast<int64_t>(std::floor(s.u / bay)), static_cast<int64_t>(fl));
  Rgb glass = mix(Rgb{0.12f, 0.15f, 0.19f}, Rgb{0.45f, 0.52f, 0.6f}, static_cast<float>(0.15 + 0.5 * wv / wh) * pane);
  if (pane > 0.85f) glass = {0.55f, 0.48f, 0.32f};  // curtains
  return mix(wall * 0.6f, glass, 0.4f + 0.6f * detail(0.3, s.footprint));
}

Rgb car_body(const Part& p, const Surface& s) {
  const double fu = s.u / s.size_u, fv = s.v / s.size_v;
  Rgb paint = vary(p.colour, fbm(s.u, s.v, p.seed, 2.0, 2), 0.04f);
  if (fv > 0.82) paint = paint * 1.12f + grey(0.04f);
  if (s.face == Face::Front) {
    if (fv < 0.28) return grey(0.12f);  // bumper
    if (fv > 0.55 && fv < 0.75 && (fu < 0.17 || fu > 0.83)) return {0.75f, 0.08f, 0.06f};
    if (fv > 0.3 && fv < 0.45 && fu > 0.38 && fu < 0.62) return {0.85f, 0.85f, 0.8f};  // plate
    return paint;
  }
  if (s.face == Face::Side) {
    for (double wu : {0.19, 0.81}) {
      const double du = (fu - wu) * s.size_u, dv = s.v - 0.33;
      const double r = std::sqrt(du * du + dv * dv);
      if (r < 0.33) return r < 0.2 ? grey(0.55f) : grey(0.06f);
    }
    if (s.v < 0.25) return grey(0.1f);
    if (std::fabs(fv - 0.6) < 0.015 * detail(0.03, s.footprint) + 0.003) return paint * 0.7f;
  }
  return paint;
}

Rgb car_cabin(const Part& p, const Surface& s) {
  const double border = s.face == Face::Side ? 0.12 : 0.1;
  const bool pillar = s.u < border || s.u > s.size_u - border || s.v > s.size_v - 0.08 || s.v < 0.05 ||
                      (s.face == Face::Side && std::fabs(s.u - s.size_u * 0.5) < 0.06);
  if (s.face == Face::Top || pillar) return p.colour * 0.95f;
  const float sky = static_cast<float>(s.v / s.size_v);
  return mix(Rgb{0.06f, 0.07f, 0.09f}, Rgb{0.32f, 0.36f, 0.42f}, 0.6f * sky);
}

Rgb plastic_crate(const Part& p, const Surface& s) {
  const Rgb body = vary(p.colour, fbm(s.u, s.v, p.seed, 3.0, 2, s.footprint), 0.05f);
  const double border = 0.04;
  if (s.u < border || s.u > s.size_u - border || s.v < border || s.v > s.size_v - border) return body * 1.08f;
  const double su = s.u - 0.11 * std::floor(s.u / 0.11), sv = s.v - 0.06 * std::floor(s.v / 0.06);
  const bool slot = su > 0.02 && su < 0.09 && sv > 0.015 && sv < 0.045;
  const float k = detail(0.03, s.footprint);
  return slot ? mix(body * 0.7f, grey(0.03f), k) : body * (1 - 0.15f * (1 - k));
}

Rgb wood_planks(const Part& p, const Surface& s) {
  const double plank = 0.1 + 0.04 * (p.seed % 2);
  const auto idx = static_cast<int64_t>(std::floor(s.v / plank));
  Rgb c = p.colour * (0.85f + 0.3f * hash_unit(p.seed, idx, 0));
  c = vary(c, fbm(s.u * 1.2, s.v * 25.0, p.seed + static_cast<uint64_t>(idx), 1.0, 3, s.footprint * 25), 0.14f);
  if (to_grid(s.v, plank) < 0.008) c = c * (1 - 0.55f * detail(0.016, s.footprint));
  if (s.u < 0.03 || s.u > s.size_u - 0.03) c = c * 0.8f;
  return c;
}

Rgb rock(const Part& p, const Surface& s) {
  Rgb c = vary(p.colour, fbm(s.u, s.v, p.seed, 2.5, 5, s.footprint), 0.22f);
  const float ridge = std::fabs(fbm(s.u, s.v, p.seed + 1, 3.0, 3, s.footprint));
  if (ridge < 0.05f) c = c * (1 - 0.45f * detail(0.02, s.footprint));
  if (fbm(s.u, s.v, p.seed + 2, 4.0, 2) > 0.7f) c = mix(c, {0.62f, 0.6f, 0.38f}, 0.5f);  // lichen
  return c;
}

Rgb fur(const Part& p, const Surface& s) {
  const Rgb belly = mix(p.colour, {0.8f, 0.72f, 0.6f}, 0.45f);
  Rgb c = mix(belly, p.colour, static_cast<float>(smoothstep(0.35, 0.75, s.v / s.size_v)));
  return vary(c, fbm(s.u * 3.0, s.v * 9.0, p.seed, 2.0, 4, s.footprint * 9), 0.18f);
}

Rgb cow_hide(const Part& p, const Surface& s) {
  const bool patch = fbm(s.u, s.v, p.seed, 1.6, 3) > 0.15f;
  const Rgb c = patch ? Rgb{0.08f, 0.07f, 0.07f} : Rgb{0.86f, 0.84f, 0.8f};
  return vary(c, fbm(s.u, s.v, p.seed + 1, 12.0, 2, s.footprint), 0.06f);
}

Rgb cone_orange(const Part& p, const Surface& s) {
  const double fv = s.v / s.size_v;
  if ((fv > 0.35 && fv < 0.47) || (fv > 0.6 && fv < 0.69)) return grey(0.9f);
  return vary(p.colour, fbm(s.u, s.v, p.seed, 6.0, 2, s.footprint), 0.05f);
}

Rgb barrel_metal(const Part& p, const Surface& s) {
  const double fv = s.v / s.size_v;
  Rgb c = vary(p.colour, fbm(s.u, s.v, p.seed, 3.0, 3, s.footprint), 0.08f);
  if (std::fabs(fv - 0.33) < 0.025 || std::fabs(fv - 0.66) < 0.025 || fv > 0.95) c = c * 0.7f;
  if (fbm(s.u, s.v, p.seed + 1, 2.0, 3) > 0.55f) c = mix(c, {0.45f, 0.25f, 0.12f}, 0.7f);  // rust
  return c;
}

Rgb canvas(const Part& p, const Surface& s) {
  const float weave = detail(0.01, s.footprint) *
                      static_cast<float>(std::sin(s.u * 600) * std::sin(s.v * 600)) * 0.06f;
  Rgb c = vary(p.colour, fbm(s.u, s.v, p.seed, 3.0, 2), 0.12f);
  return c * (1 + weave);
}

}  // namespace

Rgb material_colour(const Part& p, const Surface& s) {
  switch (p.material) {
    case Material::Flat:
    case Material::Lamp: return vary(p.colour, fbm(s.u, s.v, p.seed, 3.0, 2, s.footprint), 0.03f);
    case Material::Asphalt: return asphalt(p, s);
    case Material::LaneMark: return lane_mark(p, s);
    case Material::Paving: return paving(p, s);
    case Material::Curb:
    case Material::Concrete: return concrete(p, s);
    case Material::Grass: return grass(p, s);
    case Material::Soil: return vary(p.colour, fbm(s.u, s.v, p.seed, 1.5, 4, s.footprint), 0.15f);
    case Material::Gravel: return gravel(p, s, 0.05);
    case Material::Ballast: return gravel(p, s, 0.06);
    case Material::Leaves: return leaves(p, s);
    case Material::Bark: return vary(p.colour, fbm(s.u * 6.0, s.v * 0.8, p.seed, 2.0, 3), 0.2f);
    case Material::Facade: return facade(p, s);
    case Material::Roof: return vary(p.colour, fbm(s.u, s.v, p.seed, 1.0, 3, s.footprint), 0.1f);
    case Material::Glass: {
      const float t = static_cast<float>(s.v / std::max(s.size_v, 1e-6));
      return mix(Rgb{0.07f, 0.08f, 0.1f}, Rgb{0.35f, 0.4f, 0.46f}, 0.7f * t);
    }
    case Material::Metal: return vary(p.colour, fbm(s.u, s.v, p.seed, 2.0, 3, s.footprint), 0.06f);
    case Material::Fence: {
      const float k = detail(0.03, s.footprint);
      const bool bar = to_grid(s.u, 0.12) < 0.015 || s.v < 0.08 || s.v > s.size_v - 0.06;
      return bar ? p.colour : mix(p.colour * 0.55f, p.colour * 0.3f + Rgb{0.06f, 0.1f, 0.04f}, k);
    }
    case Material::CarBody: return car_body(p, s);
    case Material::CarCabin: return car_cabin(p, s);
    case Material::Rubber: return vary(p.colour, fbm(s.u, s.v, p.seed, 8.0, 2, s.footprint), 0.08f);
    case Material::Skin: return vary(p.colour, fbm(s.u, s.v, p.seed, 10.0, 2, s.footprint), 0.04f);
    case Material::Cloth: return vary(p.colour, fbm(s.u, s.v, p.seed, 5.0, 3, s.footprint), 0.1f);
    case Material::Hair: return vary(p.colour, fbm(s.u * 4, s.v * 12, p.seed, 2.0, 2), 0.15f);
    case Material::Hood: {
      const float t = static_cast<float>(s.v / std::max(s.size_v, 1e-6));
      return mix(p.colour, p.colour * 0.5f + Rgb{0.2f, 0.22f, 0.25f}, 0.8f * (1 - t));
    }
    case Material::Sleeper: return concrete(p, s);
    case Material::RailSteel: {
      const double across = std::fabs(s.u);
      const Rgb steel = vary({0.72f, 0.72f, 0.75f}, fbm(s.v, 0, p.seed, 2.0, 2, s.footprint), 0.08f);
      return across < 0.45 ? steel : mix(p.colour, steel, 0.2f);
    }
    case Material::PlasticCrate: return plastic_crate(p, s);
    case Material::WoodPlanks: return wood_planks(p, s);
    case Material::Cardboard: {
      Rgb c = vary(p.colour, fbm(s.u, s.v, p.seed, 4.0, 2, s.footprint), 0.06f);
      if (std::fabs(s.u - s.size_u / 2) < 0.05 * s.size_u) c = mix(c, {0.8f, 0.72f, 0.55f}, 0.7f);
      return c;
    }
    case Material::Rock: return rock(p, s);
    case Material::Fur: return fur(p, s);
    case Material::CowHide: return cow_hide(p, s);
    case Material::ConeOrange: return cone_orange(p, s);
    case Material::BarrelMetal: return barrel_metal(p, s);
    case Material::Canvas: return canvas(p, s);
  }
  return p.colour;
}

}  // namespace pixood::synth
