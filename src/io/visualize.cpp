// Overlays, heatmaps, class maps and their footers.
#include "io/visualize.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <sstream>

#include "core/check.h"

namespace pixood {

namespace {

constexpr Rgb kFooterBg = {24, 24, 24}, kFooterText = {235, 235, 235}, kRegionLine = {0, 230, 255};
constexpr int kMinPictureWidth = 480;

// Cityscapes' train-id colours and RailSem19's (rs19-config.json), by class name; the two share their common
// classes' colours, so one table serves both.
const std::map<std::string, Rgb>& named_colors() {
  static const std::map<std::string, Rgb> m = {
      {"road", {128, 64, 128}},        {"sidewalk", {244, 35, 232}},    {"building", {70, 70, 70}},
      {"construction", {70, 70, 70}},  {"wall", {102, 102, 156}},       {"fence", {190, 153, 153}},
      {"pole", {153, 153, 153}},       {"traffic light", {250, 170, 30}}, {"traffic-light", {250, 170, 30}},
      {"traffic sign", {220, 220, 0}}, {"traffic-sign", {220, 220, 0}},  {"vegetation", {107, 142, 35}},
      {"terrain", {152, 251, 152}},    {"sky", {70, 130, 180}},         {"person", {220, 20, 60}},
      {"human", {220, 20, 60}},        {"rider", {255, 0, 0}},          {"car", {0, 0, 142}},
      {"truck", {0, 0, 70}},           {"bus", {0, 60, 100}},           {"train", {0, 80, 100}},
      {"on-rails", {0, 80, 100}},      {"motorcycle", {0, 0, 230}},     {"bicycle", {119, 11, 32}},
      {"tram-track", {192, 0, 128}},   {"rail-track", {230, 150, 140}}, {"trackbed", {90, 40, 40}},
      {"rail-raised", {0, 254, 254}},  {"rail-embedded", {0, 68, 63}}};
  return m;
}

Rgb generated_color(int id) {
  const double h = std::fmod(id * 0.618033988749895, 1.0) * 6.0;  // golden-ratio hues
  const int i = static_cast<int>(h);
  const double f = h - i;
  const uint8_t v = 220, p = 60, q = static_cast<uint8_t>(220 - 160 * f), t = static_cast<uint8_t>(60 + 160 * f);
  switch (i) {
    case 0: return {v, t, p};
    case 1: return {q, v, p};
    case 2: return {p, v, t};
    case 3: return {p, q, v};
    case 4: return {t, p, v};
    default: return {v, p, q};
  }
}

Rgb mix(const Rgb& a, const Rgb& b, float t) {
  Rgb out;
  for (size_t c = 0; c < 3; ++c) out[c] = static_cast<uint8_t>(std::lround(a[c] + (b[c] - a[c]) * t));
  return out;
}

RawImage rgb8(int width, int height) {
  RawImage r;
  r.width = width;
  r.height = height;
  r.channels = 3;
  r.bit_depth = 8;
  r.samples.resize(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  return r;
}

void put(RawImage& r, size_t i, const Rgb& c) {
  for (size_t k = 0; k < 3; ++k) r.samples[i * 3 + k] = c[k];
}

std::vector<std::string> wrap(const std::string& text, size_t max_chars) {
  std::vector<std::string> lines;
  std::istringstream words(text);
  std::string word, line;
  while (words >> word) {
    if (!line.empty() && line.size() + 1 + word.size() > max_chars) {
      lines.push_back(line);
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) lines.push_back(line);
  return lines;
}

std::string join_names(const std::vector<std::string>& names, size_t max_names = 6) {
  std::string s;
  for (size_t i = 0; i < names.size() && i < max_names; ++i) s += (i ? ", " : "") + names[i];
  if (names.size() > max_names) s += fmt::format(" and {} more", names.size() - max_names);
  return s;
}

}  // namespace

Rgb class_color(const std::string& name, int index) {
  const auto& m = named_colors();
  const auto it = m.find(name);
  return it != m.end() ? it->second : generated_color(index);
}

Rgb score_color(float v) {
  // matplotlib's inferno at nine evenly spaced points, linear in between.
  static constexpr std::array<Rgb, 9> k = {{{0, 0, 4},
                                            {32, 12, 74},
                                            {87, 16, 109},
                                            {136, 34, 106},
                                            {186, 54, 85},
                                            {228, 92, 48},
                                            {249, 141, 10},
                                            {245, 204, 50},
                                            {252, 255, 164}}};
  const float x = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) * 8.0f : 0.0f;
  const int i = std::min(7, static_cast<int>(x));
  return mix(k[static_cast<size_t>(i)], k[static_cast<size_t>(i) + 1], x - static_cast<float>(i));
}

Rgb threshold_paint(float v, float threshold) { return v > threshold ? hot_color(v, threshold) : Rgb{90, 90, 90}; }

Rgb hot_color(float v, float threshold) {
  const float t = threshold < 1 ? std::clamp((v - threshold) / (1 - threshold), 0.0f, 1.0f) : 1.0f;
  return mix({225, 25, 25}, {255, 235, 60}, t);
}

std::vector<uint8_t> scoring_region(int width, int height, std::span<const uint8_t> class_map,
                                    std::span<const int> classes, int num_classes) {
  const size_t n = static_cast<size_t>(width) * static_cast<size_t>(height);
  PIXOOD_CHECK(class_map.size() == n, "scoring region: {} class ids for {}x{}", class_map.size(), width, height);
  std::vector<uint8_t> in_set(256, 0);
  int distinct = 0;
  for (int c : classes)
    if (c >= 0 && c < 256 && !in_set[static_cast<size_t>(c)]) in_set[static_cast<size_t>(c)] = 1, ++distinct;
  if (distinct >= num_classes) return std::vector<uint8_t>(n, 1);
  // Flood the other pixels from the top, left and right borders; what stays unreached is enclosed.
  std::vector<uint8_t> region(n, 1);
  std::vector<size_t> stack;
  auto seed = [&](int x, int y) {
    const size_t i = static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x);
    if (region[i] && !in_set[class_map[i]]) region[i] = 0, stack.push_back(i);
  };
  for (int x = 0; x < width; ++x) seed(x, 0);
  for (int y = 0; y < height; ++y) seed(0, y), seed(width - 1, y);
  while (!stack.empty()) {
    const size_t i = stack.back();
    stack.pop_back();
    const int x = static_cast<int>(i % static_cast<size_t>(width)), y = static_cast<int>(i / static_cast<size_t>(width));
    if (x > 0) seed(x - 1, y);
    if (x + 1 < width) seed(x + 1, y);
    if (y > 0) seed(x, y - 1);
    if (y + 1 < height) seed(x, y + 1);
  }
  return region;
}

namespace {

// The overlay of image pixels given as `value(i, c)` in [0, 1] (channel c of pixel i), shared by float images
// (pixood detect) and 8-bit video frames (--video-out), so that both are the same picture.
template <class Value>
RawImage overlay_of(int w, int h, const Value& value, std::span<const float> anomaly, std::span<const uint8_t> region,
                    const OverlayCaption& cap) {
  const size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  PIXOOD_CHECK(anomaly.size() == n, "overlay: the anomaly map is {} values for a {}x{} image", anomaly.size(), w, h);
  PIXOOD_CHECK(region.empty() || region.size() == n, "overlay: the region is {} values for a {}x{} image",
               region.size(), w, h);
  RawImage r = rgb8(w, h);
  const int line = std::max(1, Footer::scale_for(w));
  for (size_t i = 0; i < n; ++i) {
    const bool inside = region.empty() || region[i];
    const float dim = inside ? 0.5f : 0.3f, alpha = inside ? 0.75f : 0.25f;
    Rgb base;
    for (size_t c = 0; c < 3; ++c)
      base[c] = static_cast<uint8_t>(std::lround(std::clamp(value(i, c), 0.0f, 1.0f) * dim * 255.0f));
    put(r, i, anomaly[i] > cap.threshold ? mix(base, hot_color(anomaly[i], cap.threshold), alpha) : base);
  }
  if (!region.empty()) {
    // The region's border: region pixels with an outside pixel within `line` (4-neighbour steps per axis).
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x);
        if (!region[i]) continue;
        bool edge = false;
        for (int d = 1; d <= line && !edge; ++d)
          for (const auto& [dx, dy] : std::array<std::pair<int, int>, 4>{{{d, 0}, {-d, 0}, {0, d}, {0, -d}}}) {
            const int xx = x + dx, yy = y + dy;
            if (xx >= 0 && yy >= 0 && xx < w && yy < h &&
                !region[static_cast<size_t>(yy) * static_cast<size_t>(w) + static_cast<size_t>(xx)])
              edge = true;
          }
        if (edge) put(r, i, kRegionLine);
      }
  }
  Footer f(std::max(w, kMinPictureWidth));
  f.colour_bar([&](float v) { return threshold_paint(v, cap.threshold); }, cap.threshold, fmt::format("threshold {:.3f}", cap.threshold),
               "anomaly score");
  const std::string over = cap.all_classes ? fmt::format("all {} classes", cap.scoring_classes.size())
                                           : join_names(cap.scoring_classes);
  f.text(fmt::format("score = 1 - max F_c over {} (F_c: per-class in-distribution score); painted where the "
                     "score > {:.3f}, red to yellow as it rises to 1.",
                     over, cap.threshold));
  if (!region.empty() && !cap.all_classes)
    f.text(fmt::format("Cyan line: the scoring region ({} and what it encloses). Outside it (dimmed) the score "
                       "is high by construction: those pixels are simply not {}.",
                       over, over));
  return f.below(r);
}

}  // namespace

RawImage anomaly_overlay(const Image& image, std::span<const float> anomaly, std::span<const uint8_t> region,
                         const OverlayCaption& cap) {
  const size_t n = static_cast<size_t>(image.width) * static_cast<size_t>(image.height);
  PIXOOD_CHECK(image.planes.size() == 3 * n, "overlay: {} plane values for a {}x{} image", image.planes.size(),
               image.width, image.height);
  return overlay_of(
      image.width, image.height, [&](size_t i, size_t c) { return image.planes[c * n + i]; }, anomaly, region, cap);
}

RawImage anomaly_overlay_rgb8(std::span<const uint8_t> rgb, int width, int height, std::span<const float> anomaly,
                              std::span<const uint8_t> region, const OverlayCaption& cap) {
  PIXOOD_CHECK(rgb.size() == 3 * static_cast<size_t>(width) * static_cast<size_t>(height),
               "overlay: {} RGB bytes for a {}x{} frame", rgb.size(), width, height);
  // As load_rgb converts (a division by 255), so that a frame and the same image give the same picture.
  return overlay_of(
      width, height, [&](size_t i, size_t c) { return static_cast<float>(rgb[3 * i + c]) / 255.0f; }, anomaly,
      region, cap);
}

RawImage anomaly_heatmap(int width, int height, std::span<const float> anomaly, float threshold) {
  PIXOOD_CHECK(anomaly.size() == static_cast<size_t>(width) * static_cast<size_t>(height),
               "heatmap: {} values for {}x{}", anomaly.size(), width, height);
  RawImage r = rgb8(width, height);
  for (size_t i = 0; i < anomaly.size(); ++i) put(r, i, score_color(anomaly[i]));
  Footer f(std::max(width, kMinPictureWidth));
  f.colour_bar(score_color, threshold, threshold >= 0 ? fmt::format("threshold {:.3f}", threshold) : "",
               "anomaly score");
  return f.below(r);
}

RawImage class_colors(int width, int height, std::span<const uint8_t> class_map,
                      const std::vector<std::string>& names) {
  PIXOOD_CHECK(class_map.size() == static_cast<size_t>(width) * static_cast<size_t>(height),
               "class map: {} values for {}x{}", class_map.size(), width, height);
  std::vector<Rgb> palette(256);
  for (size_t c = 0; c < 256; ++c)
    palette[c] = class_color(c < names.size() ? names[c] : std::string(), static_cast<int>(c));
  RawImage r = rgb8(width, height);
  std::vector<uint64_t> counts(256, 0);
  for (size_t i = 0; i < class_map.size(); ++i) {
    put(r, i, palette[class_map[i]]);
    ++counts[class_map[i]];
  }
  std::vector<size_t> order(256);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return counts[a] > counts[b]; });
  std::vector<Footer::Swatch> items;
  for (size_t c : order) {
    if (counts[c] == 0) break;
    const double share = 100.0 * static_cast<double>(counts[c]) / static_cast<double>(class_map.size());
    const std::string name = c < names.size() ? names[c] : fmt::format("class {}", c);
    items.push_back({palette[c], share >= 1 ? fmt::format("{} {:.0f}%", name, share) : fmt::format("{} <1%", name)});
  }
  Footer f(std::max(width, kMinPictureWidth));
  f.text("arg-max class of each pixel (Cityscapes / RailSem19 colours by class name), share of the pixels:");
  f.swatches(items);
  return f.below(r);
}

int Footer::scale_for(int width) { return width <= 1000 ? 1 : width <= 3000 ? 2 : 3; }

Footer::Footer(int width) : width_(width), scale_(scale_for(width)) {}

void Footer::text(const std::string& line) {
  const int margin = 6 * scale_;
  const size_t chars = static_cast<size_t>(std::max(10, (width_ - 2 * margin) / ((5 + 1) * scale_)));
  Item it;
  it.lines = wrap(line, chars);
  it.height = static_cast<int>(it.lines.size()) * (text_height(scale_) + 3 * scale_) + 2 * scale_;
  items_.push_back(std::move(it));
}

void Footer::colour_bar(std::function<Rgb(float)> colour, float marker, const std::string& marker_label,
                        const std::string& title) {
  Item it;
  it.colour = std::move(colour);
  it.marker = marker;
  it.marker_label = marker_label;
  it.title = title;
  it.height = 12 * scale_ + 2 * (text_height(scale_) + 3 * scale_) + 4 * scale_;
  items_.push_back(std::move(it));
}

void Footer::swatches(const std::vector<Swatch>& items) {
  Item it;
  it.swatches = items;
  // Rows are laid out in below(); count them here with the same rule.
  const int margin = 6 * scale_, box = text_height(scale_) + 2 * scale_;
  int x = margin, rows = items.empty() ? 0 : 1;
  for (const Swatch& s : items) {
    const int wi = box + 4 * scale_ + text_width(s.label, scale_) + 12 * scale_;
    if (x + wi > width_ - margin && x > margin) x = margin, ++rows;
    x += wi;
  }
  it.height = rows * (box + 4 * scale_) + 2 * scale_;
  items_.push_back(std::move(it));
}

RawImage Footer::below(const RawImage& top) const {
  int height = 4 * scale_;
  for (const Item& it : items_) height += it.height;
  const int W = std::max(width_, top.width);
  Canvas c(W, top.height + height, kFooterBg);
  c.paste(top, 0, 0);
  const int s = scale_, margin = 6 * s, lh = text_height(s) + 3 * s;
  int y = top.height + 4 * s;
  for (const Item& it : items_) {
    if (it.colour) {
      c.text(margin, y, it.title, s, kFooterText);
      const int bx = margin, bw = std::min(W - 2 * margin, 256 * s), by = y + lh, bh = 10 * s;
      for (int x = 0; x < bw; ++x) {
        const float v = static_cast<float>(x) / static_cast<float>(bw - 1);
        c.fill(bx + x, by, bx + x, by + bh - 1, it.colour(v));
      }
      c.rect(bx - 1, by - 1, bx + bw, by + bh, {200, 200, 200});
      for (const float t : {0.0f, 0.5f, 1.0f}) {
        const int tx = bx + static_cast<int>(std::lround(t * static_cast<float>(bw - 1)));
        const std::string label = fmt::format("{:g}", t);
        c.fill(tx, by + bh, tx, by + bh + 2 * s, kFooterText);
        c.text(std::clamp(tx - text_width(label, s) / 2, 0, W - text_width(label, s)), by + bh + 3 * s, label, s,
               kFooterText);
      }
      if (it.marker >= 0) {
        const int mx = bx + static_cast<int>(std::lround(std::clamp(it.marker, 0.0f, 1.0f) * static_cast<float>(bw - 1)));
        c.fill(mx - (s - 1) / 2 - 1, by - 2 * s, mx + s / 2 + 1, by + bh + 2 * s, {255, 255, 255});
        c.fill(mx - (s - 1) / 2, by - 2 * s + 1, mx + s / 2, by + bh + 2 * s - 1, {0, 0, 0});
        c.text(bx + bw + 8 * s, by + (bh - text_height(s)) / 2, it.marker_label, s, kFooterText);
      }
    }
    for (size_t k = 0; k < it.lines.size(); ++k) c.text(margin, y + static_cast<int>(k) * lh, it.lines[k], s, kFooterText);
    if (!it.swatches.empty()) {
      const int box = text_height(s) + 2 * s;
      int x = margin, row_y = y;
      for (const Swatch& sw : it.swatches) {
        const int wi = box + 4 * s + text_width(sw.label, s) + 12 * s;
        if (x + wi > W - margin && x > margin) x = margin, row_y += box + 4 * s;
        c.fill(x, row_y, x + box - 1, row_y + box - 1, sw.colour);
        c.rect(x, row_y, x + box - 1, row_y + box - 1, {200, 200, 200});
        c.text(x + box + 4 * s, row_y + s, sw.label, s, kFooterText);
        x += wi;
      }
    }
    y += it.height;
  }
  return c.image();
}

}  // namespace pixood
