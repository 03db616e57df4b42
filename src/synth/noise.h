// Hash-based noise and colour helpers for the synthetic world: pure functions of their arguments, so every pixel can
// be shaded independently (and in parallel) with the same result.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace pixood::synth {

struct Rgb {
  float r = 0, g = 0, b = 0;
};
inline Rgb operator+(Rgb a, Rgb b) { return {a.r + b.r, a.g + b.g, a.b + b.b}; }
inline Rgb operator-(Rgb a, Rgb b) { return {a.r - b.r, a.g - b.g, a.b - b.b}; }
inline Rgb operator*(Rgb a, Rgb b) { return {a.r * b.r, a.g * b.g, a.b * b.b}; }
inline Rgb operator*(Rgb a, float s) { return {a.r * s, a.g * s, a.b * s}; }
inline Rgb mix(Rgb a, Rgb b, float t) { return a + (b - a) * t; }
inline Rgb grey(float v) { return {v, v, v}; }

inline float clamp01(float v) { return std::clamp(v, 0.0f, 1.0f); }
inline double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// splitmix64's finaliser.
inline uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
inline uint64_t hash3(uint64_t seed, int64_t a, int64_t b) {
  return mix64(seed ^ mix64(static_cast<uint64_t>(a) * 0x9e3779b97f4a7c15ULL ^
                            mix64(static_cast<uint64_t>(b) + 0x632be59bd9b4e019ULL)));
}
// [0, 1)
inline float hash_unit(uint64_t seed, int64_t a, int64_t b) {
  return static_cast<float>(hash3(seed, a, b) >> 40) * (1.0f / 16777216.0f);
}

// Smooth value noise in [−1, 1] with unit lattice spacing.
inline float value_noise(double x, double y, uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  const double tx = x - fx, ty = y - fy;
  const double sx = tx * tx * tx * (tx * (tx * 6 - 15) + 10), sy = ty * ty * ty * (ty * (ty * 6 - 15) + 10);
  const double a = hash_unit(seed, ix, iy), b = hash_unit(seed, ix + 1, iy);
  const double c = hash_unit(seed, ix, iy + 1), d = hash_unit(seed, ix + 1, iy + 1);
  const double top = a + (b - a) * sx, bottom = c + (d - c) * sx;
  return static_cast<float>(2 * (top + (bottom - top) * sy) - 1);
}

// Fractal sum of `octaves` octaves starting at `frequency` (cycles per unit), in about [−1, 1]. `footprint` is the
// size of one pixel in the same units: octaves finer than about two pixels fade out, so distant surfaces do not
// alias into speckle.
inline float fbm(double x, double y, uint64_t seed, double frequency, int octaves, double footprint = 0) {
  float sum = 0, norm = 0, amp = 1;
  for (int o = 0; o < octaves; ++o) {
    const double fade = footprint > 0 ? std::clamp(1.5 - frequency * footprint * 2.5, 0.0, 1.0) : 1.0;
    if (fade <= 0) break;
    sum += amp * static_cast<float>(fade) * value_noise(x * frequency, y * frequency, seed + static_cast<uint64_t>(o) * 7919);
    norm += amp;
    amp *= 0.5f;
    frequency *= 2.03;
  }
  return norm > 0 ? sum / norm * 1.6f : 0.0f;
}

// Distance to the nearest of one jittered point per unit cell (F1 cellular noise), in [0, ~1.2], and that
// point's cell hash (an id for per-cell colour).
inline float cell_noise(double x, double y, uint64_t seed, uint64_t* cell_id = nullptr) {
  const auto ix = static_cast<int64_t>(std::floor(x)), iy = static_cast<int64_t>(std::floor(y));
  double best = 1e9;
  uint64_t id = 0;
  for (int64_t j = -1; j <= 1; ++j) {
    for (int64_t i = -1; i <= 1; ++i) {
      const uint64_t h = hash3(seed, ix + i, iy + j);
      const double px = static_cast<double>(ix + i) + static_cast<double>(h & 0xffff) / 65536.0;
      const double py = static_cast<double>(iy + j) + static_cast<double>((h >> 16) & 0xffff) / 65536.0;
      const double d = (px - x) * (px - x) + (py - y) * (py - y);
      if (d < best) {
        best = d;
        id = h;
      }
    }
  }
  if (cell_id) *cell_id = id;
  return static_cast<float>(std::sqrt(best));
}

}  // namespace pixood::synth
