// Pictures a person can look at: anomaly overlays (the paper's Figure 1 style), heatmaps and class maps, each
// with a footer that explains it (colour bar, threshold, scoring region, class legend).
#pragma once
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "io/canvas.h"
#include "pixood/image.h"

namespace pixood {

// The colour of a class by its name: the Cityscapes palette for the Cityscapes names and the RailSem19 palette
// for the RailSem19 names (both spellings: "traffic light" / "traffic-light"); other names get generated
// colours from `index` (golden-ratio hues), so a renumbered class keeps its colour.
Rgb class_color(const std::string& name, int index);
// The colour map of score pictures: inferno-like (black → purple → red → orange → pale yellow), for [0, 1].
Rgb score_color(float v);
// The paint of a pixel above the threshold on an overlay: red at the threshold to yellow at 1.
Rgb hot_color(float v, float threshold);
// An overlay's colour bar: gray up to the threshold (not painted), hot_color above.
Rgb threshold_paint(float v, float threshold);

// Where the anomaly score 1 − max_{c ∈ classes} F_c means something: the pixels whose arg-max class is one of
// `classes`, plus every region they enclose (objects standing on the road), i.e. what cannot be reached from
// the top, left or right border through other pixels. 1 = inside. Everywhere when `classes` holds every class.
std::vector<uint8_t> scoring_region(int width, int height, std::span<const uint8_t> class_map,
                                    std::span<const int> classes, int num_classes);

struct OverlayCaption {
  float threshold = 0.5f;
  std::vector<std::string> scoring_classes;  // names of the classes of 1 − max
  bool all_classes = false;                  // the scoring classes are every class of the model
};

// The image darkened, pixels scoring above the threshold painted (hot_color) — faintly outside `region` (empty
// = everywhere), whose border is drawn as a thin cyan line — and a footer: the colour bar with the threshold
// marked, what the score is and what the dimmed part means. The picture is the image's size plus the footer
// (and at least 480 px wide).
RawImage anomaly_overlay(const Image& image, std::span<const float> anomaly, std::span<const uint8_t> region,
                         const OverlayCaption& caption);
// The same picture from an 8-bit RGB frame [height, width, 3] (pixood detect --video-out): equal to
// anomaly_overlay of the frame as load_rgb reads it.
RawImage anomaly_overlay_rgb8(std::span<const uint8_t> rgb, int width, int height, std::span<const float> anomaly,
                              std::span<const uint8_t> region, const OverlayCaption& caption);
// The anomaly map in score_color with a colour bar (threshold marked when ≥ 0) below.
RawImage anomaly_heatmap(int width, int height, std::span<const float> anomaly, float threshold);
// Class ids → class_color of names[id], with a legend of the classes present (by share of the pixels) below.
RawImage class_colors(int width, int height, std::span<const uint8_t> class_map,
                      const std::vector<std::string>& names);

// Footers for pictures: lines of text (word-wrapped), a colour bar, colour swatches with labels.
class Footer {
 public:
  // Text scale for a picture `width` pixels wide (1 up to 1000 px, 2 up to 3000, then 3).
  static int scale_for(int width);
  explicit Footer(int width);
  int width() const { return width_; }
  void text(const std::string& line);
  // A colour bar over [0, 1] (colour(v)), ticks at 0, 0.5 and 1, and a marker with its label at `marker` if ≥ 0.
  void colour_bar(std::function<Rgb(float)> colour, float marker, const std::string& marker_label,
                  const std::string& title);
  struct Swatch {
    Rgb colour;
    std::string label;
  };
  void swatches(const std::vector<Swatch>& items);
  // `top` (8-bit RGB) with the footer below, on a canvas at least as wide as the footer.
  RawImage below(const RawImage& top) const;

 private:
  struct Item {
    int height;
    std::vector<std::string> lines;
    std::vector<Swatch> swatches;
    std::function<Rgb(float)> colour;
    float marker = -1;
    std::string marker_label, title;
  };
  int width_, scale_;
  std::vector<Item> items_;
};

}  // namespace pixood
