// Crash safety of folder runs: `pixood detect` and `pixood eval` killed with SIGKILL at random points and
// restarted end with exactly the bytes of an uninterrupted run, and no kill ever leaves a half-written file under
// a final name (every final-named file is byte-identical to the uninterrupted run's). Tiny model and frames.
#include <algorithm>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <thread>

#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Temporary files of AtomicFile (NAME.tmp.XXXXXX), which a SIGKILL leaves behind; never read as outputs.
bool is_temp(const fs::path& p) { return p.filename().string().find(".tmp.") != std::string::npos; }

// Every regular file below `root` except temporaries and the files `skip` names, relative path → bytes.
std::map<std::string, std::vector<unsigned char>> snapshot(const fs::path& root,
                                                           const std::vector<std::string>& skip = {}) {
  std::map<std::string, std::vector<unsigned char>> out;
  if (!fs::exists(root)) return out;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file() || is_temp(e.path())) continue;
    const std::string rel = fs::relative(e.path(), root).generic_string();
    bool skipped = false;
    for (const std::string& s : skip) skipped = skipped || rel.find(s) != std::string::npos;
    if (skipped) continue;
    std::vector<unsigned char> bytes = test::read_file(e.path());
    if (rel == "report.json") {
      // The one field that differs between any two runs: the command's wall time.
      nlohmann::json j = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
      if (j.is_object()) j.erase("seconds");
      const std::string text = j.dump(2);
      bytes.assign(text.begin(), text.end());
    }
    out[rel] = std::move(bytes);
  }
  return out;
}

// Starts the CLI with stdout/stderr to /dev/null.
pid_t spawn(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    std::string cli = PIXOOD_CLI_PATH;
    argv.push_back(cli.data());
    std::vector<std::string> copy = args;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    FILE* null = std::fopen("/dev/null", "w");
    if (null) {
      dup2(fileno(null), 1);
      dup2(fileno(null), 2);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

// Exit code, or 128 + signal.
int wait_for(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

void write_frames(const fs::path& images, const fs::path& masks, int n) {
  fs::create_directories(images);
  fs::create_directories(masks);
  for (int i = 0; i < n; ++i) {
    const int w = 72 + 8 * (i % 3), h = 48 + 8 * (i % 2);
    std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
    for (size_t k = 0; k < rgb.size(); ++k) rgb[k] = static_cast<uint8_t>((k * 7 + static_cast<size_t>(i) * 31) % 251);
    // The obstacle (mask 1, the lower right quarter) has its own texture, so the maps, and the metrics the eval
    // computes from them, depend on what the model does there.
    for (int y = h / 2 + 1; y < h; ++y)
      for (int x = w / 2 + 1; x < w; ++x)
        for (int c = 0; c < 3; ++c)
          rgb[static_cast<size_t>((y * w + x) * 3 + c)] = static_cast<uint8_t>(c == 1 ? 40 : 200 + 50 * ((x / 3 + y / 3) % 2));
    const std::string name = fmt::format("frame{:02d}", i);
    write_png_rgb8((images / (name + ".png")).string(), w, h, rgb);
    RawImage m;
    m.width = w;
    m.height = h;
    m.channels = 1;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) m.samples.push_back(static_cast<uint16_t>(x > w / 2 && y > h / 2 ? 1 : 0));
    write_png((masks / (name + ".png")).string(), m);
  }
}

// The frames a folder run's journal records (one JSON line each; a later line of a frame replaces an earlier one).
std::set<std::string> journal_frames(const std::vector<unsigned char>& bytes) {
  std::set<std::string> frames;
  const std::string text(bytes.begin(), bytes.end());
  for (size_t pos = 0, nl; (nl = text.find('\n', pos)) != std::string::npos; pos = nl + 1) {
    const nlohmann::json line = nlohmann::json::parse(text.substr(pos, nl - pos), nullptr, false);
    if (line.is_object() && line.contains("f")) frames.insert(line["f"].get<std::string>());
  }
  return frames;
}

bool is_journal(const std::string& rel) { return rel.size() >= 16 && rel.compare(rel.size() - 16, 16, ".pixood-run.done") == 0; }

// Kills `args` at `kills` random points within one uninterrupted run's duration, checking after each kill that
// every final-named output is one of the reference's bytes; then runs it to the end and compares everything.
void kill_and_resume(const std::vector<std::string>& args, const fs::path& out, const fs::path& reference_out,
                     int kills, const std::vector<std::string>& skip) {
  const auto t0 = Clock::now();
  std::vector<std::string> ref_args = args;
  for (std::string& a : ref_args)
    if (a == out.string()) a = reference_out.string();
  ASSERT_EQ(wait_for(spawn(ref_args)), 0);
  const double full_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const auto reference = snapshot(reference_out, skip);
  ASSERT_FALSE(reference.empty());

  std::mt19937 rng(14);
  std::uniform_real_distribution<double> when(0.0, full_ms);
  int killed = 0;
  // A restarted run resumes (a folder run's journal skips finished frames), so it is shorter: the kill point is
  // drawn within the part left, and a run found complete starts over from an empty output folder.
  size_t total = 0;
  for (const auto& [rel, bytes] : reference)
    if (is_journal(rel)) total = static_cast<size_t>(std::count(bytes.begin(), bytes.end(), '\n'));
  for (int k = 0; k < kills; ++k) {
    double left = 1.0;
    if (total > 0) {
      size_t done = 0;
      for (const auto& [rel, bytes] : snapshot(out, skip))
        if (is_journal(rel)) done = static_cast<size_t>(std::count(bytes.begin(), bytes.end(), '\n'));
      if (done >= total) fs::remove_all(out);
      left = done >= total ? 1.0 : static_cast<double>(total - done + 1) / static_cast<double>(total + 1);
    }
    const pid_t pid = spawn(args);
    std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(when(rng) * left));
    ::kill(pid, SIGKILL);
    killed += wait_for(pid) == 128 + SIGKILL ? 1 : 0;
    for (const auto& [rel, bytes] : snapshot(out, skip)) {
      const auto it = reference.find(rel);
      ASSERT_NE(it, reference.end()) << "after kill " << k << ": unexpected output " << rel;
      if (is_journal(rel)) {
        // The folder run's journal grows a line per finished frame (a JSON record with its files' stamps, which
        // differ from the reference's): every whole line records a frame the reference has.
        const std::string got(bytes.begin(), bytes.end()), want(it->second.begin(), it->second.end());
        const std::string whole = got.substr(0, got.rfind('\n') == std::string::npos ? 0 : got.rfind('\n') + 1);
        for (size_t pos = 0, nl; (nl = whole.find('\n', pos)) != std::string::npos; pos = nl + 1) {
          const nlohmann::json line = nlohmann::json::parse(whole.substr(pos, nl - pos), nullptr, false);
          ASSERT_TRUE(line.is_object() && line.contains("f")) << "after kill " << k << ": journal line " << got;
          ASSERT_NE(want.find("\"f\":" + line["f"].dump() + ","), std::string::npos)
              << "after kill " << k << ": journal " << rel << " records a frame the reference has not: " << got;
        }
        continue;
      }
      ASSERT_EQ(bytes, it->second) << "after kill " << k << ": " << rel << " differs (half-written?)";
    }
  }
  EXPECT_GE(killed, kills / 2) << "most kills should land while the command runs";
  ASSERT_EQ(wait_for(spawn(args)), 0);
  const auto final_state = snapshot(out, skip);
  EXPECT_EQ(final_state.size(), reference.size());
  for (const auto& [rel, bytes] : reference) {
    const auto it = final_state.find(rel);
    ASSERT_NE(it, final_state.end()) << rel << " missing after the resumed run";
    if (is_journal(rel)) {  // its records hold the outputs' times: the same frames, each finished
      EXPECT_EQ(journal_frames(it->second), journal_frames(bytes)) << rel;
      continue;
    }
    EXPECT_EQ(it->second, bytes) << rel << " differs from the uninterrupted run";
  }
}

TEST(CrashCli, DetectKilledAndRestartedMatchesAnUninterruptedRun) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  write_frames(tmp / "images", tmp / "masks", 8);
  const fs::path out = tmp / "out";
  kill_and_resume({"detect", "--model", model, "--input", (tmp / "images").string(), "--output", out.string(),
                   "--save-heatmap", "--save-classes", "--threads", "1", "--backend", "ref"},
                  out, tmp / "reference", 12, {});
}

TEST(CrashCli, EvalKilledAndRestartedMatchesAnUninterruptedRun) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  write_frames(tmp / "ds/images", tmp / "ds/masks", 8);
  const fs::path out = tmp / "eval";
  // state/ is the resumable checkpoint (its chunks depend on where runs stopped); the outputs — report (less its
  // wall time), frame table, curves, overlays — must be the uninterrupted run's bytes.
  kill_and_resume({"eval", "--dataset", "folder", "--root", (tmp / "ds").string(), "--model", model, "--out",
                   out.string(), "--threads", "1", "--worst", "2", "--backend", "ref"},
                  out, tmp / "reference", 12, {"state/"});
  // The report depends on the maps: a constant score would give AUROC 0.5 and AP = the positive rate.
  std::ifstream f(tmp / "reference" / "report.json");
  const nlohmann::json run = nlohmann::json::parse(f)["runs"].at(0);
  const double auroc = run["auroc"].get<double>(), ap = run["ap"].get<double>();
  const double floor = run["constant_score"]["ap"].get<double>();
  EXPECT_GT(std::abs(auroc - 0.5), 0.1) << "AUROC " << auroc;
  EXPECT_GT(std::abs(ap - floor), 0.02) << "AP " << ap << " vs the constant score's " << floor;
}

}  // namespace
}  // namespace pixood
