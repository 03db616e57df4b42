// A tiny ray caster for the synthetic world: a pinhole camera over a ground plane, axis-aligned boxes, camera-facing
// billboards (shapes), scene-specific thin structures and a sky; per pixel a native label and a colour.
#pragma once
#include <cstdint>
#include <limits>
#include <vector>

#include "synth/materials.h"
#include "synth/shapes.h"

namespace pixood::synth {

// Camera frame = world frame: X right, Y up, Z forward; the camera sits at (0, height, 0).
struct Camera {
  double f = 500;       // focal length, pixels
  double cx = 0, cy = 0;  // principal point (cy = the horizon row)
  double height = 1.4;  // metres above the ground
};

struct Lighting {
  double ambient = 0.5, sun = 0.5;  // sunlit ground = ambient + sun · sun_y, normalised to 1
  double sun_x = 0.4, sun_y = 0.7, sun_z = -0.3;  // unit vector towards the sun
  float exposure = 1;
  Rgb tint = {1, 1, 1};
  Rgb haze = {0.75f, 0.8f, 0.86f};
  double haze_distance = 300;  // metres for 1 − 1/e of haze
  Rgb sky_top = {0.3f, 0.5f, 0.85f}, sky_horizon = {0.75f, 0.82f, 0.9f};
  double cloud_cover = 0.3;  // 0 clear .. 1 overcast
};

struct Box {
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0, z0 = 0, z1 = 0;  // world AABB
  Part side, top, front;  // faces ±x, +y, ±z
  uint8_t anomaly = 0;    // 1-based inserted-object index, 0 = scene
  int sx0 = 0, sx1 = -1, sy0 = 0, sy1 = -1;  // screen rectangle (set by prepare())
};

struct Billboard {
  ShapeParams shape;      // what it is (its own local geometry)
  double X = 0, Z = 1;    // ground contact point, centre
  double y0 = 0;          // base height above the ground
  uint8_t anomaly = 0;
  int sx0 = 0, sx1 = -1, sy0 = 0, sy1 = -1;
};

// A soft elliptic darkening of the ground.
struct Shadow {
  double X = 0, Z = 0, rx = 1, rz = 1, strength = 0.5;
};

enum class HitKind : uint8_t { None, Ground, Box, Billboard, Extra, Overlay };

// The nearest surface along one pixel's ray.
struct Trace {
  double depth = std::numeric_limits<double>::infinity();
  HitKind kind = HitKind::None;
  uint8_t label = 0;
  uint8_t anomaly = 0;
  bool drivable = false;  // the drivable surface (city: road; rail: the ego track)
  Part part;
  Surface surface;
  double X = 0, Y = 0, Z = 0;  // hit point
  double nx = 0, ny = 0, nz = -1;  // surface normal
};

class Scene {
 public:
  virtual ~Scene() = default;
  // Ground at (X, Z): fills label, drivable, part and surface (not the colour).
  virtual void ground(double X, double Z, double footprint, Trace& t) const = 0;
  // Thin structures traced analytically (wires); replace `best` when nearer.
  virtual void extra(double dx, double dy, Trace& best) const {}
  // Screen-space layers in front of everything (the ego vehicle's hood).
  virtual void overlay(int x, int y, Trace& t) const {}

  // Screen rectangles of boxes and billboards; call once after the scene is built.
  void prepare(int width, int height);

  Camera camera;
  Lighting light;
  std::vector<Box> boxes;
  std::vector<Billboard> billboards;
  std::vector<Shadow> shadows;
  uint8_t sky_label = 0;
  uint64_t seed = 0;  // per-frame noise seed (sky, sensor noise)
  int width = 0, height = 0;
};

// Traces pixel (x, y): `all` = the nearest surface, `base` = the nearest that is not an inserted object.
void trace_pixel(const Scene& scene, int x, int y, Trace& all, Trace& base);

struct Rendered {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;       // [H, W, 3]
  std::vector<uint8_t> labels;    // [H, W] the scene's native ids
  std::vector<uint8_t> anomaly;   // [H, W] 1-based inserted-object index, 0 = none
  std::vector<uint8_t> drivable;  // [H, W] 1 where the scene without the inserted objects is drivable
};

// Every pixel traced and shaded, then the camera: exposure, tint, a slight blur, sensor noise, 8-bit quantisation.
Rendered render(const Scene& scene);

}  // namespace pixood::synth
