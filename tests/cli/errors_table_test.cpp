// docs/errors.md is tested, not just written: every row of its table (command line → exit code and a piece of
// the output) is run here against files made on the spot, so the table cannot drift from what pixood does.
#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "core/tensor.h"
#include "io/npy.h"
#include "io/safetensors.h"
#include "model/model_integrity.h"
#include "model/pixood_file.h"
#include "model/random_weights.h"
#include "pixood/image.h"
#include "support/test_support.h"
#include "support/video_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;

struct Row {
  int line = 0;
  std::string command;  // `VAR=v pixood args...` with {placeholders}
  int exit_code = 0;
  std::string expect;   // a substring of stdout + stderr, with {placeholders}
};

// The table rows: lines "| `command` | what | exit | `expected output` |".
std::vector<Row> read_table(const fs::path& md) {
  std::ifstream f(md);
  std::vector<Row> rows;
  const std::regex re(R"(^\| `([^`]+)` \| [^|]* \| (\d+) \| `([^`]+)` \|\s*$)");
  std::string line;
  for (int n = 1; std::getline(f, line); ++n) {
    std::smatch m;
    if (std::regex_match(line, m, re)) rows.push_back({n, m[1], std::stoi(m[2]), m[3]});
  }
  return rows;
}

std::string substitute(std::string s, const std::map<std::string, std::string>& vars) {
  for (const auto& [k, v] : vars) {
    const std::string key = "{" + k + "}";
    for (size_t p = s.find(key); p != std::string::npos; p = s.find(key, p + v.size())) s.replace(p, key.size(), v);
  }
  return s;
}

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs "VAR=v ... pixood args" (split on spaces: the table's arguments hold none) through env.
test::CliResult run(const std::string& command) {
  std::istringstream in(command);
  // A hang (a FIFO waited on) fails the row instead of the suite.
  std::string word, cmd = "timeout -s KILL 300 env";
  bool cli = false;
  while (in >> word) {
    // Appended piecewise: `" " + std::string&&` trips GCC 12's -Wrestrict false positive (PR 105329).
    cmd += ' ';
    if (!cli && word == "pixood") {
      cmd += quote(PIXOOD_CLI_PATH);
      cli = true;
    } else {
      cmd += quote(word);
    }
  }
  cmd += " 2>&1";
  test::CliResult r;
  FILE* p = popen(cmd.c_str(), "r");
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
  return r;
}

void png(const fs::path& p, int w, int h, bool flat) {
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * static_cast<size_t>(h) * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = flat ? 128 : static_cast<uint8_t>((i * 37) % 256);
  write_png_rgb8(p.string(), w, h, rgb);
}

void gray(const fs::path& p, int w, int h, const std::vector<uint16_t>& v) {
  fs::create_directories(p.parent_path());
  RawImage r;
  r.width = w, r.height = h, r.channels = 1, r.samples = v;
  write_png(p.string(), r);
}

// A copy of `model` with one edit to its tensors, digests recomputed (a well-formed file whose values are bad).
void edited_model(const std::string& model, const fs::path& out, const std::function<void(TensorMap&)>& edit) {
  SafetensorsFile f = read_safetensors(model);
  TensorMap t;
  for (const auto& [k, v] : f.tensors) {  // owned copies: the file's tensors borrow a read-only mapping
    Tensor c = Tensor::zeros(v.dtype(), v.shape());
    std::memcpy(c.mutable_data(), v.data(), v.nbytes());
    t[k] = std::move(c);
  }
  edit(t);
  auto meta = f.metadata;
  meta[kIntegrityKey] = integrity_metadata(meta.at("pixood"), t);
  write_safetensors(out.string(), t, meta);
}

// A copy of `model` with its settings JSON edited, digests recomputed (well-formed, digests match, values bad).
void edited_settings(const std::string& model, const fs::path& out, const std::function<void(nlohmann::json&)>& edit) {
  SafetensorsFile f = read_safetensors(model);
  nlohmann::json j = nlohmann::json::parse(f.metadata.at("pixood"));
  edit(j);
  f.metadata["pixood"] = j.dump();
  f.metadata[kIntegrityKey] = integrity_metadata(f.metadata.at("pixood"), f.tensors);
  write_safetensors(out.string(), f.tensors, f.metadata);
}

// The settings text with `inner` spliced in as the value of provenance (nlohmann cannot build 200 000 levels).
void deep_settings(const std::string& model, const fs::path& out, int depth) {
  SafetensorsFile f = read_safetensors(model);
  std::string text = f.metadata.at("pixood");
  const std::string key = "\"provenance\":";
  const size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  text.insert(at + key.size(), "{\"deep\":" + std::string(static_cast<size_t>(depth), '[') +
                                   std::string(static_cast<size_t>(depth), ']') + "},\"was\":");
  f.metadata["pixood"] = text;
  f.metadata[kIntegrityKey] = integrity_metadata(text, f.tensors);
  write_safetensors(out.string(), f.tensors, f.metadata);
}

// A PNG whose IHDR states width x height (CRC recomputed), the rest of `base` unchanged.
void png_with_size(const fs::path& base, const fs::path& out, uint32_t width, uint32_t height) {
  std::vector<unsigned char> b = test::read_file(base);
  for (int i = 0; i < 4; ++i) {
    b[16 + i] = static_cast<unsigned char>(width >> (24 - 8 * i));
    b[20 + i] = static_cast<unsigned char>(height >> (24 - 8 * i));
  }
  uint32_t crc = 0xffffffffu;  // CRC-32 of the chunk type and data (bytes 12..28)
  for (size_t i = 12; i < 29; ++i) {
    crc ^= b[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  crc ^= 0xffffffffu;
  for (int i = 0; i < 4; ++i) b[29 + i] = static_cast<unsigned char>(crc >> (24 - 8 * i));
  test::write_file(out, b);
}

class ErrorsTable : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path d = tmp_.path();
    vars_["tmp"] = d.string();
    vars_["fixtures"] = test::fixtures_dir().string();
    const std::string model = (d / "m.pixood").string();
    const auto r = test::run_cli({"random-model", "--arch", "dinov3_vits16", "--depth", "2", "--embed-dim", "32",
                                  "--heads", "2", "--mlp", "64", "--classes", "3", "--prototypes", "4", "--size", "64",
                                  "--out", model});
    ASSERT_EQ(r.exit_code, 0) << r.out;
    vars_["model"] = model;
    const auto b = test::run_cli({"random-backbone", "--arch", "dinov3_vits16", "--depth", "1", "--embed-dim", "32",
                                  "--heads", "2", "--mlp", "64", "--out", (d / "bb.safetensors").string()});
    ASSERT_EQ(b.exit_code, 0) << b.out;
    vars_["backbone"] = (d / "bb.safetensors").string();
    png(d / "image.png", 64, 48, false);
    vars_["image"] = (d / "image.png").string();
    png(d / "flat.png", 64, 48, true);
    png(d / "one_pixel.png", 1, 1, false);
    png(d / "wide.png", 5000, 2, false);
    png(d / "small.png", 10, 7, false);
    std::vector<unsigned char> bytes = test::read_file(d / "image.png");
    test::write_file(d / "truncated.png", std::vector<unsigned char>(bytes.begin(), bytes.begin() + 60));
    for (size_t i = 40; i < bytes.size() - 20; i += 7) bytes[i] ^= 0x5a;
    test::write_file(d / "corrupt.png", bytes);
    std::ofstream(d / "notes.txt") << "not an image\n";
    // Models: a flipped bit, NaN and out-of-range values with matching digests, no digests, a truncated file.
    std::vector<unsigned char> mb = test::read_file(model);
    std::vector<unsigned char> flipped = mb;
    flipped[flipped.size() - 3] ^= 0x01;
    test::write_file(d / "flipped.pixood", flipped);
    test::write_file(d / "truncated.pixood", std::vector<unsigned char>(mb.begin(), mb.end() - 100));
    edited_model(model, d / "nan.pixood", [](TensorMap& t) { t.at("decoder.0.weight").mutable_data_as<float>()[5] = NAN; });
    edited_model(model, d / "lut7.pixood", [](TensorMap& t) {
      Tensor& l = t.at("np.lut");
      for (int64_t i = 0; i < l.numel(); ++i) l.mutable_data_as<float>()[i] = 7.0f;
    });
    SafetensorsFile f = read_safetensors(model);
    auto meta = f.metadata;
    meta.erase(kIntegrityKey);
    const TensorMap t = f.tensors;
    write_safetensors((d / "legacy.pixood").string(), t, meta);
    // Videos: 10 frames of 64x48, a copy cut off at 90 % (its index at the front), text named .mp4.
    test::write_synthetic_video(d / "clip.mp4", {.frames = 10, .faststart = true});
    std::vector<unsigned char> clip = test::read_file(d / "clip.mp4");
    clip.resize(clip.size() * 9 / 10);
    test::write_file(d / "cut.mp4", clip);
    std::ofstream(d / "notes.mp4") << "not a video\n";
    std::ofstream(d / "notes.mcap") << "not a log\n";
    fs::create_directories(d / "ds/images");
    fs::create_directories(d / "ds/masks");
    // Issue 24's inputs: settings nested deep or out of range (digests recomputed), bad architectures, a removed
    // backbone digest, a folder where the backbone file was, numbers that used to wrap.
    deep_settings(model, d / "deep.pixood", 200000);
    edited_settings(model, d / "std.pixood", [](nlohmann::json& j) { j["preprocess"]["std"] = {1e-44, 0.224, 0.225}; });
    edited_settings(model, d / "mean.pixood", [](nlohmann::json& j) { j["preprocess"]["mean"] = {3e38, 0.456, 0.406}; });
    edited_settings(model, d / "sv40.pixood", [](nlohmann::json& j) { j["schema_version"] = uint64_t{1} << 40; });
    edited_settings(model, d / "sv15.pixood", [](nlohmann::json& j) { j["schema_version"] = 1.5; });
    edited_settings(model, d / "c256.pixood", [](nlohmann::json& j) {
      j["classes"] = nlohmann::json::array();
      for (int c = 0; c < 256; ++c) j["classes"].push_back(std::string("c").append(std::to_string(c)));
    });
    edited_model(model, d / "big.pixood", [](TensorMap& t) { t.at("decoder.0.weight").mutable_data_as<float>()[0] = 3e38f; });
    edited_model(model, d / "patch0.pixood", [](TensorMap& t) {
      t["backbone.patch_embed.proj.weight"] = Tensor::zeros(DType::F32, {32, 3, 0, 0});
    });
    {
      TensorMap bb = read_safetensors(vars_["backbone"]).tensors;
      TensorMap p0 = bb, c0 = bb;
      p0["patch_embed.proj.weight"] = Tensor::zeros(DType::F32, {32, 3, 0, 0});
      write_safetensors((d / "patch0.safetensors").string(), p0);
      c0["cls_token"] = Tensor::zeros(DType::F32, {});
      write_safetensors((d / "cls0.safetensors").string(), c0);
    }
    {
      // DINOv2 of a width no named architecture has, written without pixood's metadata: its head count is unknown.
      ArchConfig a = find_arch("dinov2_vits14");
      a.embed_dim = 96, a.heads = 2, a.depth = 1, a.ffn_hidden = 64;
      write_safetensors((d / "nometa.safetensors").string(), make_random_checkpoint(a, CheckpointLayout::Original, 3));
    }
    {
      // A model referencing its backbone by path; one with that record removed; one whose backbone is a folder.
      PixoodFile m = read_model(model);
      write_safetensors((d / "refbb.safetensors").string(), m.backbone.embedded);
      fs::create_directories(d / "refdir");
      write_safetensors((d / "refdir/bb.safetensors").string(), m.backbone.embedded);
      m.backbone.embedded.clear();
      m.backbone.path = "refbb.safetensors";
      write_model((d / "ref.pixood").string(), m);
      m.backbone.path = "refdir/bb.safetensors";
      write_model((d / "dirbb.pixood").string(), m);
      fs::remove(d / "refdir/bb.safetensors");
      fs::create_directories(d / "refdir/bb.safetensors");
      edited_settings((d / "ref.pixood").string(), d / "nodigest.pixood", [](nlohmann::json& j) {
        j["backbone"].erase("file_size");
        j["backbone"].erase("sha256");
      });
    }
    png_with_size(d / "image.png", d / "huge32.png", 4294967295u, 4294967295u);
    // Odd files: a FIFO named like an image; a folder with an image and a symlink back to itself.
    EXPECT_EQ(::mkfifo((d / "pipe.png").c_str(), 0600), 0);
    fs::create_directories(d / "loop/d");
    png(d / "loop/a.png", 32, 24, false);
    fs::create_directory_symlink(d / "loop", d / "loop/d/up");
    // An MP4 with its index (moov) at the end, cut in half.
    test::write_synthetic_video(d / "moov_full.mp4", {.frames = 4});
    std::vector<unsigned char> moov = test::read_file(d / "moov_full.mp4");
    moov.resize(moov.size() / 2);
    test::write_file(d / "moov.mp4", moov);
    // Folder datasets of two 5x4 frames: masks 0/1 (ds01), the same as 0/255 (ds255), both masks/ and labels/
    // (both); maps of 20 levels in [0, 1] and the same x 1e5.
    for (int i = 0; i < 2; ++i) {
      const std::string name = fmt::format("f{}", i);
      std::vector<uint16_t> m01(20), m255(20);
      std::vector<float> map(20), big(20);
      for (size_t p = 0; p < 20; ++p) {
        const bool pos = (p + static_cast<size_t>(i)) % 4 == 0;
        m01[p] = pos ? 1 : 0;
        m255[p] = pos ? 255 : 0;
        map[p] = static_cast<float>((p * 7 + static_cast<size_t>(i) * 3) % 20) / 19.0f;
        big[p] = map[p] * 1e5f;
      }
      for (const char* ds : {"ds01", "ds255", "both"}) {
        fs::create_directories(d / ds / "images");
        png(d / ds / "images" / (name + ".png"), 5, 4, false);
        gray(d / ds / "masks" / (name + ".png"), 5, 4, std::string(ds) == "ds255" ? m255 : m01);
      }
      gray(d / "both/labels" / (name + ".png"), 5, 4, m01);
      fs::create_directories(d / "maps");
      fs::create_directories(d / "maps1e5");
      write_npy((d / "maps" / (name + ".anomaly.npy")).string(), Tensor::from_f32({4, 5}, map));
      write_npy((d / "maps1e5" / (name + ".anomaly.npy")).string(), Tensor::from_f32({4, 5}, big));
    }
  }

  test::TempDir tmp_;
  std::map<std::string, std::string> vars_;
};

TEST_F(ErrorsTable, EveryRowOfDocsErrorsMdHolds) {
  const std::vector<Row> rows = read_table(fs::path(PIXOOD_SOURCE_DIR) / "docs/errors.md");
  ASSERT_GE(rows.size(), 30u) << "docs/errors.md lost its table?";
  for (const Row& row : rows) {
    const std::string cmd = substitute(row.command, vars_);
    const test::CliResult r = run(cmd);
    EXPECT_EQ(r.exit_code, row.exit_code) << "docs/errors.md:" << row.line << ": " << cmd << "\n" << r.out;
    EXPECT_THAT(r.out, ::testing::HasSubstr(substitute(row.expect, vars_)))
        << "docs/errors.md:" << row.line << ": " << cmd;
    if (row.exit_code == 1) {
      EXPECT_THAT(r.out, ::testing::HasSubstr("error: ")) << "docs/errors.md:" << row.line;
    }
    EXPECT_THAT(r.out, ::testing::Not(::testing::HasSubstr("terminate called"))) << "docs/errors.md:" << row.line;
  }
}

}  // namespace
}  // namespace pixood
