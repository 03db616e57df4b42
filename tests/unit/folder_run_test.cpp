// detect/folder_run: mirrored output trees, outputs never read as inputs, unsupported formats reported, keep-going,
// resuming only with the same settings, inputs and outputs and only whole journal lines; non-regular entries and
// symlink loops listed, never a raw filesystem error.
#include "detect/folder_run.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "io/atomic_file.h"
#include "support/test_support.h"

namespace pixood::detect {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

void touch(const fs::path& p) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << "x";
}

void write_output(const fs::path& p) {
  AtomicFile f(p.string());
  f.write("out", 3);
  f.commit();
}

const std::vector<std::string> kSuffixes = {".a.npy", ".b.png"};
const std::vector<OutputSpec> kOutputs = {{".a.npy"}, {".b.png"}};

TEST(FolderRun, NestedFoldersWithEqualNamesMirrorTheTree) {
  test::TempDir tmp;
  touch(tmp / "in" / "01_track" / "000000.png");
  touch(tmp / "in" / "02_track" / "000000.png");
  touch(tmp / "in" / "top.JPG");
  const FolderListing l = list_inputs((tmp / "in").string(), (tmp / "out").string(), kSuffixes);
  ASSERT_EQ(l.items.size(), 3u);
  EXPECT_EQ(l.items[0].rel, "01_track/000000");
  EXPECT_EQ(l.items[0].stem, tmp / "out" / "01_track" / "000000");
  EXPECT_EQ(l.items[1].stem, tmp / "out" / "02_track" / "000000");
  EXPECT_EQ(l.items[2].rel, "top");
  // One folder, one name, two formats: the outputs would collide.
  touch(tmp / "in" / "01_track" / "000000.jpg");
  test::expect_error([&] { list_inputs((tmp / "in").string(), (tmp / "out").string(), kSuffixes); },
                     "would write the same outputs");
}

TEST(FolderRun, OutputsInsideTheInputAreNeverInputs) {
  test::TempDir tmp;
  touch(tmp / "in" / "frame.png");
  touch(tmp / "in" / "out" / "frame.b.png");       // an earlier run's output folder inside the input
  touch(tmp / "in" / "elsewhere" / "x.b.png");     // named like an output
  const FolderListing l = list_inputs((tmp / "in").string(), (tmp / "in" / "out").string(), kSuffixes);
  ASSERT_EQ(l.items.size(), 1u);
  EXPECT_EQ(l.items[0].rel, "frame");
  EXPECT_EQ(l.excluded, 2u);
}

TEST(FolderRun, UnsupportedFormatsAreReportedNotSkipped) {
  test::TempDir tmp;
  touch(tmp / "in" / "a.png");
  touch(tmp / "in" / "b.webp");
  touch(tmp / "in" / "c.BMP");
  touch(tmp / "in" / "notes.txt");
  const FolderListing l = list_inputs((tmp / "in").string(), (tmp / "out").string(), kSuffixes);
  EXPECT_EQ(l.items.size(), 1u);
  ASSERT_EQ(l.unsupported.size(), 2u);
  FolderRunOptions o;
  o.outputs = kOutputs;
  auto work = [&](const FolderItem& it) {
    for (const auto& s : kSuffixes) write_output(it.stem.string() + s);
  };
  test::expect_error([&] { run_folder(l, (tmp / "out").string(), o, work); }, "b.webp");
  o.keep_going = true;
  const FolderRunResult r = run_folder(l, (tmp / "out").string(), o, work);
  EXPECT_EQ(r.processed, 1u);
  ASSERT_EQ(r.failed.size(), 2u);
  EXPECT_THAT(r.failed[0].message, HasSubstr("PNG"));
  // Only webp: still refused without --keep-going, never "no images".
  test::TempDir t2;
  touch(t2 / "in" / "b.webp");
  const FolderListing only = list_inputs((t2 / "in").string(), (t2 / "out").string(), kSuffixes);
  EXPECT_EQ(only.items.size(), 0u);
  EXPECT_EQ(only.unsupported.size(), 1u);
}

TEST(FolderRun, KeepGoingListsFailuresAndResumeSkipsFinishedFrames) {
  test::TempDir tmp;
  for (const char* f : {"a.png", "b.png", "c.png", "d.png"}) touch(tmp / "in" / f);
  const FolderListing l = list_inputs((tmp / "in").string(), (tmp / "out").string(), kSuffixes);
  FolderRunOptions o;
  o.outputs = kOutputs;
  o.settings = {{"model", "m1"}};
  std::vector<std::string> ran;
  auto work = [&](const FolderItem& it) {
    ran.push_back(it.rel);
    if (it.rel == "b") throw std::runtime_error("corrupt");
    for (const auto& s : kSuffixes) write_output(it.stem.string() + s);
  };
  // Without keep-going the first failure ends the run; the frame before it is done.
  EXPECT_THROW(run_folder(l, (tmp / "out").string(), o, work), std::runtime_error);
  EXPECT_EQ(ran, (std::vector<std::string>{"a", "b"}));
  ran.clear();
  o.keep_going = true;
  FolderRunResult r = run_folder(l, (tmp / "out").string(), o, work);
  EXPECT_EQ(ran, (std::vector<std::string>{"b", "c", "d"}));  // "a" was finished by the first run
  EXPECT_EQ(r.reused, 1u);
  EXPECT_EQ(r.processed, 2u);
  ASSERT_EQ(r.failed.size(), 1u);
  EXPECT_THAT(r.failed[0].path, HasSubstr("b.png"));
  // A frame whose output went missing is redone; a torn journal line does not count.
  fs::remove(tmp / "out" / "c.b.png");
  {
    std::ofstream j(tmp / "out" / ".pixood-run.done", std::ios::app);
    j << R"({"f":"b","in":null,"out":{}})";  // no newline: cut short by a crash
  }
  ran.clear();
  r = run_folder(l, (tmp / "out").string(), o, work);
  EXPECT_EQ(ran, (std::vector<std::string>{"b", "c"}));
  // Other settings: nothing is reused.
  o.settings = {{"model", "m2"}};
  ran.clear();
  r = run_folder(l, (tmp / "out").string(), o, work);
  EXPECT_TRUE(r.settings_changed);
  EXPECT_EQ(r.reused, 0u);
  EXPECT_EQ(ran.size(), 4u);
}

// A later write with another mtime (filesystems keep ns, but the kernel's clock ticks coarsely).
void rewrite(const fs::path& p, const std::string& text) {
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::ofstream(p, std::ios::trunc) << text;
}

struct Recorder {
  std::vector<std::string> ran, redrawn;
  std::function<void(const FolderItem&)> work() {
    return [this](const FolderItem& it) {
      ran.push_back(it.rel);
      for (const OutputSpec& s : kPictureOutputs) write_output(output_path(it.stem, s));
    };
  }
  std::function<void(const FolderItem&)> redraw() {
    return [this](const FolderItem& it) {
      redrawn.push_back(it.rel);
      write_output(output_path(it.stem, kPictureOutputs[2]));
    };
  }
  void clear() { ran.clear(), redrawn.clear(); }
  static inline const std::vector<OutputSpec> kPictureOutputs = {{".map.npy"}, {".region.png", true},
                                                                 {".overlay.png", false, true}};
};

// Resume is keyed to what the outputs were computed from: an input replaced (same name), an output emptied or
// deleted, are redone; another redraw key redraws only; `DIR/` and `DIR` are one input.
TEST(FolderRun, ResumeIsKeyedToInputsAndOutputsNotNames) {
  test::TempDir tmp;
  for (const char* f : {"a.png", "b.png", "c.png"}) touch(tmp / "in" / f);
  FolderRunOptions o;
  o.outputs = Recorder::kPictureOutputs;
  o.settings = {{"model", "m1"}};
  o.redraw_key = "t 0.5";
  const std::string out = (tmp / "out").string();
  auto listing = [&](const std::string& in) { return list_inputs(in, out, output_suffixes(o.outputs)); };
  Recorder rec;
  FolderRunResult r = run_folder(listing((tmp / "in").string()), out, o, rec.work(), rec.redraw());
  EXPECT_EQ(r.processed, 3u);
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / ".a.region.png"));  // the hidden output
  rec.clear();
  r = run_folder(listing((tmp / "in").string() + "/"), out, o, rec.work(), rec.redraw());
  EXPECT_EQ(r.reused, 3u) << "a trailing separator is the same input folder";
  EXPECT_TRUE(rec.ran.empty());

  rewrite(tmp / "in" / "a.png", "another image");  // replaced under the same name
  fs::resize_file(tmp / "out" / "b.map.npy", 0);   // an emptied map
  rec.clear();
  r = run_folder(listing((tmp / "in").string()), out, o, rec.work(), rec.redraw());
  EXPECT_EQ(rec.ran, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(r.changed, 1u);
  EXPECT_EQ(r.reused, 1u);

  // Another redraw key (the threshold): the redrawable outputs only; a lost one is redrawn, a lost region redone.
  o.redraw_key = "t 0.2";
  fs::remove(tmp / "out" / ".c.region.png");
  rec.clear();
  r = run_folder(listing((tmp / "in").string()), out, o, rec.work(), rec.redraw());
  EXPECT_EQ(rec.ran, (std::vector<std::string>{"c"}));
  EXPECT_EQ(rec.redrawn, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(r.redrawn, 2u);
  fs::remove(tmp / "out" / "b.overlay.png");
  rec.clear();
  r = run_folder(listing((tmp / "in").string()), out, o, rec.work(), rec.redraw());
  EXPECT_TRUE(rec.ran.empty());
  EXPECT_EQ(rec.redrawn, (std::vector<std::string>{"b"}));
  // Without a redraw function a stale picture means the whole work.
  o.redraw_key = "t 0.9";
  rec.clear();
  r = run_folder(listing((tmp / "in").string()), out, o, rec.work());
  EXPECT_EQ(rec.ran.size(), 3u);

  // Records of the old journal format (one name per line) are not trusted.
  std::ofstream(tmp / "out" / ".pixood-run.done", std::ios::trunc) << "a\nb\nc\n";
  rec.clear();
  r = run_folder(listing((tmp / "in").string()), out, o, rec.work(), rec.redraw());
  EXPECT_EQ(rec.ran.size(), 3u);
}

// One input image (in/a.png) run into out/ with the picture outputs.
struct OneFrameRun {
  test::TempDir tmp;
  FolderRunOptions options = [] {
    FolderRunOptions o;
    o.outputs = Recorder::kPictureOutputs;
    return o;
  }();
  std::string out = (tmp / "out").string();
  FolderListing listing = [this] {
    touch(tmp / "in" / "a.png");
    return list_inputs((tmp / "in").string(), out, output_suffixes(options.outputs));
  }();
  Recorder rec;
};

// A journal line nested 200 000 deep (a tampered or damaged journal) is not trusted and no crash: journal lines are
// read through the bounded JSON parse (issue 24; nlohmann copies recursively, so such a record overflowed the stack).
TEST(FolderRun, DeeplyNestedJournalLinesAreNotTrusted) {
  OneFrameRun f;
  run_folder(f.listing, f.out, f.options, f.rec.work(), f.rec.redraw());
  ASSERT_EQ(f.rec.ran.size(), 1u);
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  std::ofstream(f.tmp / "out" / ".pixood-run.done", std::ios::trunc)
      << R"({"f": "a", "in": )" << deep << R"(, "out": {}, "key": ""})" << "\n";
  f.rec.clear();
  const FolderRunResult r = run_folder(f.listing, f.out, f.options, f.rec.work(), f.rec.redraw());
  EXPECT_EQ(f.rec.ran, (std::vector<std::string>{"a"}));
  EXPECT_EQ(r.reused, 0u);
}

// The journal stays bounded however many redraws append lines.
TEST(FolderRun, JournalIsCompacted) {
  OneFrameRun f;
  for (int i = 0; i < 100; ++i) {
    f.options.redraw_key = std::to_string(i);
    run_folder(f.listing, f.out, f.options, f.rec.work(), f.rec.redraw());
  }
  EXPECT_EQ(f.rec.redrawn.size(), 99u);
  std::ifstream j(f.tmp / "out" / ".pixood-run.done");
  const auto lines = std::count(std::istreambuf_iterator<char>(j), std::istreambuf_iterator<char>(), '\n');
  EXPECT_LE(lines, 70);
}

// Entries that are no regular file, loops, unreadable folders: named before any work; --keep-going skips and lists
// them. A FIFO as the input itself is refused without opening it.
TEST(FolderRun, OddEntriesAreListedNeverFatalWithKeepGoing) {
  test::TempDir tmp;
  touch(tmp / "in" / "a.png");
  touch(tmp / "in" / "deep" / "b.png");
  ASSERT_EQ(::mkfifo((tmp / "in" / "pipe.png").c_str(), 0600), 0);
  fs::create_symlink(tmp / "in", tmp / "in" / "deep" / "up");           // a loop back to the input
  fs::create_symlink(tmp / "in" / "none.png", tmp / "in" / "gone.png");  // a broken link
  fs::create_symlink(tmp / "in" / "deep", tmp / "in" / "again");         // a second path to a folder: not a loop
  const std::string out = (tmp / "out").string();
  const FolderListing l = list_inputs((tmp / "in").string(), out, kSuffixes);
  ASSERT_EQ(l.items.size(), 3u);  // a, again/b, deep/b
  ASSERT_EQ(l.unreadable.size(), 4u);  // the loop seen from deep/ and from again/, the FIFO, the broken link
  std::string all;
  for (const FailedFrame& f : l.unreadable) all += f.path + ": " + f.message + "\n";
  EXPECT_THAT(all, HasSubstr("pipe.png: is a FIFO (named pipe), not a regular file"));
  EXPECT_THAT(all, HasSubstr("gone.png: is a broken symbolic link"));
  EXPECT_THAT(all, HasSubstr("deep/up: a symlink loop: it leads back to"));
  FolderRunOptions o;
  o.outputs = kOutputs;
  auto work = [&](const FolderItem& it) {
    for (const auto& s : kSuffixes) write_output(it.stem.string() + s);
  };
  test::expect_error([&] { run_folder(l, out, o, work); }, "4 input(s) cannot be read: ");
  o.keep_going = true;
  const FolderRunResult r = run_folder(l, out, o, work);
  EXPECT_EQ(r.processed, 3u);
  EXPECT_EQ(r.failed.size(), 4u);
  test::expect_error([&] { list_inputs((tmp / "in" / "pipe.png").string(), out, kSuffixes); },
                     "--input '" + (tmp / "in" / "pipe.png").string() + "' is a FIFO");
  test::expect_error([&] { list_inputs((tmp / "none").string(), out, kSuffixes); }, "does not exist");
}

// An output that is an input (by identity: a hard link, a symlink) is refused before anything is written.
TEST(FolderRun, AnOutputThatIsAnInputIsRefused) {
  test::TempDir tmp;
  touch(tmp / "in" / "a.png");
  fs::create_directories(tmp / "out");
  fs::create_hard_link(tmp / "in" / "a.png", tmp / "out" / "a.b.png");
  const std::string out = (tmp / "out").string();
  const FolderListing l = list_inputs((tmp / "in").string(), out, kSuffixes);
  FolderRunOptions o;
  o.outputs = kOutputs;
  bool ran = false;
  test::expect_error([&] { run_folder(l, out, o, [&](const FolderItem&) { ran = true; }); },
                     "is the input '" + (tmp / "in" / "a.png").string() + "'");
  EXPECT_FALSE(ran);
}

}  // namespace
}  // namespace pixood::detect
