// io/png, io/jpeg, io/image: decoding vs tests/fixtures/images, bad input, float RGB conversion, PNG writing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "pixood/error.h"
#include "pixood/image.h"
#include "support/npy_lite.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

std::string image_fixture(const std::string& name) { return test::fixture("images/" + name).string(); }

// Reference samples: the arrays the script encoded (PNG) or Pillow's decode (JPEG), [H, W, C].
test::NpyArray reference(const std::string& stem) { return test::read_npy(test::fixture("images/" + stem + ".npy")); }

void expect_shape(const RawImage& img, const test::NpyArray& ref) {
  ASSERT_EQ(ref.shape.size(), 3u);
  EXPECT_EQ(img.height, ref.shape[0]);
  EXPECT_EQ(img.width, ref.shape[1]);
  EXPECT_EQ(img.channels, ref.shape[2]);
  EXPECT_EQ(img.bit_depth, ref.descr == "<u2" ? 16 : 8);
  ASSERT_EQ(img.samples.size(), ref.values.size());
}

// Every PNG colour type and depth, all five row filters, Adam7, palette (+tRNS), gAMA. Tolerance: exact.
TEST(ImageDecode, PngSamplesAreExact) {
  for (const char* stem : {"rgb8", "rgba8", "gray8", "gray_alpha8", "gray16", "rgb16", "rgba16", "gray_alpha16",
                           "gray1", "gray2", "gray4", "palette8", "palette4_trns", "gama", "interlaced_rgb8",
                           "interlaced_gray16", "interlaced_gray2"}) {
    SCOPED_TRACE(stem);
    const RawImage img = read_image(image_fixture(std::string(stem) + ".png"));
    const test::NpyArray ref = reference(stem);
    expect_shape(img, ref);
    for (size_t i = 0; i < img.samples.size(); ++i) ASSERT_EQ(img.samples[i], ref.values[i]) << "sample " << i;
  }
}

// gama.png carries gAMA = 0.2; its samples must come back as stored (checked exactly above), not corrected.
TEST(ImageDecode, GammaChunkIsIgnored) {
  const std::vector<unsigned char> bytes = test::read_file(image_fixture("gama.png"));
  const std::string s(bytes.begin(), bytes.end());
  ASSERT_NE(s.find("gAMA"), std::string::npos) << "fixture lost its gAMA chunk";
  const RawImage with_gamma = read_image(image_fixture("gama.png"));
  const test::NpyArray ref = reference("gama");
  for (size_t i = 0; i < with_gamma.samples.size(); ++i) ASSERT_EQ(with_gamma.samples[i], ref.values[i]);
}

// Reference: Pillow's decode (libjpeg-turbo 3.x); here libjpeg-turbo 2.1 with the same defaults (islow IDCT,
// fancy upsampling). Tolerance: ±1 per sample, the IDCT/upsampling rounding latitude between libjpeg builds.
TEST(ImageDecode, JpegMatchesPillowWithinOne) {
  for (const char* stem : {"photo420", "photo444", "progressive", "gray_jpeg"}) {
    SCOPED_TRACE(stem);
    const RawImage img = read_image(image_fixture(std::string(stem) + ".jpg"));
    const test::NpyArray ref = reference(stem);
    expect_shape(img, ref);
    double max_diff = 0;
    for (size_t i = 0; i < img.samples.size(); ++i)
      max_diff = std::max(max_diff, std::abs(img.samples[i] - ref.values[i]));
    EXPECT_LE(max_diff, 1.0);
    std::printf("[jpeg vs pillow] %-12s max |diff| %g\n", stem, max_diff);
  }
}

TEST(ImageDecode, FormatComesFromContentNotExtension) {
  test::TempDir dir;
  const auto png_as_jpg = dir / "really_a_png.jpg";
  const auto jpg_as_png = dir / "really_a_jpeg.png";
  std::filesystem::copy_file(image_fixture("rgb8.png"), png_as_jpg);
  std::filesystem::copy_file(image_fixture("photo420.jpg"), jpg_as_png);
  EXPECT_EQ(read_image(png_as_jpg.string()).samples, read_image(image_fixture("rgb8.png")).samples);
  EXPECT_EQ(read_image(jpg_as_png.string()).samples, read_image(image_fixture("photo420.jpg")).samples);
}

void expect_error(const std::string& path, const std::vector<std::string>& parts) {
  SCOPED_TRACE(path);
  try {
    read_image(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(path));  // every message names the file
    for (const auto& p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
  }
}

TEST(ImageDecode, BadFilesNameTheFileAndTheProblem) {
  expect_error(image_fixture("truncated.png"), {"truncated PNG"});
  expect_error(image_fixture("truncated_header.png"), {"truncated PNG"});
  expect_error(image_fixture("truncated.jpg"), {"truncated JPEG"});
  expect_error(image_fixture("corrupt_crc.png"), {"corrupt PNG", "CRC"});
  expect_error(image_fixture("corrupt_zlib.png"), {"corrupt PNG"});
  expect_error(image_fixture("corrupt_sof.jpg"), {"corrupt JPEG", "precision"});
  expect_error(image_fixture("corrupt_scan.jpg"), {"corrupt JPEG", "Corrupt JPEG data"});
  expect_error(image_fixture("zero_width.png"), {"zero-size image (0x5)"});
  expect_error(image_fixture("huge.png"), {"too large", "100000x100000"});
  expect_error(image_fixture("huge.jpg"), {"too large", "60000x60000"});
  // 16000x16000: over the default pixel limit, and with the limit raised, the next defences still hold.
  expect_error(image_fixture("bomb.png"), {"image too large", "PIXOOD_MAX_IMAGE_PIXELS"});
  ::setenv("PIXOOD_MAX_IMAGE_PIXELS", "268435456", 1);
  expect_error(image_fixture("bomb.png"), {"cannot fit"});
  expect_error(image_fixture("memory_hog.jpg"), {"more than the decoder's 1024 MiB"});
  ::unsetenv("PIXOOD_MAX_IMAGE_PIXELS");
  expect_error(image_fixture("not_an_image.gif"), {"unsupported image format GIF"});
  expect_error(image_fixture("random.bin"), {"unsupported image format (not PNG or JPEG)"});
  expect_error(image_fixture("no_such_file.png"), {"does not exist"});
  test::TempDir dir;
  test::write_file(dir / "empty.png", {});
  expect_error((dir / "empty.png").string(), {"empty file"});
}

// Every prefix of a PNG and a JPEG, and every single-byte corruption of a small PNG: an Error or an image, never
// a crash (the sanitizer build checks the memory side).
TEST(ImageDecode, EveryTruncationIsAnError) {
  for (const char* name : {"interlaced_rgb8.png", "progressive.jpg", "palette4_trns.png"}) {
    const std::vector<unsigned char> bytes = test::read_file(image_fixture(name));
    for (size_t n = 0; n < bytes.size(); ++n) {
      SCOPED_TRACE(std::string(name) + " cut at " + std::to_string(n));
      EXPECT_THROW(decode_image({bytes.data(), n}, "cut"), Error);
    }
    EXPECT_NO_THROW(decode_image(bytes, name));
  }
}

TEST(ImageDecode, ByteFlipsNeverCrash) {
  const std::vector<unsigned char> good = test::read_file(image_fixture("gray4.png"));
  int decoded = 0, rejected = 0;
  for (size_t i = 0; i < good.size(); ++i) {
    std::vector<unsigned char> bytes = good;
    bytes[i] ^= 0x5a;
    try {
      decode_image(bytes, "flip");
      ++decoded;
    } catch (const Error&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 0);
  EXPECT_EQ(decoded + rejected, static_cast<int>(good.size()));
}

TEST(ImageToRgb, GrayIsReplicatedAndAlphaDropped) {
  const RawImage la = read_image(image_fixture("gray_alpha8.png"));
  const Image rgb = to_rgb(la);
  ASSERT_EQ(rgb.planes.size(), 3u * la.width * la.height);
  const size_t plane = static_cast<size_t>(la.width) * la.height;
  for (int y = 0; y < la.height; ++y)
    for (int x = 0; x < la.width; ++x) {
      const size_t i = static_cast<size_t>(y) * la.width + x;
      const float v = static_cast<float>(la.at(y, x, 0)) / 255.0f;
      ASSERT_EQ(rgb.planes[i], v);
      ASSERT_EQ(rgb.planes[plane + i], v);
      ASSERT_EQ(rgb.planes[2 * plane + i], v);
    }
  const RawImage rgba = read_image(image_fixture("rgba8.png"));
  const Image from_rgba = to_rgb(rgba);
  EXPECT_EQ(from_rgba.planes[plane + 5], static_cast<float>(rgba.at(0, 5, 1)) / 255.0f);
  EXPECT_EQ(from_rgba.planes[2 * plane + 5], static_cast<float>(rgba.at(0, 5, 2)) / 255.0f);
}

TEST(ImageToRgb, ScalesByBitDepth) {
  RawImage raw;
  raw.width = 3;
  raw.height = 1;
  raw.channels = 1;
  raw.bit_depth = 16;
  raw.samples = {0, 32768, 65535};
  const Image img = to_rgb(raw);
  EXPECT_EQ(img.planes[0], 0.0f);
  EXPECT_EQ(img.planes[1], 32768.0f / 65535.0f);
  EXPECT_EQ(img.planes[2], 1.0f);
  raw.bit_depth = 8;
  raw.samples = {0, 128, 255};
  EXPECT_EQ(to_rgb(raw).planes[1], 128.0f / 255.0f);
  raw.samples.pop_back();
  EXPECT_THROW(to_rgb(raw), Error);
}

TEST(ImageToRgb, LoadRgbIsReadPlusConvert) {
  const Image a = load_rgb(image_fixture("photo420.jpg"));
  const Image b = to_rgb(read_image(image_fixture("photo420.jpg")));
  EXPECT_EQ(a.width, 32);
  EXPECT_EQ(a.height, 24);
  EXPECT_EQ(a.planes, b.planes);
}

TEST(ImageWrite, PngRoundTripsEveryLayout) {
  test::TempDir dir;
  for (const char* name : {"rgb8.png", "rgba16.png", "gray16.png", "gray_alpha8.png", "palette4_trns.png",
                           "photo420.jpg"}) {
    SCOPED_TRACE(name);
    const RawImage img = read_image(image_fixture(name));
    const auto path = (dir / "out.png").string();
    write_png(path, img);
    const RawImage back = read_image(path);
    EXPECT_EQ(back.width, img.width);
    EXPECT_EQ(back.height, img.height);
    EXPECT_EQ(back.channels, img.channels);
    EXPECT_EQ(back.bit_depth, img.bit_depth);
    EXPECT_EQ(back.samples, img.samples);
  }
}

TEST(ImageWrite, Rgb8Convenience) {
  test::TempDir dir;
  std::vector<uint8_t> rgb(4 * 2 * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 10);
  const auto path = (dir / "rgb.png").string();
  write_png_rgb8(path, 4, 2, rgb);
  const RawImage back = read_image(path);
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(std::vector<uint16_t>(rgb.begin(), rgb.end()), back.samples);
  EXPECT_THROW(write_png_rgb8(path, 4, 3, rgb), Error);
}

TEST(ImageWrite, BadImagesAndPathsAreErrors) {
  RawImage img;
  img.width = 2;
  img.height = 1;
  img.channels = 5;
  img.samples.assign(10, 0);
  EXPECT_THAT([&] { encode_png(img); }, ::testing::ThrowsMessage<Error>(HasSubstr("5 channels")));
  img.channels = 1;
  img.samples = {1, 300};
  EXPECT_THAT([&] { encode_png(img); }, ::testing::ThrowsMessage<Error>(HasSubstr("does not fit 8 bits")));
  img.bit_depth = 12;
  EXPECT_THAT([&] { encode_png(img); }, ::testing::ThrowsMessage<Error>(HasSubstr("bit depth 12")));
  img.bit_depth = 16;
  img.samples = {1};
  EXPECT_THAT([&] { encode_png(img); }, ::testing::ThrowsMessage<Error>(HasSubstr("1 samples")));
  img.samples = {1, 2};
  EXPECT_THAT([&] { write_png("/nonexistent-dir/x.png", img); },
              ::testing::ThrowsMessage<Error>(HasSubstr("cannot write '/nonexistent-dir/x.png'")));
}

}  // namespace
}  // namespace pixood
