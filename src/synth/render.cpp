// Ray casting and shading of a synthetic scene, and the simulated camera (exposure, blur, noise, quantisation).
#include "synth/render.h"

#include <algorithm>
#include <cmath>

namespace pixood::synth {
namespace {

void project(const Camera& c, double X, double Y, double Z, double& sx, double& sy) {
  sx = c.cx + c.f * X / Z;
  sy = c.cy - c.f * (Y - c.height) / Z;
}

void clamp_rect(double x0, double x1, double y0, double y1, int w, int h, int& sx0, int& sx1, int& sy0, int& sy1) {
  const double W = w, H = h;
  sx0 = static_cast<int>(std::floor(std::clamp(x0, -1.0, W + 1)));
  sx1 = static_cast<int>(std::ceil(std::clamp(x1, -1.0, W + 1)));
  sy0 = static_cast<int>(std::floor(std::clamp(y0, -1.0, H + 1)));
  sy1 = static_cast<int>(std::ceil(std::clamp(y1, -1.0, H + 1)));
}

void consider(const Trace& c, Trace& all, Trace& base) {
  if (c.depth < all.depth) all = c;
  if (c.anomaly == 0 && c.depth < base.depth) base = c;
}

// Ray (dx, dy, 1) from the camera against an AABB: entry distance and the entry axis (0 x, 1 y, 2 z).
bool hit_box(const Box& b, double h, double dx, double dy, double& t_hit, int& axis) {
  double t0 = b.z0, t1 = b.z1;  // z: origin 0, direction 1
  axis = 2;
  const auto slab = [&](double o, double d, double lo, double hi, int a) {
    if (std::fabs(d) < 1e-12) return o >= lo && o <= hi;
    double ta = (lo - o) / d, tb = (hi - o) / d;
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      axis = a;
    }
    t1 = std::min(t1, tb);
    return t0 <= t1;
  };
  if (!slab(0.0, dx, b.x0, b.x1, 0) || !slab(h, dy, b.y0, b.y1, 1)) return false;
  if (t0 <= 0.05) return false;
  t_hit = t0;
  return true;
}

Rgb sky_colour(const Scene& s, double dx, double dy) {
  const Lighting& L = s.light;
  const double elev = dy / std::sqrt(dx * dx + dy * dy + 1);
  Rgb c = mix(L.sky_horizon, L.sky_top, static_cast<float>(std::pow(smoothstep(-0.02, 0.6, elev), 0.7)));
  if (dy > 0.003) {
    const double t = 1500.0 / dy;  // a cloud layer 1.5 km up
    const double n = fbm(dx * t / 900.0, t / 900.0, s.seed + 11, 1.0, 5);
    const double cover = smoothstep(0.9 - 1.6 * L.cloud_cover, 1.25 - 1.6 * L.cloud_cover, n);
    const float fade = static_cast<float>(smoothstep(0.0, 0.12, elev));
    const Rgb cloud = mix(grey(0.93f), grey(0.62f), static_cast<float>(smoothstep(0.3, 1.0, n)) * 0.6f);
    c = mix(c, cloud, static_cast<float>(cover) * (0.35f + 0.65f * fade));
  }
  return c;
}

Rgb shade(const Scene& s, const Trace& t, double dx, double dy) {
  if (t.kind == HitKind::None) return sky_colour(s, dx, dy);
  const Rgb albedo = material_colour(t.part, t.surface);
  if (t.part.material == Material::Lamp) return albedo;
  const Lighting& L = s.light;
  const double ndotl = std::max(0.0, t.nx * L.sun_x + t.ny * L.sun_y + t.nz * L.sun_z);
  double lit = (L.ambient + L.sun * (t.kind == HitKind::Billboard ? 0.35 + 0.5 * ndotl : ndotl)) /
               (L.ambient + L.sun * L.sun_y);
  if (t.kind == HitKind::Ground) {
    for (const Shadow& sh : s.shadows) {
      const double ex = (t.X - sh.X) / sh.rx, ez = (t.Z - sh.Z) / sh.rz;
      const double d2 = ex * ex + ez * ez;
      if (d2 < 1) lit *= 1 - sh.strength * smoothstep(1.0, 0.35, d2);
    }
  }
  const Rgb c = albedo * static_cast<float>(lit * t.surface.shade);
  if (t.kind == HitKind::Overlay) return c;
  const float haze = static_cast<float>(1 - std::exp(-t.depth / L.haze_distance));
  return mix(c, L.haze, haze);
}

}  // namespace

void Scene::prepare(int w, int h) {
  width = w;
  height = h;
  for (Box& b : boxes) {
    if (b.z0 < 0.3) {
      b.sx0 = 0, b.sx1 = w, b.sy0 = 0, b.sy1 = h;
      continue;
    }
    double x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18;
    for (double X : {b.x0, b.x1}) {
      for (double Y : {b.y0, b.y1}) {
        for (double Z : {b.z0, b.z1}) {
          double sx = 0, sy = 0;
          project(camera, X, Y, Z, sx, sy);
          x0 = std::min(x0, sx), x1 = std::max(x1, sx), y0 = std::min(y0, sy), y1 = std::max(y1, sy);
        }
      }
    }
    clamp_rect(x0, x1, y0, y1, w, h, b.sx0, b.sx1, b.sy0, b.sy1);
  }
  for (Billboard& b : billboards) {
    if (b.Z < 0.3) {
      b.sx1 = b.sx0 - 1;
      continue;
    }
    double xa = 0, ya = 0, xb = 0, yb = 0;
    project(camera, b.X - b.shape.width / 2, b.y0 + b.shape.height, b.Z, xa, ya);
    project(camera, b.X + b.shape.width / 2, b.y0, b.Z, xb, yb);
    clamp_rect(xa - 1, xb + 1, ya - 1, yb + 1, w, h, b.sx0, b.sx1, b.sy0, b.sy1);
  }
}

void trace_pixel(const Scene& s, int x, int y, Trace& all, Trace& base) {
  const Camera& cam = s.camera;
  const double dx = (x + 0.5 - cam.cx) / cam.f, dy = (cam.cy - (y + 0.5)) / cam.f;
  all = Trace{};
  base = Trace{};
  if (dy < -1e-9) {
    Trace g;
    g.depth = cam.height / -dy;
    g.kind = HitKind::Ground;
    g.X = dx * g.depth;
    g.Z = g.depth;
    g.nx = 0, g.ny = 1, g.nz = 0;
    // Geometric mean of the lateral and the (foreshortened) longitudinal pixel footprint.
    const double lateral = g.depth / cam.f, along = g.depth * g.depth / (cam.f * cam.height);
    g.surface.footprint = std::sqrt(lateral * along);
    s.ground(g.X, g.Z, g.surface.footprint, g);
    consider(g, all, base);
  }
  for (const Box& b : s.boxes) {
    if (x < b.sx0 || x > b.sx1 || y < b.sy0 || y > b.sy1) continue;
    double t = 0;
    int axis = 0;
    if (!hit_box(b, cam.height, dx, dy, t, axis)) continue;
    if (t >= all.depth && (b.anomaly != 0 || t >= base.depth)) continue;
    Trace c;
    c.depth = t;
    c.kind = HitKind::Box;
    c.anomaly = b.anomaly;
    c.X = dx * t, c.Y = cam.height + dy * t, c.Z = t;
    Surface& sf = c.surface;
    sf.footprint = t / cam.f;
    if (axis == 0) {
      c.part = b.side;
      c.nx = dx > 0 ? -1 : 1, c.ny = 0, c.nz = 0;
      sf.u = c.Z - b.z0, sf.v = c.Y - b.y0, sf.size_u = b.z1 - b.z0, sf.size_v = b.y1 - b.y0, sf.face = Face::Side;
    } else if (axis == 1) {
      c.part = b.top;
      c.nx = 0, c.ny = dy < 0 ? 1 : -1, c.nz = 0;
      sf.u = c.X - b.x0, sf.v = c.Z - b.z0, sf.size_u = b.x1 - b.x0, sf.size_v = b.z1 - b.z0, sf.face = Face::Top;
    } else {
      c.part = b.front;
      c.nx = 0, c.ny = 0, c.nz = -1;
      sf.u = c.X - b.x0, sf.v = c.Y - b.y0, sf.size_u = b.x1 - b.x0, sf.size_v = b.y1 - b.y0, sf.face = Face::Front;
    }
    c.label = c.part.label;
    consider(c, all, base);
  }
  for (const Billboard& b : s.billboards) {
    if (x < b.sx0 || x > b.sx1 || y < b.sy0 || y > b.sy1) continue;
    if (b.Z >= all.depth && (b.anomaly != 0 || b.Z >= base.depth)) continue;
    ShapeHit hit;
    if (!shape_hit(b.shape, dx * b.Z - b.X, cam.height + dy * b.Z - b.y0, b.Z / cam.f, hit)) continue;
    Trace c;
    c.depth = b.Z;
    c.kind = HitKind::Billboard;
    c.anomaly = b.anomaly;
    c.part = hit.part;
    c.surface = hit.surface;
    c.label = hit.part.label;
    c.X = dx * b.Z, c.Y = cam.height + dy * b.Z, c.Z = b.Z;
    c.nx = 0, c.ny = 0, c.nz = -1;
    consider(c, all, base);
  }
  Trace extra;
  s.extra(dx, dy, extra);
  if (extra.kind != HitKind::None) consider(extra, all, base);
  for (Trace* t : {&all, &base}) {
    if (t->kind == HitKind::None) t->label = s.sky_label;
    s.overlay(x, y, *t);
  }
}

Rendered render(const Scene& s) {
  const int W = s.width, H = s.height;
  const size_t n = static_cast<size_t>(W) * static_cast<size_t>(H);
  Rendered out;
  out.width = W, out.height = H;
  out.rgb.resize(n * 3);
  out.labels.resize(n);
  out.anomaly.resize(n);
  out.drivable.resize(n);
  std::vector<float> colour(n * 3);  // [H, W, 3] f32
  const Lighting& L = s.light;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    Trace all, base;
    for (int x = 0; x < W; ++x) {
      trace_pixel(s, x, y, all, base);
      const size_t p = static_cast<size_t>(y) * static_cast<size_t>(W) + static_cast<size_t>(x);
      out.labels[p] = all.label;
      out.anomaly[p] = all.anomaly;
      out.drivable[p] = base.drivable ? 1 : 0;
      const double dx = (x + 0.5 - s.camera.cx) / s.camera.f, dy = (s.camera.cy - (y + 0.5)) / s.camera.f;
      const Rgb c = shade(s, all, dx, dy) * L.tint * L.exposure;
      colour[p * 3] = c.r, colour[p * 3 + 1] = c.g, colour[p * 3 + 2] = c.b;
    }
  }
  // The lens: a [1 2 1]² blur (softens aliased edges), a vignette; the sensor: noise, then 8 bits.
  std::vector<float> horizontal(n * 3);
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const size_t p = static_cast<size_t>(y) * static_cast<size_t>(W);
      const size_t l = (p + static_cast<size_t>(std::max(x - 1, 0))) * 3, c = (p + static_cast<size_t>(x)) * 3,
                   r = (p + static_cast<size_t>(std::min(x + 1, W - 1))) * 3;
      for (int k = 0; k < 3; ++k) horizontal[c + k] = 0.25f * colour[l + k] + 0.5f * colour[c + k] + 0.25f * colour[r + k];
    }
  }
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    const size_t up = static_cast<size_t>(std::max(y - 1, 0)) * static_cast<size_t>(W);
    const size_t mid = static_cast<size_t>(y) * static_cast<size_t>(W);
    const size_t down = static_cast<size_t>(std::min(y + 1, H - 1)) * static_cast<size_t>(W);
    for (int x = 0; x < W; ++x) {
      const double ux = (x + 0.5) / W - 0.5, uy = (y + 0.5) / H - 0.5;
      const float vignette = static_cast<float>(1 - 0.35 * (ux * ux + uy * uy));
      for (int k = 0; k < 3; ++k) {
        const size_t o = static_cast<size_t>(x) * 3 + static_cast<size_t>(k);
        float v = 0.25f * horizontal[up * 3 + o] + 0.5f * horizontal[mid * 3 + o] + 0.25f * horizontal[down * 3 + o];
        const int64_t id = static_cast<int64_t>((mid + static_cast<size_t>(x)) * 3 + static_cast<size_t>(k));
        const float noise = hash_unit(s.seed + 101, id, 0) + hash_unit(s.seed + 103, id, 1) - 1;  // triangular
        v = v * vignette + 0.02f * noise;
        out.rgb[(mid + static_cast<size_t>(x)) * 3 + static_cast<size_t>(k)] =
            static_cast<uint8_t>(std::lround(255.0f * clamp01(v)));
      }
    }
  }
  return out;
}

}  // namespace pixood::synth
