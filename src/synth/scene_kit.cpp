// Lighting, jitter, inserted objects and their verified placement.
#include "synth/scene_kit.h"

#include <cmath>
#include <numbers>

namespace pixood::synth {

Rgb jitter(Rng& rng, Rgb c, double amount) {
  const double all = 1 + amount * (2 * rng.uniform() - 1);
  const auto one = [&] { return static_cast<float>(all * (1 + 0.3 * amount * (2 * rng.uniform() - 1))); };
  const float r = one(), g = one(), b = one();
  return {c.r * r, c.g * g, c.b * b};
}

void start_scene(Scene& scene, Rng& rng, int width, int height, const CameraRanges& r, uint8_t sky_label) {
  scene.width = width, scene.height = height;
  Camera& c = scene.camera;
  c.f = width * uniform(rng, r.f_lo, r.f_hi);
  c.cx = width * uniform(rng, 0.48, 0.52);
  c.cy = height * uniform(rng, r.cy_lo, r.cy_hi);
  c.height = uniform(rng, r.height_lo, r.height_hi);
  scene.light = random_lighting(rng);
  scene.sky_label = sky_label;
}

Billboard tree_billboard(Rng& rng, double X, double Z, double h, bool bush, double width_lo, double width_hi,
                         uint8_t label) {
  Billboard b;
  b.shape.shape = bush ? Shape::Bush : Shape::Tree;
  b.shape.height = h;
  b.shape.width = h * uniform(rng, width_lo, width_hi);
  b.shape.seed = seed32(rng);
  b.shape.colour = jitter(rng, {0.16f, 0.3f, 0.11f}, 0.15);
  b.shape.colour2 = jitter(rng, {0.3f, 0.24f, 0.18f}, 0.1);
  b.shape.label = b.shape.label2 = label;
  b.X = X, b.Z = Z;
  return b;
}

Lighting random_lighting(Rng& rng) {
  Lighting L;
  const bool overcast = chance(rng, 0.35);
  if (overcast) {
    L.ambient = uniform(rng, 0.8, 0.9);
    L.sun = uniform(rng, 0.1, 0.2);
    L.cloud_cover = uniform(rng, 0.7, 1.0);
    const float g = static_cast<float>(uniform(rng, 0.6, 0.72));
    L.sky_top = {g, g * 1.03f, g * 1.1f};
    L.sky_horizon = {0.8f, 0.81f, 0.83f};
  } else {
    L.ambient = uniform(rng, 0.42, 0.55);
    L.sun = uniform(rng, 0.45, 0.6);
    L.cloud_cover = uniform(rng, 0.0, 0.55);
    L.sky_top = {static_cast<float>(uniform(rng, 0.22, 0.34)), static_cast<float>(uniform(rng, 0.42, 0.54)),
                 static_cast<float>(uniform(rng, 0.78, 0.9))};
    L.sky_horizon = {static_cast<float>(uniform(rng, 0.7, 0.8)), static_cast<float>(uniform(rng, 0.78, 0.85)),
                     static_cast<float>(uniform(rng, 0.86, 0.93))};
  }
  const double elevation = uniform(rng, 20, 60) * std::numbers::pi / 180;
  const double azimuth = uniform(rng, 0, 2 * std::numbers::pi);
  L.sun_y = std::sin(elevation);
  L.sun_x = std::cos(elevation) * std::sin(azimuth);
  L.sun_z = std::cos(elevation) * std::cos(azimuth);
  L.exposure = static_cast<float>(uniform(rng, 0.82, 1.12));
  const float warm = static_cast<float>(uniform(rng, -0.06, 0.06));
  L.tint = {1 + warm, 1, 1 - warm};
  L.haze = mix(L.sky_horizon, grey(0.8f), 0.3f);
  L.haze_distance = uniform(rng, 180, 520);
  return L;
}

const char* object_kind_name(ObjectKind kind) {
  static const char* names[kObjectKinds] = {"plastic crate", "wooden crate", "cardboard box", "boulder", "tyre",
                                            "animal",        "traffic cone", "barrel",        "sack"};
  return names[static_cast<int>(kind)];
}

uint8_t laf_label_id(ObjectKind kind) {
  static const uint8_t ids[kObjectKinds] = {2, 3, 4, 8, 9, 24, 10, 11, 12};
  return ids[static_cast<int>(kind)];
}

Shadow object_shadow(const Lighting& L, double X, double Z, double width, double depth, double height,
                     double strength) {
  const double reach = std::min(2.0, height * 0.5 / std::max(L.sun_y, 0.3));
  const double ox = -L.sun_x * reach, oz = -L.sun_z * reach;
  Shadow s;
  s.X = X + ox * 0.5;
  s.Z = Z + oz * 0.5;
  s.rx = width * 0.6 + std::fabs(ox) * 0.5 + 0.05;
  s.rz = depth * 0.6 + std::fabs(oz) * 0.5 + 0.05;
  s.strength = std::min(0.85, strength * (0.18 + 0.6 * L.sun / (L.ambient + L.sun)));
  return s;
}

namespace {

Box crate_box(double X, double Z, double w, double h, double d, Part side, Part top, uint8_t index) {
  Box b;
  b.x0 = X - w / 2, b.x1 = X + w / 2, b.y0 = 0, b.y1 = h, b.z0 = Z - d / 2, b.z1 = Z + d / 2;
  b.side = side, b.front = side, b.top = top;
  b.anomaly = index;
  return b;
}

}  // namespace

InsertedObject add_object(Scene& scene, Rng& rng, ObjectKind kind, double X, double Z, double size, uint8_t index,
                          uint8_t label) {
  InsertedObject o;
  o.kind = kind, o.X = X, o.Z = Z;
  const uint32_t seed = seed32(rng);
  double depth = 0;
  if (kind == ObjectKind::PlasticCrate || kind == ObjectKind::WoodCrate || kind == ObjectKind::Cardboard) {
    o.width = size * uniform(rng, 0.8, 1.4);
    o.height = size * uniform(rng, 0.6, 1.0);
    depth = size * uniform(rng, 0.6, 1.0);
    Part side{Material::PlasticCrate, {}, seed, label};
    if (kind == ObjectKind::PlasticCrate) {
      static const Rgb colours[] = {{0.1f, 0.3f, 0.75f}, {0.8f, 0.12f, 0.1f}, {0.95f, 0.75f, 0.1f},
                                    {0.15f, 0.55f, 0.25f}, {0.12f, 0.12f, 0.13f}};
      side.colour = jitter(rng, colours[uniform_int(rng, 0, 4)], 0.06);
    } else if (kind == ObjectKind::WoodCrate) {
      side.material = Material::WoodPlanks;
      side.colour = jitter(rng, {0.56f, 0.41f, 0.26f}, 0.1);
    } else {
      side.material = Material::Cardboard;
      side.colour = jitter(rng, {0.6f, 0.46f, 0.3f}, 0.06);
    }
    Part top = side;
    top.colour = side.colour * 1.05f;
    scene.boxes.push_back(crate_box(X, Z, o.width, o.height, depth, side, top, index));
    // Stacked crates now and then.
    if (kind != ObjectKind::Cardboard && chance(rng, 0.3)) {
      Box upper = crate_box(X + uniform(rng, -0.1, 0.1) * o.width, Z, o.width * 0.9, o.height * 0.9, depth * 0.9, side,
                            top, index);
      upper.y0 = o.height, upper.y1 = o.height * 1.9;
      scene.boxes.push_back(upper);
      o.height *= 1.9;
    }
  } else {
    ShapeParams s;
    s.seed = seed;
    s.label = label;
    s.label2 = label;
    s.variant = uniform_int(rng, 0, 7);
    switch (kind) {
      case ObjectKind::Boulder:
        s.shape = Shape::Boulder;
        o.width = size * uniform(rng, 0.9, 1.6), o.height = size * uniform(rng, 0.6, 1.0);
        s.colour = chance(rng, 0.5) ? jitter(rng, {0.46f, 0.43f, 0.39f}, 0.12) : jitter(rng, {0.44f, 0.36f, 0.29f}, 0.12);
        break;
      case ObjectKind::Tyre:
        s.shape = Shape::Tyre;
        o.width = o.height = size * uniform(rng, 0.9, 1.3);
        s.colour = grey(static_cast<float>(uniform(rng, 0.06, 0.12)));
        break;
      case ObjectKind::Animal: {
        s.shape = Shape::Animal;
        o.height = size * uniform(rng, 1.0, 1.5), o.width = o.height * uniform(rng, 1.3, 1.7);
        const int coat = uniform_int(rng, 0, 2);
        s.material = coat == 1 ? Material::CowHide : Material::Fur;
        s.colour = coat == 0 ? jitter(rng, {0.45f, 0.3f, 0.17f}, 0.12) : coat == 1 ? grey(0.85f) : jitter(rng, {0.52f, 0.5f, 0.48f}, 0.08);
        s.colour2 = grey(0.1f);
        break;
      }
      case ObjectKind::Cone:
        s.shape = Shape::Cone;
        o.height = size * uniform(rng, 1.0, 1.4), o.width = o.height * 0.55;
        s.colour = jitter(rng, {0.95f, 0.4f, 0.06f}, 0.05);
        break;
      case ObjectKind::Barrel: {
        s.shape = Shape::Barrel;
        o.height = size * uniform(rng, 1.2, 1.6), o.width = o.height * 0.68;
        static const Rgb colours[] = {{0.12f, 0.25f, 0.55f}, {0.85f, 0.4f, 0.1f}, {0.4f, 0.3f, 0.25f}, {0.2f, 0.4f, 0.2f}};
        s.colour = jitter(rng, colours[uniform_int(rng, 0, 3)], 0.08);
        break;
      }
      default:
        s.shape = Shape::Sack;
        o.width = size * uniform(rng, 1.0, 1.5), o.height = size * uniform(rng, 0.5, 0.8);
        s.colour = jitter(rng, {0.74f, 0.69f, 0.58f}, 0.08);
        break;
    }
    s.width = o.width, s.height = o.height;
    Billboard b;
    b.shape = s;
    b.X = X, b.Z = Z;
    b.anomaly = index;
    scene.billboards.push_back(b);
    depth = o.width * 0.7;
  }
  scene.shadows.push_back(object_shadow(scene.light, X, Z, o.width, depth, o.height, 1.2));
  return o;
}

std::vector<InsertedObject> insert_objects(Scene& scene, Rng& rng, int count, int min_pixels,
                                           const std::function<void(Rng&, double&, double&, double&)>& propose,
                                           uint8_t label) {
  std::vector<InsertedObject> kept;
  for (int k = 0; k < count; ++k) {
    const auto index = static_cast<uint8_t>(kept.size() + 1);
    for (int attempt = 0; attempt < 12; ++attempt) {
      double X = 0, Z = 0, size = 0;
      propose(rng, X, Z, size);
      const auto kind = static_cast<ObjectKind>(uniform_int(rng, 0, kObjectKinds - 1));
      bool apart = true;
      for (const InsertedObject& o : kept) {
        apart = apart && (std::fabs(o.Z - Z) > o.width + size * 1.5 || std::fabs(o.X - X) > o.width + size * 1.5);
      }
      if (!apart) continue;
      const size_t boxes = scene.boxes.size(), billboards = scene.billboards.size(), shadows = scene.shadows.size();
      InsertedObject o = add_object(scene, rng, kind, X, Z, size, index, label);
      scene.prepare(scene.width, scene.height);
      int x0 = scene.width, x1 = -1, y0 = scene.height, y1 = -1;
      for (size_t i = boxes; i < scene.boxes.size(); ++i) {
        const Box& b = scene.boxes[i];
        x0 = std::min(x0, b.sx0), x1 = std::max(x1, b.sx1), y0 = std::min(y0, b.sy0), y1 = std::max(y1, b.sy1);
      }
      for (size_t i = billboards; i < scene.billboards.size(); ++i) {
        const Billboard& b = scene.billboards[i];
        x0 = std::min(x0, b.sx0), x1 = std::max(x1, b.sx1), y0 = std::min(y0, b.sy0), y1 = std::max(y1, b.sy1);
      }
      x0 = std::max(x0, 0), y0 = std::max(y0, 0), x1 = std::min(x1, scene.width - 1), y1 = std::min(y1, scene.height - 1);
      int pixels = 0;
      bool inside = true;
      Trace all, base;
      for (int y = y0; y <= y1 && inside; ++y) {
        for (int x = x0; x <= x1 && inside; ++x) {
          trace_pixel(scene, x, y, all, base);
          if (all.anomaly != index) continue;
          ++pixels;
          inside = base.drivable;
        }
      }
      if (inside && pixels >= min_pixels) {
        o.pixels = pixels;
        kept.push_back(o);
        break;
      }
      scene.boxes.resize(boxes);
      scene.billboards.resize(billboards);
      scene.shadows.resize(shadows);
    }
  }
  scene.prepare(scene.width, scene.height);
  return kept;
}

}  // namespace pixood::synth
