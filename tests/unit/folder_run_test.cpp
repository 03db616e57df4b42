// run/folder_run: mirrored output trees, outputs never read as inputs, unsupported formats reported, keep-going,
// resuming only with the same settings and only whole journal lines.
#include "run/folder_run.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "io/atomic_file.h"
#include "support/test_support.h"

namespace pixood::run {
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
  o.suffixes = kSuffixes;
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
  o.suffixes = kSuffixes;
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
    j << "b";  // no newline: cut short by a crash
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

}  // namespace
}  // namespace pixood::run
