// The railway line: tracks (rails, sleepers, ballast) curving to the horizon, catenary masts and wires, signals,
// signs, platforms with people, level crossings, a parallel road with cars, vegetation, terrain, buildings and sky.
#include <cmath>

#include "synth/scenes.h"

namespace pixood::synth {
namespace {

using namespace rail_id;

constexpr double kGauge = 1.435, kRail = 0.036, kSleeperHalf = 1.3, kSleeperPitch = 0.6, kSleeperWidth = 0.26;

class RailScene final : public Scene {
 public:
  double centre(double Z) const { return x0_ + curve_ * Z * Z; }

  void ground(double X, double Z, double fp, Trace& t) const override {
    const double l = X - centre(Z);
    const double lateral_fp = Z / camera.f;
    const bool crossing = Z > cross_z0_ && Z < cross_z1_;
    Surface& s = t.surface;
    s.u = X, s.v = Z, s.face = Face::Ground;
    const auto set = [&](const Part& p, bool drivable) {
      t.part = p;
      t.label = p.label;
      t.drivable = drivable;
    };
    // The nearest track.
    size_t k = 0;
    for (size_t i = 1; i < tracks_.size(); ++i) {
      if (std::fabs(l - tracks_[i]) < std::fabs(l - tracks_[k])) k = i;
    }
    const double lk = l - tracks_[k], a = std::fabs(lk);
    const bool ego = k == 0 && std::fabs(l) < trackbed_;
    const double rail = std::max(kRail, 0.5 * lateral_fp);
    if (std::fabs(a - kGauge / 2) < rail) {
      set(crossing ? embedded_ : rail_, ego);
      s.u = (a - kGauge / 2) / rail;
      return;
    }
    if (crossing && std::fabs(l) < 80) return set(crossing_road_, ego);  // a road across the line
    const double in_pitch = Z - kSleeperPitch * std::floor(Z / kSleeperPitch);
    const bool sleeper = a < kSleeperHalf && in_pitch < kSleeperWidth;
    if (a < kGauge / 2) {
      Part p = sleeper ? sleeper_ : ballast_;
      p.label = kRailTrack;
      if (sleeper) s.u = lk, s.v = in_pitch;
      return set(p, ego);
    }
    double min_off = 0, max_off = 0;
    for (double o : tracks_) min_off = std::min(min_off, o), max_off = std::max(max_off, o);
    if (a < trackbed_ || (l > min_off && l < max_off)) {
      Part p = sleeper ? sleeper_ : ballast_;
      if (sleeper) s.u = lk, s.v = in_pitch;
      return set(p, ego);
    }
    if (l > road_lo_ && l < road_hi_) return set(road_, false);
    const double beyond = l < 0 ? min_off - trackbed_ - l : l - max_off - trackbed_;
    const double veg = l < 0 ? veg_left_ : veg_right_;
    if (beyond < path_) return set(path_part_, false);
    if (beyond < veg) return set(grass_, false);
    set(undergrowth_, false);
  }

  void extra(double dx, double dy, Trace& best) const override {
    if (dy <= 1e-6 || wires_end_ <= 0) return;
    for (double h : {5.5, 6.8}) {
      const double t = (h - camera.height) / dy;
      if (t < 2 || t > wires_end_ || t >= best.depth) continue;
      const double half = std::max(0.012, 0.6 * t / camera.f);
      for (size_t k = 0; k < wired_tracks_; ++k) {
        if (std::fabs(dx * t - centre(t) - tracks_[k]) < half) {
          best.depth = t;
          best.kind = HitKind::Extra;
          best.label = kVoid;
          best.part = {Material::Flat, grey(0.12f), 1, kVoid};
          best.surface = Surface{};
          best.surface.u = dx * t, best.surface.v = t;
          best.nx = 0, best.ny = -1, best.nz = 0;
        }
      }
    }
  }

  double x0_ = 0, curve_ = 0, trackbed_ = 2.0, path_ = 1, veg_left_ = 6, veg_right_ = 6;
  double cross_z0_ = 1e9, cross_z1_ = -1e9, road_lo_ = 1e9, road_hi_ = -1e9, wires_end_ = 0;
  std::vector<double> tracks_ = {0};  // lateral offsets; [0] is the ego track
  size_t wired_tracks_ = 0;
  Part rail_, embedded_, sleeper_, ballast_, crossing_road_, road_, path_part_, grass_, undergrowth_;
};

const std::initializer_list<Rgb> kFacades = {{0.78f, 0.7f, 0.58f}, {0.6f, 0.33f, 0.25f}, {0.55f, 0.55f, 0.55f},
                                             {0.85f, 0.85f, 0.83f}, {0.75f, 0.58f, 0.35f}, {0.45f, 0.4f, 0.36f}};
const std::initializer_list<Rgb> kClothes = {{0.15f, 0.15f, 0.18f}, {0.25f, 0.3f, 0.5f}, {0.55f, 0.1f, 0.1f},
                                             {0.8f, 0.78f, 0.72f},  {0.3f, 0.45f, 0.3f}, {0.95f, 0.6f, 0.1f}};

Rgb pick(Rng& rng, std::initializer_list<Rgb> palette, double amount) {
  const auto i = static_cast<size_t>(uniform_int(rng, 0, static_cast<int>(palette.size()) - 1));
  return jitter(rng, palette.begin()[i], amount);
}

class RailBuilder {
 public:
  RailBuilder(RailScene& s, Rng& rng) : s_(s), rng_(rng) {}

  void build(int width, int height) {
    start_scene(s_, rng_, width, height,
                {.f_lo = 1.0, .f_hi = 1.4, .cy_lo = 0.36, .cy_hi = 0.47, .height_lo = 2.2, .height_hi = 3.0}, kSky);
    materials();
    s_.curve_ = chance(rng_, 0.5) ? uniform(rng_, -0.0025, 0.0025) : 0;
    s_.x0_ = uniform(rng_, -0.05, 0.05);
    s_.trackbed_ = uniform(rng_, 1.9, 2.5);
    s_.path_ = uniform(rng_, 0.4, 1.5);
    s_.veg_left_ = uniform(rng_, 2, 14), s_.veg_right_ = uniform(rng_, 2, 14);
    if (chance(rng_, 0.2)) s_.veg_left_ = 1e9;  // open fields
    if (chance(rng_, 0.2)) s_.veg_right_ = 1e9;
    const double spacing = uniform(rng_, 4.0, 4.6);
    if (chance(rng_, 0.55)) s_.tracks_.push_back(chance(rng_, 0.5) ? -spacing : spacing);
    if (s_.tracks_.size() == 2 && chance(rng_, 0.35)) s_.tracks_.push_back(-s_.tracks_[1]);
    if (chance(rng_, 0.2)) {
      s_.cross_z0_ = uniform(rng_, 25, 90);
      s_.cross_z1_ = s_.cross_z0_ + uniform(rng_, 5, 8);
    }
    const bool straight = s_.curve_ == 0;
    const int road_side = chance(rng_, 0.5) ? -1 : 1;
    if (chance(rng_, 0.25)) {
      const double d = uniform(rng_, 9, 14);
      s_.road_lo_ = road_side < 0 ? -d - 6.5 : d;
      s_.road_hi_ = road_side < 0 ? -d : d + 6.5;
      (road_side < 0 ? s_.veg_left_ : s_.veg_right_) = 1e9;
    }
    catenary();
    signals_and_signs();
    if (straight && chance(rng_, 0.35)) platform();
    vegetation();
    if (straight || chance(rng_, 0.3)) buildings();
    if (s_.road_lo_ < 1e8) road_cars();
  }

 private:
  void materials() {
    const bool wood = chance(rng_, 0.3);
    s_.rail_ = {Material::RailSteel, jitter(rng_, {0.36f, 0.24f, 0.17f}, 0.08), seed32(rng_), kRailRaised};
    s_.embedded_ = s_.rail_;
    s_.embedded_.label = kRailEmbedded;
    s_.sleeper_ = {Material::Sleeper,
                   wood ? jitter(rng_, {0.32f, 0.24f, 0.17f}, 0.08) : jitter(rng_, {0.62f, 0.6f, 0.56f}, 0.05),
                   seed32(rng_), kTrackbed};
    s_.ballast_ = {Material::Ballast,
                   chance(rng_, 0.3) ? jitter(rng_, {0.45f, 0.38f, 0.32f}, 0.05) : jitter(rng_, {0.47f, 0.44f, 0.4f}, 0.06),
                   seed32(rng_), kTrackbed};
    s_.crossing_road_ = {Material::Asphalt, jitter(rng_, {0.3f, 0.3f, 0.32f}, 0.06), seed32(rng_), kRoad};
    s_.road_ = s_.crossing_road_;
    s_.path_part_ = {chance(rng_, 0.5) ? Material::Gravel : Material::Soil,
                     chance(rng_, 0.5) ? jitter(rng_, {0.56f, 0.53f, 0.48f}, 0.05) : jitter(rng_, {0.45f, 0.38f, 0.3f}, 0.06),
                     seed32(rng_), kTerrain};
    s_.grass_ = {Material::Grass, jitter(rng_, {0.38f, 0.46f, 0.2f}, 0.08), seed32(rng_), kTerrain};
    s_.undergrowth_ = {Material::Leaves, jitter(rng_, {0.18f, 0.31f, 0.12f}, 0.12), seed32(rng_), kVegetation};
  }

  // World X of a point `d` metres beside the ego track at depth Z.
  double beside(double Z, double d) const { return s_.centre(Z) + d; }

  void catenary() {
    if (!chance(rng_, 0.75)) return;
    s_.wired_tracks_ = s_.tracks_.size();
    s_.wires_end_ = uniform(rng_, 250, 400);
    const int side = chance(rng_, 0.5) ? -1 : 1;
    const double span = uniform(rng_, 50, 65), h = uniform(rng_, 7.0, 7.6);
    const Rgb colour = chance(rng_, 0.5) ? jitter(rng_, {0.45f, 0.46f, 0.45f}, 0.05) : jitter(rng_, {0.62f, 0.61f, 0.58f}, 0.05);
    for (double z = uniform(rng_, 4, 30); z < s_.wires_end_; z += span) {
      for (size_t k = 0; k < s_.tracks_.size(); ++k) {
        // Masts stand outside the outermost tracks only.
        const double o = s_.tracks_[k];
        const bool outer = k == 0 ? (s_.tracks_.size() == 1 || side * o >= 0) : side * o > 0;
        if (!outer && k != 0) continue;
        const int mast_side = (k == 0 && s_.tracks_.size() > 1 && side * s_.tracks_[1] > 0) ? -side : side;
        Billboard b;
        b.shape.shape = Shape::Mast;
        b.shape.width = 3.4, b.shape.height = h;
        b.shape.variant = mast_side < 0 ? 0 : 1;
        b.shape.colour = colour;
        b.shape.seed = seed32(rng_);
        b.shape.label = kPole;
        b.X = beside(z, o + mast_side * (3.1 - b.shape.width / 2 + 0.16)), b.Z = z;
        s_.billboards.push_back(b);
      }
    }
  }

  void signals_and_signs() {
    if (chance(rng_, 0.45)) {
      const int side = chance(rng_, 0.7) ? 1 : -1;
      Billboard b;
      b.shape.shape = Shape::SignalPost;
      b.shape.width = 0.5, b.shape.height = uniform(rng_, 3.5, 5);
      b.shape.variant = uniform_int(rng_, 0, 1);
      b.shape.colour2 = grey(0.35f);
      b.shape.seed = seed32(rng_);
      b.shape.label = kTrafficLight, b.shape.label2 = kPole;
      b.Z = uniform(rng_, 30, 150);
      b.X = beside(b.Z, side * (s_.trackbed_ + 0.6));
      s_.billboards.push_back(b);
    }
    for (int k = uniform_int(rng_, 0, 3); k > 0; --k) {
      const int side = chance(rng_, 0.5) ? 1 : -1;
      const double Z = uniform(rng_, 10, 90), X = beside(Z, side * (s_.trackbed_ + uniform(rng_, 0.3, 1.2)));
      const double h = uniform(rng_, 1.6, 2.4);
      Billboard p;
      p.shape.shape = Shape::Pole;
      p.shape.width = 0.07, p.shape.height = h;
      p.shape.colour = grey(0.45f);
      p.shape.seed = seed32(rng_);
      p.shape.label = kPole;
      p.X = X, p.Z = Z;
      s_.billboards.push_back(p);
      Billboard b;
      b.shape.shape = Shape::SignPlate;
      b.shape.width = b.shape.height = uniform(rng_, 0.45, 0.7);
      b.shape.variant = chance(rng_, 0.5) ? 3 : (chance(rng_, 0.5) ? 4 : 1);
      b.shape.seed = seed32(rng_);
      b.shape.label = kTrafficSign;
      b.X = X, b.Z = Z - 0.04, b.y0 = h - b.shape.height;
      s_.billboards.push_back(b);
    }
  }

  void person(double X, double Z, double y0) {
    Billboard b;
    b.shape.shape = Shape::Person;
    b.shape.height = uniform(rng_, 1.55, 1.92);
    b.shape.width = b.shape.height * 0.36;
    b.shape.variant = uniform_int(rng_, 0, 1);
    b.shape.seed = seed32(rng_);
    b.shape.colour = pick(rng_, kClothes, 0.1);
    b.shape.colour2 = pick(rng_, kClothes, 0.1) * 0.7f;
    b.shape.colour3 = jitter(rng_, {0.75f, 0.56f, 0.44f}, 0.2);
    b.shape.label = kHuman;
    b.X = X, b.Z = Z, b.y0 = y0;
    s_.billboards.push_back(b);
  }

  void platform() {
    int side = chance(rng_, 0.5) ? -1 : 1;
    for (double o : s_.tracks_) {
      if (o * side > 0) side = -side;  // the platform stands on the side without a neighbour track
    }
    const double d0 = 1.75, d1 = d0 + uniform(rng_, 4, 8), z0 = uniform(rng_, -5, 30), z1 = z0 + uniform(rng_, 60, 150);
    Box b;
    b.x0 = s_.x0_ + (side < 0 ? -d1 : d0), b.x1 = s_.x0_ + (side < 0 ? -d0 : d1);
    b.y0 = 0, b.y1 = 0.76, b.z0 = z0, b.z1 = z1;
    b.top = {Material::Paving, jitter(rng_, {0.6f, 0.58f, 0.55f}, 0.06), seed32(rng_), kSidewalk};
    b.side = b.front = {Material::Concrete, jitter(rng_, {0.55f, 0.54f, 0.5f}, 0.06), seed32(rng_), kSidewalk};
    s_.boxes.push_back(b);
    for (int k = uniform_int(rng_, 1, 8); k > 0; --k) {
      person(s_.x0_ + side * uniform(rng_, d0 + 0.8, d1 - 0.4), uniform(rng_, std::max(z0, 6.0), z0 + 60), 0.76);
    }
    Box station;
    station.x0 = s_.x0_ + (side < 0 ? -d1 - 12 : d1 + 1), station.x1 = s_.x0_ + (side < 0 ? -d1 - 1 : d1 + 12);
    station.y0 = 0, station.y1 = uniform(rng_, 5, 12), station.z0 = z0 + uniform(rng_, 0, 30);
    station.z1 = station.z0 + uniform(rng_, 15, 40);
    station.side = station.front = {Material::Facade, pick(rng_, kFacades, 0.06), seed32(rng_), kConstruction};
    station.top = {Material::Roof, jitter(rng_, {0.35f, 0.27f, 0.24f}, 0.1), seed32(rng_), kConstruction};
    s_.boxes.push_back(station);
  }

  void vegetation() {
    double min_off = 0, max_off = 0;
    for (double o : s_.tracks_) min_off = std::min(min_off, o), max_off = std::max(max_off, o);
    for (int side : {-1, 1}) {
      const double veg = side < 0 ? s_.veg_left_ : s_.veg_right_;
      const double edge = (side < 0 ? -min_off : max_off) + s_.trackbed_;
      if (veg > 1e8) {
        for (double z = uniform(rng_, 10, 60); z < 300; z += uniform(rng_, 20, 80)) tree(beside(z, side * (edge + uniform(rng_, 15, 60))), z, false);
        continue;
      }
      for (double z = uniform(rng_, 0, 6); z < 260; z += uniform(rng_, 2.5, 8)) {
        tree(beside(z, side * (edge + veg + uniform(rng_, 0.5, 8))), z, chance(rng_, 0.3));
      }
      if (chance(rng_, 0.35)) {
        const double z0 = uniform(rng_, 0, 20), len = uniform(rng_, 30, 90);
        if (s_.curve_ == 0) {
          Box fence;
          const double d = edge + veg - 0.4;
          fence.x0 = s_.x0_ + side * d - 0.05, fence.x1 = s_.x0_ + side * d + 0.05;
          fence.y0 = 0, fence.y1 = uniform(rng_, 1.4, 2.2), fence.z0 = z0, fence.z1 = z0 + len;
          fence.side = fence.front = fence.top = {Material::Fence, jitter(rng_, {0.33f, 0.36f, 0.33f}, 0.1), seed32(rng_), kFence};
          s_.boxes.push_back(fence);
        }
      }
    }
    if (chance(rng_, 0.5)) {
      Box b;
      const double z = uniform(rng_, 220, 360);
      b.x0 = -600, b.x1 = 600, b.y0 = 0, b.y1 = uniform(rng_, 8, 20), b.z0 = z, b.z1 = z + 20;
      b.side = b.front = b.top = {Material::Leaves, jitter(rng_, {0.17f, 0.3f, 0.12f}, 0.1), seed32(rng_), kVegetation};
      s_.boxes.push_back(b);
    }
  }

  void tree(double X, double Z, bool bush) {
    const double h = bush ? uniform(rng_, 1.0, 2.5) : uniform(rng_, 5, 16);
    s_.billboards.push_back(tree_billboard(rng_, X, Z, h, bush, bush ? 1.2 : 0.4, bush ? 2.5 : 0.7, kVegetation));
  }

  void buildings() {
    for (int k = uniform_int(rng_, 0, 4); k > 0; --k) {
      const int side = chance(rng_, 0.5) ? -1 : 1;
      const double z0 = uniform(rng_, 20, 160), len = uniform(rng_, 12, 40);
      const double d = uniform(rng_, 22, 60) + std::fabs(s_.centre(z0 + len));
      Box b;
      b.x0 = side < 0 ? -d - uniform(rng_, 10, 25) : d, b.x1 = side < 0 ? -d : d + uniform(rng_, 10, 25);
      b.y0 = 0, b.y1 = uniform(rng_, 5, 20), b.z0 = z0, b.z1 = z0 + len;
      b.side = b.front = {Material::Facade, pick(rng_, kFacades, 0.06), seed32(rng_), kConstruction};
      b.top = {Material::Roof, jitter(rng_, {0.35f, 0.27f, 0.24f}, 0.1), seed32(rng_), kConstruction};
      s_.boxes.push_back(b);
    }
  }

  void road_cars() {
    const double lane_x = (s_.road_lo_ + s_.road_hi_) / 2;
    for (double z = uniform(rng_, 8, 40); z < 120; z += uniform(rng_, 15, 50)) {
      if (!chance(rng_, 0.6)) continue;
      const double X = beside(z, lane_x + uniform(rng_, -1.5, 1.5));
      const Rgb paint = pick(rng_, {{0.85f, 0.85f, 0.84f}, {0.07f, 0.07f, 0.08f}, {0.6f, 0.61f, 0.63f}, {0.6f, 0.08f, 0.07f}, {0.15f, 0.3f, 0.6f}}, 0.05);
      const uint32_t seed = seed32(rng_);
      Box body;
      body.x0 = X - 0.9, body.x1 = X + 0.9, body.y0 = 0, body.y1 = 0.9, body.z0 = z, body.z1 = z + 4.4;
      body.side = body.front = body.top = {Material::CarBody, paint, seed, kCar};
      s_.boxes.push_back(body);
      Box cabin = body;
      cabin.x0 += 0.12, cabin.x1 -= 0.12, cabin.y0 = 0.9, cabin.y1 = 1.45, cabin.z0 = z + 0.7, cabin.z1 = z + 3.3;
      cabin.side = cabin.front = cabin.top = {Material::CarCabin, paint, seed, kCar};
      s_.boxes.push_back(cabin);
      s_.shadows.push_back(object_shadow(s_.light, X, z + 2.2, 1.8, 4.4, 1.45));
    }
  }

  RailScene& s_;
  Rng& rng_;
};

}  // namespace

SceneFrame render_rail_frame(int width, int height, uint64_t seed, bool anomalies) {
  // (seed + 0x7a11) + k·0x51ed2701 is the generator seed the rail frames have always had.
  return render_scene_frame<RailScene>(
      width, height, seed + 0x7a11, mix64(seed ^ 0x7a11), anomalies,
      [&](RailScene& scene, Rng& rng) { RailBuilder(scene, rng).build(width, height); },
      [&](const RailScene& scene) {
        const Camera& c = scene.camera;
        ObjectPlacement p;
        p.z_min = std::max(8.0, 1.3 * c.f * c.height / std::max(1.0, height - c.cy));
        p.z_max = std::clamp(c.f * 0.6 / 8, p.z_min + 3, 60.0);
        p.max_count = 2;
        p.lateral = [&scene](Rng& r, double Z) { return scene.centre(Z) + uniform(r, -0.5, 0.5); };
        p.size_lo = 0.5;
        p.size_hi = 0.95;
        p.label = kVoid;
        return p;
      });
}

}  // namespace pixood::synth
