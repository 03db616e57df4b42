// The city street: a road with lane markings to the vanishing point, curbs, sidewalks, terrain, building blocks,
// trees, poles, signs, traffic lights, cars, buses, people and the ego vehicle's hood.
#include <cmath>

#include "synth/scenes.h"

namespace pixood::synth {
namespace {

using namespace city_id;

class CityScene final : public Scene {
 public:
  void ground(double X, double Z, double fp, Trace& t) const override {
    const double l = X - road_x_, a = std::fabs(l);
    const bool left = l < 0;
    const double parking = left ? parking_l_ : parking_r_;
    const double edge = hw_ + parking;
    const double sidewalk = left ? sidewalk_l_ : sidewalk_r_;
    const double verge = left ? verge_l_ : verge_r_;
    Surface& s = t.surface;
    s.u = X, s.v = Z, s.face = Face::Ground;
    const auto set = [&](const Part& p, bool drivable) {
      t.part = p;
      t.label = p.label;
      t.drivable = drivable;
    };
    if (a < hw_ || (Z > cross_z0_ && Z < cross_z1_ && a > edge)) {
      set(road_marking(l, a, Z, fp) ? lane_mark_ : asphalt_, true);
      return;
    }
    if (a < edge) {
      const double bay = Z - 5.5 * std::floor(Z / 5.5);
      set(bay < 0.12 || std::fabs(a - edge + 0.08) < 0.06 ? lane_mark_ : parking_, false);
      return;
    }
    if (a < edge + 0.22) return set(curb_, false);
    if (a < edge + 0.22 + sidewalk) return set(paving_, false);
    if (a < edge + 0.22 + sidewalk + verge) return set(grass_, false);
    set(far_ground_, false);
  }

  void overlay(int x, int y, Trace& t) const override {
    const double u = (x + 0.5 - width * 0.5) / (width * 0.5);
    const double top = height - hood_h_ * (1 - hood_curve_ * u * u);
    if (y + 0.5 < top) return;
    t.kind = HitKind::Overlay;
    t.depth = 0;
    t.label = kEgo;
    t.anomaly = 0;
    t.drivable = false;
    t.part = hood_;
    t.surface = Surface{};
    t.surface.u = x, t.surface.v = height - (y + 0.5), t.surface.size_v = hood_h_;
    t.surface.shade = 1;
  }

  bool road_marking(double l, double a, double Z, double fp) const {
    const double line = std::max(0.07, 0.5 * fp);
    const double dash = Z - 9 * std::floor(Z / 9);
    if (std::fabs(a - (hw_ - 0.3)) < line) return true;
    if (std::fabs(l) < line && (solid_centre_ || dash < 3)) return true;
    if (lanes_ > 1 && std::fabs(a - hw_ / 2) < line && dash < 3) return true;
    if (Z > zebra_z_ && Z < zebra_z_ + 3.5) return l - std::floor(l) < 0.5;
    return false;
  }

  double road_x_ = 0, hw_ = 3.5, parking_l_ = 0, parking_r_ = 0, sidewalk_l_ = 3, sidewalk_r_ = 3, verge_l_ = 0,
         verge_r_ = 0;
  double cross_z0_ = 1e9, cross_z1_ = -1e9, zebra_z_ = 1e9;
  int lanes_ = 1;
  bool solid_centre_ = false;
  double hood_h_ = 30, hood_curve_ = 0.3;
  Part asphalt_, lane_mark_, parking_, curb_, paving_, grass_, far_ground_, hood_;
};

Rgb pick(Rng& rng, std::initializer_list<Rgb> palette, double amount) {
  const auto i = static_cast<size_t>(uniform_int(rng, 0, static_cast<int>(palette.size()) - 1));
  return jitter(rng, palette.begin()[i], amount);
}

const std::initializer_list<Rgb> kFacades = {{0.78f, 0.7f, 0.58f}, {0.85f, 0.82f, 0.72f}, {0.6f, 0.33f, 0.25f},
                                             {0.55f, 0.55f, 0.55f}, {0.85f, 0.85f, 0.83f}, {0.75f, 0.58f, 0.35f},
                                             {0.36f, 0.36f, 0.38f}, {0.6f, 0.68f, 0.75f}};
const std::initializer_list<Rgb> kCarPaints = {{0.85f, 0.85f, 0.84f}, {0.07f, 0.07f, 0.08f}, {0.6f, 0.61f, 0.63f},
                                               {0.38f, 0.39f, 0.4f},  {0.1f, 0.15f, 0.35f},  {0.6f, 0.08f, 0.07f},
                                               {0.15f, 0.3f, 0.6f},   {0.55f, 0.5f, 0.42f}};
const std::initializer_list<Rgb> kClothes = {{0.15f, 0.15f, 0.18f}, {0.25f, 0.3f, 0.5f},  {0.55f, 0.1f, 0.1f},
                                             {0.8f, 0.78f, 0.72f},  {0.3f, 0.45f, 0.3f},  {0.6f, 0.5f, 0.35f},
                                             {0.45f, 0.45f, 0.47f}};
const std::initializer_list<Rgb> kSkins = {{0.85f, 0.66f, 0.53f}, {0.62f, 0.45f, 0.33f}, {0.4f, 0.27f, 0.2f}};

class CityBuilder {
 public:
  CityBuilder(CityScene& s, Rng& rng, bool anomalies) : s_(s), rng_(rng), anomalies_(anomalies) {}

  void build(int width, int height) {
    start_scene(s_, rng_, width, height,
                {.f_lo = 0.95, .f_hi = 1.2, .cy_lo = 0.38, .cy_hi = 0.47, .height_lo = 1.2, .height_hi = 1.6}, kSky);
    materials();
    const double lane = uniform(rng_, 3.0, 3.6);
    s_.lanes_ = chance(rng_, 0.3) ? 2 : 1;
    s_.hw_ = s_.lanes_ * lane;
    s_.road_x_ = -(s_.hw_ - lane / 2) + uniform(rng_, -0.4, 0.4);
    s_.solid_centre_ = chance(rng_, 0.3);
    s_.parking_l_ = chance(rng_, 0.35) ? 2.2 : 0;
    s_.parking_r_ = chance(rng_, 0.35) ? 2.2 : 0;
    s_.sidewalk_l_ = uniform(rng_, 2, 4.5), s_.sidewalk_r_ = uniform(rng_, 2, 4.5);
    s_.verge_l_ = chance(rng_, 0.5) ? uniform(rng_, 1, 4) : 0;
    s_.verge_r_ = chance(rng_, 0.5) ? uniform(rng_, 1, 4) : 0;
    if (chance(rng_, 0.4)) {
      s_.cross_z0_ = uniform(rng_, 22, 70);
      s_.cross_z1_ = s_.cross_z0_ + uniform(rng_, 8, 14);
    }
    if (!anomalies_ && chance(rng_, 0.3)) s_.zebra_z_ = uniform(rng_, 9, 30);
    s_.hood_h_ = height * uniform(rng_, 0.06, 0.11);
    s_.hood_curve_ = uniform(rng_, 0.15, 0.45);
    s_.hood_ = {Material::Hood, pick(rng_, kCarPaints, 0.05) * 0.6f, seed32(rng_), kEgo};
    const double density = uniform(rng_, 0.2, 0.95);
    for (int side : {-1, 1}) blocks(side, chance(rng_, 0.15) ? 0.0 : density);
    backdrop();
    street_furniture();
    traffic();
    people();
  }

 private:
  void materials() {
    s_.asphalt_ = {Material::Asphalt, jitter(rng_, {0.29f, 0.29f, 0.31f}, 0.08), seed32(rng_), kRoad};
    s_.lane_mark_ = {Material::LaneMark, {0.85f, 0.85f, 0.82f}, seed32(rng_), kRoad};
    s_.parking_ = {Material::Asphalt, jitter(rng_, {0.37f, 0.36f, 0.36f}, 0.06), seed32(rng_), kParking};
    s_.curb_ = {Material::Curb, jitter(rng_, {0.66f, 0.65f, 0.62f}, 0.05), seed32(rng_), kSidewalk};
    s_.paving_ = {Material::Paving,
                  chance(rng_, 0.25) ? jitter(rng_, {0.6f, 0.45f, 0.4f}, 0.06) : jitter(rng_, {0.58f, 0.55f, 0.5f}, 0.08),
                  seed32(rng_), kSidewalk};
    s_.grass_ = {Material::Grass, jitter(rng_, {0.38f, 0.46f, 0.2f}, 0.08), seed32(rng_), kTerrain};
    s_.far_ground_ = s_.grass_;
  }

  // Lateral distance from the road centre to the back of the sidewalk (and verge) on `side`.
  double frontage(int side) const {
    const double parking = side < 0 ? s_.parking_l_ : s_.parking_r_;
    const double sidewalk = side < 0 ? s_.sidewalk_l_ : s_.sidewalk_r_;
    const double verge = side < 0 ? s_.verge_l_ : s_.verge_r_;
    return s_.hw_ + parking + 0.22 + sidewalk + verge;
  }
  double lateral(int side, double d) const { return s_.road_x_ + side * d; }

  void box(int side, double d0, double d1, double y0, double y1, double z0, double z1, Part sidep, Part top, Part front) {
    Box b;
    const double xa = lateral(side, d0), xb = lateral(side, d1);
    b.x0 = std::min(xa, xb), b.x1 = std::max(xa, xb), b.y0 = y0, b.y1 = y1, b.z0 = z0, b.z1 = z1;
    b.side = sidep, b.top = top, b.front = front;
    s_.boxes.push_back(b);
  }

  void tree(double X, double Z, double h, bool bush) {
    const Billboard b = tree_billboard(rng_, X, Z, h, bush, bush ? 1.5 : 0.45, bush ? 3 : 0.75, kVegetation);
    s_.billboards.push_back(b);
    if (!bush) s_.shadows.push_back(object_shadow(s_.light, X, Z, b.shape.width * 0.8, b.shape.width * 0.8, h, 0.7));
  }

  void blocks(int side, double density) {
    const double front = frontage(side);
    const double far = uniform(rng_, 150, 220);
    for (double z = uniform(rng_, -12, 0); z < far;) {
      if (z >= s_.cross_z0_ - 0.5 && z < s_.cross_z1_ + 0.5) {
        z = s_.cross_z1_ + 0.5;
        continue;
      }
      const double limit = z < s_.cross_z0_ - 0.5 ? s_.cross_z0_ - 0.5 - z : 1e9;
      if (chance(rng_, density)) {
        const double len = std::min(uniform(rng_, 10, 40), limit);
        if (len < 3) {  // only when the cross street is near: skip to it
          z = s_.cross_z0_ - 0.5;
          continue;
        }
        const double setback = uniform(rng_, 0, 2), depth = uniform(rng_, 10, 20);
        const double h = uniform(rng_, 6, 10 + 18 * density);
        const Part facade{Material::Facade, pick(rng_, kFacades, 0.06), seed32(rng_), kBuilding};
        const Part roof{Material::Roof, jitter(rng_, {0.35f, 0.27f, 0.24f}, 0.1), seed32(rng_), kBuilding};
        box(side, front + setback, front + setback + depth, 0, h, z, z + len, facade, roof, facade);
        z += len;
      } else {
        const double len = std::min(uniform(rng_, 6, 25), limit);
        if (len < 2) {
          z = s_.cross_z0_ - 0.5;
          continue;
        }
        const double kind = rng_.uniform();
        if (kind < 0.25) {
          const Part wall{Material::Concrete, jitter(rng_, {0.62f, 0.6f, 0.56f}, 0.08), seed32(rng_), kWall};
          box(side, front + 0.1, front + 0.4, 0, uniform(rng_, 0.8, 2.2), z, z + len, wall, wall, wall);
        } else if (kind < 0.45) {
          const Part fence{Material::Fence, jitter(rng_, {0.35f, 0.37f, 0.35f}, 0.1), seed32(rng_), kFence};
          box(side, front + 0.1, front + 0.2, 0, uniform(rng_, 1.0, 2.0), z, z + len, fence, fence, fence);
        } else if (kind < 0.65) {
          tree(lateral(side, front + 1.0), z + len / 2, uniform(rng_, 1.0, 1.8), true);
        }
        for (double t = z + uniform(rng_, 1, 4); t < z + len; t += uniform(rng_, 4, 9)) {
          tree(lateral(side, front + uniform(rng_, 2, 8)), t, uniform(rng_, 5, 13), false);
        }
        z += len;
      }
    }
    const double verge = side < 0 ? s_.verge_l_ : s_.verge_r_;
    if (verge > 1.2 && chance(rng_, 0.7)) {
      for (double t = uniform(rng_, 0, 8); t < 120; t += uniform(rng_, 8, 16)) {
        if (t > s_.cross_z0_ - 2 && t < s_.cross_z1_ + 2) continue;
        tree(lateral(side, front - verge / 2), t, uniform(rng_, 5, 11), false);
      }
    }
  }

  void backdrop() {
    if (!chance(rng_, 0.6)) return;
    const double z = uniform(rng_, 160, 240);
    Box b;
    b.x0 = -400, b.x1 = 400, b.y0 = 0, b.z0 = z, b.z1 = z + 20;
    if (chance(rng_, 0.5)) {
      b.y1 = uniform(rng_, 12, 30);
      b.side = b.front = {Material::Facade, pick(rng_, kFacades, 0.06), seed32(rng_), kBuilding};
    } else {
      b.y1 = uniform(rng_, 8, 18);
      b.side = b.front = {Material::Leaves, jitter(rng_, {0.16f, 0.3f, 0.11f}, 0.1), seed32(rng_), kVegetation};
    }
    b.top = b.front;
    s_.boxes.push_back(b);
  }

  void pole_with_signs(double X, double Z, double h) {
    Billboard p;
    p.shape.shape = Shape::Pole;
    p.shape.width = 0.08, p.shape.height = h;
    p.shape.colour = jitter(rng_, {0.42f, 0.43f, 0.44f}, 0.08);
    p.shape.seed = seed32(rng_);
    p.shape.label = kPole;
    p.X = X, p.Z = Z;
    s_.billboards.push_back(p);
    const int signs = chance(rng_, 0.25) ? 2 : 1;
    for (int k = 0; k < signs; ++k) {
      Billboard b;
      b.shape.shape = Shape::SignPlate;
      b.shape.width = b.shape.height = uniform(rng_, 0.55, 0.75);
      b.shape.variant = uniform_int(rng_, 0, 4);
      b.shape.seed = seed32(rng_);
      b.shape.label = kTrafficSign;
      b.X = X, b.Z = Z - 0.04;
      b.y0 = h - (k + 1) * (b.shape.height + 0.05);
      s_.billboards.push_back(b);
    }
  }

  void street_furniture() {
    for (int side : {-1, 1}) {
      const double parking = side < 0 ? s_.parking_l_ : s_.parking_r_;
      const double curb_d = s_.hw_ + parking + 0.6;
      if (chance(rng_, 0.75)) {
        const double arm = uniform(rng_, 1.4, 2.4), h = uniform(rng_, 6.5, 9);
        for (double z = uniform(rng_, 3, 20); z < 160; z += uniform(rng_, 22, 34)) {
          Billboard b;
          b.shape.shape = Shape::StreetLamp;
          b.shape.width = arm + 0.3, b.shape.height = h;
          b.shape.variant = side < 0 ? 0 : 1;
          b.shape.colour = jitter(rng_, {0.4f, 0.42f, 0.43f}, 0.06);
          b.shape.seed = seed32(rng_);
          b.shape.label = kPole;
          b.X = lateral(side, curb_d) + side * -(b.shape.width / 2 - 0.12);
          b.Z = z;
          s_.billboards.push_back(b);
        }
      }
      for (int k = uniform_int(rng_, 0, 2); k > 0; --k) {
        pole_with_signs(lateral(side, curb_d), uniform(rng_, 8, 80), uniform(rng_, 2.6, 3.3));
      }
      if (s_.cross_z0_ < 1e8) {
        const double h = uniform(rng_, 3.8, 4.6);
        const double X = lateral(side, curb_d), Z = s_.cross_z0_ - 1.0;
        pole_with_signs(X, Z, h - 1.0);
        Billboard tl;
        tl.shape.shape = Shape::TrafficLight;
        tl.shape.width = 0.34, tl.shape.height = 0.95;
        tl.shape.variant = uniform_int(rng_, 0, 2);
        tl.shape.seed = seed32(rng_);
        tl.shape.label = kTrafficLight;
        tl.X = X, tl.Z = Z - 0.05, tl.y0 = h - 0.95;
        s_.billboards.push_back(tl);
      }
      if (chance(rng_, 0.3)) {
        const double z0 = uniform(rng_, 6, 40);
        for (int k = 0; k < 5; ++k) {
          Billboard b;
          b.shape.shape = Shape::Pole;
          b.shape.width = 0.16, b.shape.height = 0.9;
          b.shape.colour = grey(0.2f);
          b.shape.seed = seed32(rng_);
          b.shape.label = kStatic;
          b.X = lateral(side, curb_d - 0.25), b.Z = z0 + 1.6 * k;
          s_.billboards.push_back(b);
        }
      }
      if (chance(rng_, 0.3)) {
        const double d = frontage(side) - 0.6, z = uniform(rng_, 5, 50);
        const Part bin{Material::Flat, pick(rng_, {{0.2f, 0.35f, 0.22f}, {0.3f, 0.3f, 0.32f}}, 0.05), seed32(rng_), kDynamic};
        box(side, d - 0.3, d + 0.3, 0, 1.1, z, z + 0.6, bin, bin, bin);
      }
    }
  }

  void car(double X, double Z, bool oncoming, uint8_t label = kCar) {
    const Rgb paint = pick(rng_, kCarPaints, 0.05);
    const uint32_t seed = (seed32(rng_) & ~1u) | (oncoming ? 1u : 0u);
    const double w = label == kCar ? uniform(rng_, 1.7, 1.9) : 2.5;
    const double len = label == kCar ? uniform(rng_, 4.0, 4.8) : uniform(rng_, 9, 12);
    const double hb = label == kCar ? uniform(rng_, 0.8, 0.95) : 1.3, hc = label == kCar ? uniform(rng_, 1.35, 1.55) : 3.1;
    Box body;
    body.x0 = X - w / 2, body.x1 = X + w / 2, body.y0 = 0, body.y1 = hb, body.z0 = Z, body.z1 = Z + len;
    body.side = body.front = {Material::CarBody, paint, seed, label};
    body.top = {Material::CarBody, paint * 0.9f, seed, label};
    s_.boxes.push_back(body);
    Box cabin = body;
    const double inset = label == kCar ? 0.12 : 0.0;
    cabin.x0 += inset, cabin.x1 -= inset, cabin.y0 = hb, cabin.y1 = hc;
    cabin.z0 = Z + (label == kCar ? (oncoming ? 1.1 : 0.6) : 0.0);
    cabin.z1 = Z + len - (label == kCar ? (oncoming ? 0.6 : 1.1) : 0.0);
    cabin.side = cabin.front = cabin.top = {Material::CarCabin, paint, seed, label};
    s_.boxes.push_back(cabin);
    s_.shadows.push_back(object_shadow(s_.light, X, Z + len / 2, w, len, hc, 1.0));
  }

  void traffic() {
    const double lane = s_.hw_ / s_.lanes_;
    // Vehicles ahead in the driving direction, in each lane (leaving the ego lane clear near obstacles).
    for (int k = 0; k < s_.lanes_; ++k) {
      const double X = s_.road_x_ + lane * (k + 0.5) + uniform(rng_, -0.3, 0.3);
      const bool ego_lane = k == s_.lanes_ - 1;
      for (double z = (anomalies_ && ego_lane ? 48 : uniform(rng_, 10, 30)); z < 120; z += uniform(rng_, 14, 45)) {
        if (chance(rng_, 0.55)) car(X, z, false, chance(rng_, 0.1) ? (chance(rng_, 0.5) ? kBus : kTruck) : kCar);
      }
    }
    for (int k = 0; k < s_.lanes_; ++k) {
      const double X = s_.road_x_ - lane * (k + 0.5) + uniform(rng_, -0.3, 0.3);
      for (double z = uniform(rng_, 8, 30); z < 120; z += uniform(rng_, 12, 40)) {
        if (chance(rng_, 0.5)) car(X, z, true, chance(rng_, 0.1) ? kBus : kCar);
      }
    }
    for (int side : {-1, 1}) {
      const double parking = side < 0 ? s_.parking_l_ : s_.parking_r_;
      if (parking <= 0) continue;
      for (double z = uniform(rng_, -2, 6); z < 90; z += uniform(rng_, 5.2, 7.5)) {
        if (z > s_.cross_z0_ - 6 && z < s_.cross_z1_ + 1) continue;
        if (chance(rng_, 0.7)) car(lateral(side, s_.hw_ + parking / 2), z, chance(rng_, 0.5));
      }
    }
  }

  void people() {
    for (int k = uniform_int(rng_, 0, 6); k > 0; --k) {
      const int side = chance(rng_, 0.5) ? -1 : 1;
      const double parking = side < 0 ? s_.parking_l_ : s_.parking_r_;
      const double sidewalk = side < 0 ? s_.sidewalk_l_ : s_.sidewalk_r_;
      Billboard b;
      b.shape.shape = Shape::Person;
      b.shape.height = uniform(rng_, 1.55, 1.92);
      b.shape.width = b.shape.height * 0.36;
      b.shape.variant = uniform_int(rng_, 0, 1);
      b.shape.seed = seed32(rng_);
      b.shape.colour = pick(rng_, kClothes, 0.1);
      b.shape.colour2 = pick(rng_, kClothes, 0.1) * 0.8f;
      b.shape.colour3 = pick(rng_, kSkins, 0.05);
      b.shape.label = kPerson;
      b.X = lateral(side, s_.hw_ + parking + 0.22 + uniform(rng_, 0.3, sidewalk - 0.3));
      b.Z = uniform(rng_, 5, 60);
      s_.billboards.push_back(b);
      s_.shadows.push_back(object_shadow(s_.light, b.X, b.Z, 0.5, 0.4, b.shape.height, 0.8));
    }
  }

  CityScene& s_;
  Rng& rng_;
  bool anomalies_;
};

}  // namespace

SceneFrame render_city_frame(int width, int height, uint64_t seed, bool anomalies) {
  return render_scene_frame<CityScene>(
      width, height, seed, mix64(seed ^ 0xc17e), anomalies,
      [&](CityScene& scene, Rng& rng) { CityBuilder(scene, rng, anomalies).build(width, height); },
      [&](const CityScene& scene) {
        const Camera& c = scene.camera;
        ObjectPlacement p;
        // Nearest visible ground row above the hood, and far enough that an object stays a few pixels tall.
        p.z_min = std::max(6.0, 1.25 * c.f * c.height / std::max(1.0, height * 0.86 - c.cy));
        p.z_max = std::clamp(c.f * 0.35 / 5, p.z_min + 2, 35.0);
        const double x_lo = std::max(-1.8, scene.road_x_ - scene.hw_ + 0.8);
        const double x_hi = std::min(1.8, scene.road_x_ + scene.hw_ - 0.8);
        p.max_count = 3;
        p.lateral = [x_lo, x_hi](Rng& r, double) { return uniform(r, x_lo, x_hi); };
        p.size_lo = 0.3;
        p.size_hi = 0.6;
        p.label = kUnlabeled;
        return p;
      });
}

}  // namespace pixood::synth
