// stages/resample (and the input stage) against torch interpolate outputs in tests/fixtures/resample.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "backend/resample.h"
#include "pixood/image.h"
#include "stages/preprocess.h"
#include "support/npy_lite.h"
#include "support/test_support.h"

namespace pixood {
namespace {

struct Case {
  std::string name, mode, input;
  int out_h = 0, out_w = 0;
  std::optional<double> scale_h, scale_w;
};

std::vector<Case> load_cases() {
  std::ifstream f(test::fixture("resample/cases.txt"));
  std::vector<Case> cases;
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    Case c;
    std::string sh, sw;
    in >> c.name >> c.mode >> c.input >> c.out_h >> c.out_w >> sh >> sw;
    if (sh != "-") c.scale_h = std::stod(sh);
    if (sw != "-") c.scale_w = std::stod(sw);
    cases.push_back(c);
  }
  return cases;
}

ResampleMode mode_of(const std::string& name) {
  static const std::map<std::string, ResampleMode> modes = {{"bilinear", ResampleMode::Bilinear},
                                                            {"bilinear_aa", ResampleMode::BilinearAA},
                                                            {"bicubic", ResampleMode::Bicubic},
                                                            {"bicubic_aa", ResampleMode::BicubicAA}};
  return modes.at(name);
}

PlanarDims dims_of(const test::NpyArray& a) {
  return {static_cast<int>(a.shape.at(0)), static_cast<int>(a.shape.at(1)), static_cast<int>(a.shape.at(2))};
}

// Every case of cases.txt (bilinear / bicubic, antialias or not, by size or scale_factor). Reference: torch
// interpolate, float32 CPU. Tolerance: 1e-5 absolute for inputs in [0, 1], 1e-5 × max|ref| otherwise.
TEST(ResampleParity, AllCasesMatchTorch) {
  const std::vector<Case> cases = load_cases();
  ASSERT_GE(cases.size(), 20u);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const test::NpyArray in = test::read_npy(test::fixture("resample/" + c.input + ".npy"));
    const test::NpyArray ref = test::read_npy(test::fixture("resample/" + c.name + ".npy"));
    ASSERT_EQ(ref.shape, (std::vector<int64_t>{in.shape[0], c.out_h, c.out_w}));
    const std::vector<float> x = in.f32();
    std::vector<float> y;
    if (c.scale_h) {
      // The scale_factor path: the output size comes from floor(in · scale), as torch computed it.
      y = resize_by_scale(mode_of(c.mode), x, dims_of(in), *c.scale_h, *c.scale_w);
    } else {
      y = Resampler(mode_of(c.mode), dims_of(in), c.out_h, c.out_w).run(x);
    }
    ASSERT_EQ(y.size(), ref.values.size());
    const test::Diff d = test::compare(y, ref.f32());
    const bool unit_range = *std::min_element(x.begin(), x.end()) >= 0 && *std::max_element(x.begin(), x.end()) <= 1;
    const double tol = unit_range ? 1e-5 : 1e-5 * d.ref_max_abs;
    EXPECT_LE(d.max_abs, tol) << "max|ref| " << d.ref_max_abs;
    std::printf("[resample parity] %-16s max abs err %.3g (max|ref| %.3g)\n", c.name.c_str(), d.max_abs,
                d.ref_max_abs);
  }
}

// Torch copies an antialiased resize to the same size, and the 4-tap cubic weights are [0, 1, 0, 0] there.
TEST(ResampleParity, SameSizeIsExactCopy) {
  const test::NpyArray in = test::read_npy(test::fixture("resample/pos37.npy"));
  const std::vector<float> x = in.f32();
  for (ResampleMode m : {ResampleMode::Bilinear, ResampleMode::BilinearAA, ResampleMode::Bicubic,
                         ResampleMode::BicubicAA})
    EXPECT_EQ(Resampler(m, dims_of(in), 37, 37).run(x), x);
}

// The DINOv2 offset path: scale_factor (g + 0.1) / 37 gives size g but coordinates differ from the size path.
TEST(ResampleParity, ScaleFactorPathDiffersFromSizePath) {
  const test::NpyArray in = test::read_npy(test::fixture("resample/pos37.npy"));
  const std::vector<float> x = in.f32();
  const auto by_scale = resize_by_scale(ResampleMode::Bicubic, x, dims_of(in), 22.1 / 37, 45.1 / 37);
  const auto by_size = resize_bicubic(x, dims_of(in), 22, 45);
  ASSERT_EQ(by_scale.size(), by_size.size());
  EXPECT_GT(test::compare(by_scale, by_size).max_abs, 0.05);
}

// Same integer formula as synthetic_frame in scripts/make_resample_fixtures.py: interleaved [H, W, 3] uint8.
RawImage synthetic_frame_u8(int height, int width) {
  RawImage img;
  img.width = width;
  img.height = height;
  img.channels = 3;
  img.samples.resize(static_cast<size_t>(3 * height * width));
  for (uint32_t c = 0; c < 3; ++c)
    for (uint32_t y = 0; y < static_cast<uint32_t>(height); ++y)
      for (uint32_t x = 0; x < static_cast<uint32_t>(width); ++x) {
        const uint32_t t = (x * (c + 2) + y * (3 - c)) % 512;
        const uint32_t tri = t < 256 ? t : 511 - t;
        const uint32_t edge = ((x / 37 + y / 23) % 2) * 60;
        uint32_t h = (x * 73856093u) ^ (y * 19349663u) ^ (c * 83492791u + 1u);
        h = (h * 0x9E3779B1u) >> 26;
        img.samples[(y * static_cast<uint32_t>(width) + x) * 3 + c] =
            static_cast<uint16_t>((tri * 6 + edge * 4 + h * 4) / 8);
      }
  return img;
}

// [3, H, W] f32 = u8 / 255, as the script's torch input.
std::vector<float> synthetic_frame(int height, int width) { return to_rgb(synthetic_frame_u8(height, width)).planes; }

std::vector<int> sampled_frame_rows() {
  std::vector<int> picked;
  for (int r = 0; r < 308; r += 4) picked.push_back(r);
  picked.push_back(307);
  return picked;
}

// The per-frame image resize of the original PixOOD at its real size: 2048x1024 -> 630x308, bilinear AA.
// Reference: torch interpolate (every 4th row + the last, and float64 row/column sums of the whole output).
// Tolerance: 1e-5 per value; sums within 1e-5 per summed value.
TEST(ResampleParity, FrameBilinearAntialiased2048x1024To630x308) {
  const std::vector<float> x = synthetic_frame(1024, 2048);
  const std::vector<float> y = resize_bilinear_aa(x, {3, 1024, 2048}, 308, 630);
  ASSERT_EQ(y.size(), 3u * 308 * 630);
  const test::NpyArray rows = test::read_npy(test::fixture("resample/frame_rows.npy"));
  const test::NpyArray row_sums = test::read_npy(test::fixture("resample/frame_row_sums.npy"));
  const test::NpyArray col_sums = test::read_npy(test::fixture("resample/frame_col_sums.npy"));
  const std::vector<int> picked = sampled_frame_rows();
  ASSERT_EQ(rows.shape, (std::vector<int64_t>{3, static_cast<int64_t>(picked.size()), 630}));
  std::vector<float> mine;
  for (int c = 0; c < 3; ++c)
    for (int r : picked) mine.insert(mine.end(), y.begin() + (c * 308 + r) * 630, y.begin() + (c * 308 + r + 1) * 630);
  const test::Diff d = test::compare(mine, rows.f32());
  EXPECT_LE(d.max_abs, 1e-5);
  double row_err = 0, col_err = 0;
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 308; ++r) {
      double s = 0;
      for (int k = 0; k < 630; ++k) s += y[static_cast<size_t>((c * 308 + r) * 630 + k)];
      row_err = std::max(row_err, std::abs(s - row_sums.values[static_cast<size_t>(c * 308 + r)]));
    }
    for (int k = 0; k < 630; ++k) {
      double s = 0;
      for (int r = 0; r < 308; ++r) s += y[static_cast<size_t>((c * 308 + r) * 630 + k)];
      col_err = std::max(col_err, std::abs(s - col_sums.values[static_cast<size_t>(c * 630 + k)]));
    }
  }
  EXPECT_LE(row_err, 630 * 1e-5);
  EXPECT_LE(col_err, 308 * 1e-5);
  std::printf("[resample parity] frame: sampled rows max abs err %.3g, row sums %.3g, column sums %.3g\n",
              d.max_abs, row_err, col_err);
}

// The whole input stage at the real size: PNG encode/decode, to_rgb, target_size (label 640, p 14, paper
// rounding), preprocess. Reference: the torch frame output above, normalised in float as torchvision does.
// Tolerance: 1e-5 × max|ref|.
TEST(ResampleParity, FramePngToNetworkInput) {
  const RawImage decoded = decode_image(encode_png(synthetic_frame_u8(1024, 2048)), "synthetic frame");
  const Image img = to_rgb(decoded);
  const InputSize size = target_size(img.height, img.width, 640, 14, Rounding::Paper);
  ASSERT_EQ(size, (InputSize{308, 630}));
  const Tensor x = preprocess(img, size);
  const float* v = x.data_as<float>();
  const test::NpyArray rows = test::read_npy(test::fixture("resample/frame_rows.npy"));
  const std::vector<int> picked = sampled_frame_rows();
  std::vector<float> mine, ref;
  for (size_t c = 0; c < 3; ++c)
    for (size_t i = 0; i < picked.size(); ++i)
      for (size_t k = 0; k < 630; ++k) {
        mine.push_back(v[(c * 308 + static_cast<size_t>(picked[i])) * 630 + k]);
        const auto t = static_cast<float>(rows.values[(c * picked.size() + i) * 630 + k]);
        ref.push_back((t - kImagenetMean[c]) / kImagenetStd[c]);
      }
  const test::Diff d = test::compare(mine, ref);
  EXPECT_LE(d.max_abs, 1e-5 * d.ref_max_abs);
  std::printf("[resample parity] frame PNG -> network input: max abs err %.3g (max|ref| %.3g)\n", d.max_abs,
              d.ref_max_abs);
}

}  // namespace
}  // namespace pixood
