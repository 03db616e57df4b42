// Shape silhouettes: analytic ellipses, rectangles and noisy blobs in the shape's local metres.
#include "synth/shapes.h"

#include <cmath>
#include <numbers>

namespace pixood::synth {
namespace {

bool set(ShapeHit& hit, Material m, Rgb colour, uint32_t seed, uint8_t label, double u, double v, double su,
         double sv, double footprint, float shade) {
  hit.part = {m, colour, seed, label};
  hit.surface = {u, v, su, sv, footprint, shade, Face::Billboard};
  return true;
}

// Half-width of a thin part, at least about half a pixel so it never breaks up with distance.
double thin(double half, double footprint) { return std::max(half, 0.55 * footprint); }

// Cylinder shading across t ∈ [−1, 1].
float cylinder(double t) { return static_cast<float>(0.62 + 0.45 * std::sqrt(std::max(0.0, 1 - t * t))); }

// Dome shading of a blob at normalised (nx, ny) from its centre, lit from above.
float dome(double nx, double ny) {
  const double r2 = std::min(1.0, nx * nx + ny * ny);
  const double nz = std::sqrt(1 - r2);
  return static_cast<float>(0.5 + 0.35 * nz + 0.3 * ny);
}

// Radius multiplier of a noisy closed outline at angle θ (seamless: noise sampled on a circle).
double outline(double theta, uint32_t seed, double amount) {
  return 1 + amount * fbm(1.3 * std::cos(theta), 1.3 * std::sin(theta), seed, 1.0, 3);
}

bool tree(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit, bool bush) {
  const double rx = s.width / 2 * 0.86, ry = bush ? s.height / 2 * 0.86 : s.height * 0.3;
  const double cy = bush ? s.height * 0.48 : s.height - ry * 1.12;
  const double nx = lx / rx, ny = (ly - cy) / ry;
  const double r = std::sqrt(nx * nx + ny * ny);
  const double edge = outline(std::atan2(ny, nx), s.seed, 0.1) + 0.06 * fbm(lx, ly, s.seed + 5, 2.0, 2, fp);
  if (r < edge) {
    const float shade = static_cast<float>(0.7 + 0.3 * (ny + 1) / 2 - 0.12 * r * r);
    return set(hit, Material::Leaves, s.colour, s.seed, s.label, lx, ly, s.width, s.height, fp, shade);
  }
  const double trunk = thin(std::clamp(s.width * 0.04, 0.08, 0.25), fp) * (1 + 0.4 * std::max(0.0, 1 - ly));
  if (!bush && ly < cy && std::fabs(lx) < trunk) {
    return set(hit, Material::Bark, s.colour2, s.seed, s.label2, lx, ly, s.width, s.height, fp,
               cylinder(lx / trunk));
  }
  return false;
}

bool street_lamp(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double x = s.variant ? -lx : lx;  // variant 1: the arm reaches left
  const double post = thin(0.09, fp), left = -s.width / 2 + 0.12;
  if (std::fabs(x - left) < post) {
    return set(hit, Material::Metal, s.colour, s.seed, s.label, x, ly, s.width, s.height, fp, cylinder((x - left) / post));
  }
  if (x > left && ly > s.height - 0.12 - 2 * thin(0.04, fp) && ly < s.height - 0.12 && x < s.width / 2 - 0.1) {
    return set(hit, Material::Metal, s.colour, s.seed, s.label, x, ly, s.width, s.height, fp, 0.9f);
  }
  if (x > s.width / 2 - 0.7 && x < s.width / 2 && ly > s.height - 0.3 && ly <= s.height) {
    const bool lens = ly < s.height - 0.24;
    return set(hit, lens ? Material::Lamp : Material::Metal, lens ? Rgb{0.9f, 0.88f, 0.75f} : s.colour * 0.8f, s.seed,
               s.label, x, ly, s.width, s.height, fp, 1.0f);
  }
  return false;
}

bool sign_plate(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double r = s.width / 2, x = lx / r, y = (ly - s.height / 2) / r;  // [−1, 1]²
  const Rgb red{0.72f, 0.08f, 0.1f}, white{0.9f, 0.9f, 0.88f}, blue{0.08f, 0.22f, 0.6f}, yellow{0.92f, 0.72f, 0.1f};
  const Rgb black{0.06f, 0.06f, 0.06f};
  Rgb c;
  const double d = std::sqrt(x * x + y * y);
  switch (s.variant % 5) {
    case 0:  // prohibition: red ring, white disc, black bar
      if (d > 1) return false;
      c = d > 0.75 ? red : (std::fabs(y) < 0.15 && std::fabs(x) < 0.5 ? black : white);
      break;
    case 1: {  // warning triangle, point up: apex (0, 0.9), base y = −0.85 across x ∈ [−1, 1]
      const double half = (0.9 - y) / 1.75;
      if (y < -0.85 || std::fabs(x) > half) return false;
      c = (std::fabs(x) > half - 0.22 || y < -0.66) ? red : (std::fabs(x) < 0.08 && y > -0.4 && y < 0.3 ? black : white);
      break;
    }
    case 2:  // blue mandatory disc with a white arrow
      if (d > 1) return false;
      c = (std::fabs(x) < 0.14 && y > -0.6 && y < 0.4) || (y >= 0.2 && y < 0.65 && std::fabs(x) < (0.65 - y)) ? white : blue;
      break;
    case 3:  // priority diamond
      if (std::fabs(x) + std::fabs(y) > 1) return false;
      c = std::fabs(x) + std::fabs(y) > 0.72 ? white : yellow;
      break;
    default:  // rectangular information sign
      if (std::fabs(y) > 0.7) return false;
      c = std::fabs(x) > 0.88 || std::fabs(y) > 0.58 ? white : blue;
      if (std::fabs(y) < 0.1 && std::fabs(x) < 0.6) c = white;
      break;
  }
  return set(hit, Material::Flat, c, s.seed, s.label, lx, ly, s.width, s.height, fp, 1.0f);
}

// A signal head (traffic light) on [y0, y0 + hh] × [−hw, hw]: three (or two) lamps, one lit.
bool signal_head(const ShapeParams& s, double lx, double ly, double y0, double hw, double hh, int lamps, double fp,
                 ShapeHit& hit) {
  if (std::fabs(lx) > hw || ly < y0 || ly > y0 + hh) return false;
  const double pitch = hh / lamps;
  const int k = std::min(lamps - 1, static_cast<int>((ly - y0) / pitch));
  const double cy = y0 + pitch * (k + 0.5), rr = std::min(hw * 0.7, pitch * 0.38);
  const bool lamp = (lx * lx + (ly - cy) * (ly - cy)) < rr * rr;
  const int lit = s.variant % lamps;  // counted from the top
  if (lamp && lamps - 1 - k == lit) {
    static const Rgb colours[3] = {{1.0f, 0.15f, 0.1f}, {1.0f, 0.7f, 0.1f}, {0.2f, 1.0f, 0.45f}};
    return set(hit, Material::Lamp, colours[lamps == 2 ? lit * 2 : lit], s.seed, s.label, lx, ly, s.width, s.height, fp, 1.0f);
  }
  return set(hit, Material::Flat, lamp ? Rgb{0.16f, 0.14f, 0.12f} : Rgb{0.09f, 0.09f, 0.1f}, s.seed, s.label, lx, ly,
             s.width, s.height, fp, 1.0f);
}

bool person(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double h = s.height, b = ly / h, a = lx / h;
  const auto part = [&](Material m, Rgb c, uint8_t label, float shade) {
    return set(hit, m, c, s.seed, label, lx, ly, s.width, s.height, fp, shade);
  };
  const Rgb hair = (s.seed & 1) ? Rgb{0.12f, 0.09f, 0.07f} : Rgb{0.42f, 0.3f, 0.18f};
  const double hx = a / 0.06, hy = (b - 0.925) / 0.072;
  if (hx * hx + hy * hy < 1) return part(b > 0.94 ? Material::Hair : Material::Skin, b > 0.94 ? hair : s.colour3, s.label, dome(hx, hy));
  if (b > 0.84 && b <= 0.87 && std::fabs(a) < 0.028) return part(Material::Skin, s.colour3, s.label, 0.8f);
  if (b > 0.48 && b <= 0.85) {
    const double half = 0.105 + 0.02 * (b - 0.48) / 0.37 - (b > 0.81 ? (b - 0.81) * 1.2 : 0);
    if (std::fabs(a) < half) return part(Material::Cloth, s.colour, s.label, cylinder(a / half));
    const double swing = s.variant ? 0.02 * (0.83 - b) / 0.35 : 0;
    const double arm = std::fabs(a) - half - 0.005 - swing;
    if (arm > 0 && arm < 0.045 && b > 0.5) return part(Material::Cloth, s.colour * 0.9f, s.label, 0.85f);
  }
  if (b > 0.44 && b <= 0.5) {
    const double arm = std::fabs(a) - 0.115;
    if (arm > 0 && arm < 0.04) return part(Material::Skin, s.colour3, s.label, 0.85f);
  }
  if (b <= 0.5) {
    // Legs; walking people stride (variant 1).
    const double stride = s.variant ? 0.07 * (0.5 - b) / 0.5 : 0;
    for (int side : {-1, 1}) {
      const double c = side * (0.05 + stride);
      if (std::fabs(a - c) < 0.04) {
        return part(b < 0.035 ? Material::Rubber : Material::Cloth, b < 0.035 ? grey(0.08f) : s.colour2, s.label, cylinder((a - c) / 0.04));
      }
    }
  }
  return false;
}

bool mast(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double x = s.variant ? -lx : lx;  // variant 1: the arm reaches left
  const double post = thin(0.14, fp), left = -s.width / 2 + 0.16;
  if (std::fabs(x - left) < post) {
    return set(hit, Material::Metal, s.colour, s.seed, s.label, x, ly, s.width, s.height, fp, cylinder((x - left) / post));
  }
  const double tube = thin(0.04, fp), span = s.width / 2 - 0.05 - left;
  if (x <= left || x > s.width / 2 - 0.05) return false;
  const double t = (x - left) / span;
  const double lower = s.height - 1.4, brace = s.height - 0.15 - 1.1 * t;
  if (std::fabs(ly - lower) < tube || std::fabs(ly - brace) < tube * 1.2) {
    return set(hit, Material::Metal, s.colour * 0.85f, s.seed, s.label, x, ly, s.width, s.height, fp, 0.9f);
  }
  return false;
}

bool boulder(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double rx = s.width / 2 * 0.85, ry = s.height * 0.5 * 0.88, cy = s.height * 0.45;
  if (ly < 0) return false;
  const double nx = lx / rx, ny = (ly - cy) / ry;
  const double r = std::sqrt(nx * nx + ny * ny);
  if (r > outline(std::atan2(ny, nx), s.seed, 0.14)) return false;
  const float ao = static_cast<float>(0.65 + 0.35 * smoothstep(0, 0.25 * s.height, ly));
  return set(hit, Material::Rock, s.colour, s.seed, s.label, lx, ly, s.width, s.height, fp, dome(nx, ny) * ao);
}

bool tyre(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double R = std::min(s.width, s.height) / 2, dy = ly - R, d = std::sqrt(lx * lx + dy * dy);
  if (d > R) return false;
  if (d < 0.52 * R) {
    if (s.variant & 1) return false;  // no rim: the road shows through the hole
    const float shade = d < 0.18 * R ? 0.7f : 1.0f;
    return set(hit, Material::Metal, grey(0.58f), s.seed, s.label, lx, ly, s.width, s.height, fp, shade);
  }
  const double t = (d - 0.76 * R) / (0.24 * R);
  float shade = cylinder(t) * static_cast<float>(1 + 0.15 * dy / R);
  if (d > 0.86 * R && std::sin(std::atan2(dy, lx) * 36) > 0.5 && fp < 0.02) shade *= 0.6f;
  return set(hit, Material::Rubber, s.colour, s.seed, s.label, lx, ly, s.width, s.height, fp, shade);
}

bool animal(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double a = (s.variant & 1 ? -lx : lx) / (s.width / 2), b = ly / s.height;  // a: +1 towards the head
  const auto in = [&](double cx, double cy, double rx, double ry) {
    const double x = (a - cx) / rx, y = (b - cy) / ry;
    return x * x + y * y < 1;
  };
  const auto part = [&](Rgb c, float shade) {
    return set(hit, s.material, c, s.seed, s.label, lx, ly, s.width, s.height, fp, shade);
  };
  const float body_shade = static_cast<float>(0.75 + 0.35 * (b - 0.4));
  if (in(-0.08, 0.6, 0.62, 0.21 * (1 + 0.08 * fbm(a, b, s.seed, 3.0, 2)))) return part(s.colour, body_shade);
  if (in(0.58, 0.72, 0.15, 0.15) || in(0.8, 0.84, 0.17, 0.1)) return part(s.colour, body_shade * 1.05f);
  if (in(0.72, 0.96, 0.04, 0.05)) return part(s.colour * 0.8f, 0.9f);  // ear
  const double leg = thin(0.05 * s.width / 2, fp) / (s.width / 2);
  for (double c : {-0.55, -0.38, 0.32, 0.48}) {
    if (std::fabs(a - c) < leg && b < 0.52) return part(b < 0.05 ? s.colour2 : s.colour * 0.85f, cylinder((a - c) / leg));
  }
  const double tail_t = (b - 0.35) / 0.3;  // from the rump down
  if (tail_t > 0 && tail_t < 1 && std::fabs(a - (-0.7 - 0.06 * (1 - tail_t))) < thin(0.012 * s.width, fp) / (s.width / 2)) {
    return part(s.colour * 0.7f, 0.8f);
  }
  return false;
}

bool cone(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  if (ly < 0.06 * s.height) {
    if (std::fabs(lx) > s.width / 2) return false;
    return set(hit, Material::Rubber, grey(0.1f), s.seed, s.label, lx, ly, s.width, s.height, fp, 0.8f);
  }
  const double half = s.width / 2 * 0.72 * (1 - (ly - 0.06 * s.height) / (0.94 * s.height)) + 0.02;
  if (std::fabs(lx) > half || ly > s.height) return false;
  return set(hit, Material::ConeOrange, s.colour, s.seed, s.label, lx, ly, s.width, s.height, fp, cylinder(lx / half));
}

bool barrel(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double half = s.width / 2 * (0.93 + 0.07 * std::sin(std::numbers::pi * ly / s.height));
  if (std::fabs(lx) > half || ly > s.height) return false;
  const bool lid = ly > s.height * 0.97;
  return set(hit, Material::BarrelMetal, lid ? s.colour * 1.2f : s.colour, s.seed, s.label, lx, ly, s.width, s.height,
             fp, cylinder(lx / half));
}

bool sack(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  const double rx = s.width / 2 * 0.9, ry = s.height * 0.5 * 0.9, cy = s.height * 0.47;
  const double nx = std::fabs(lx / rx), ny = std::fabs((ly - cy) / ry);
  if (ly < 0 || std::pow(nx, 2.4) + std::pow(ny, 2.4) > outline(std::atan2(ly - cy, lx), s.seed, 0.08)) return false;
  const float folds = 1 + 0.12f * fbm(lx, ly, s.seed + 3, 3.0, 2);
  return set(hit, Material::Canvas, s.colour, s.seed, s.label, lx, ly, s.width, s.height, fp,
             dome(lx / rx, (ly - cy) / ry) * folds);
}

}  // namespace

bool shape_hit(const ShapeParams& s, double lx, double ly, double fp, ShapeHit& hit) {
  if (std::fabs(lx) > s.width / 2 || ly < 0 || ly > s.height) return false;
  switch (s.shape) {
    case Shape::Tree: return tree(s, lx, ly, fp, hit, false);
    case Shape::Bush: return tree(s, lx, ly, fp, hit, true);
    case Shape::Pole: {
      const double half = thin(s.width / 2, fp);
      if (std::fabs(lx) > half) return false;
      return set(hit, Material::Metal, s.colour, s.seed, s.label, lx, ly, s.width, s.height, fp, cylinder(lx / half));
    }
    case Shape::StreetLamp: return street_lamp(s, lx, ly, fp, hit);
    case Shape::SignPlate: return sign_plate(s, lx, ly, fp, hit);
    case Shape::TrafficLight: return signal_head(s, lx, ly, 0, s.width / 2, s.height, 3, fp, hit);
    case Shape::SignalPost: {
      const double head = std::min(1.0, s.height * 0.25);
      if (signal_head(s, lx, ly, s.height - head, s.width / 2, head, 2, fp, hit)) return true;
      const double post = thin(0.07, fp);
      if (std::fabs(lx) > post) return false;
      return set(hit, Material::Metal, s.colour2, s.seed, s.label2, lx, ly, s.width, s.height, fp, cylinder(lx / post));
    }
    case Shape::Person: return person(s, lx, ly, fp, hit);
    case Shape::Mast: return mast(s, lx, ly, fp, hit);
    case Shape::Boulder: return boulder(s, lx, ly, fp, hit);
    case Shape::Tyre: return tyre(s, lx, ly, fp, hit);
    case Shape::Animal: return animal(s, lx, ly, fp, hit);
    case Shape::Cone: return cone(s, lx, ly, fp, hit);
    case Shape::Barrel: return barrel(s, lx, ly, fp, hit);
    case Shape::Sack: return sack(s, lx, ly, fp, hit);
  }
  return false;
}

}  // namespace pixood::synth
