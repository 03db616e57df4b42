// merge_shards: the shards' chunk files, renumbered into one state folder per run.
#include "eval/shards.h"

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>

#include "core/check.h"
#include "io/atomic_file.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

std::string read_text(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  PIXOOD_CHECK(f.good(), "merge_shards: {} is missing (was the shard run?)", path.string());
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::vector<fs::path> sorted_entries(const fs::path& dir, bool directories) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir))
    if (directories ? e.is_directory() : e.is_regular_file()) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

// A hard link where the filesystem allows (no copy of large maps), a copy otherwise.
void link_or_copy(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_hard_link(from, to, ec);
  if (ec) fs::copy_file(from, to, fs::copy_options::overwrite_existing);
}

bool is_pixel_chunk(const fs::path& p) {
  const std::string name = p.filename().string();
  return name.rfind("pixels_", 0) == 0 && p.extension() == ".bin";
}

}  // namespace

size_t merge_shards(const std::string& out, const std::vector<std::string>& shard_outs) {
  PIXOOD_CHECK(!shard_outs.empty(), "merge_shards: no shards");
  const fs::path state = fs::path(out) / "state";
  fs::create_directories(state);
  std::vector<std::string> ids;
  for (const fs::path& d : sorted_entries(fs::path(shard_outs[0]) / "state", true))
    ids.push_back(d.filename().string());
  PIXOOD_CHECK(!ids.empty(), "merge_shards: {} holds no run state", shard_outs[0]);
  size_t chunks_total = 0;
  for (const std::string& id : ids) {
    const fs::path merging = state / (id + ".merging");
    fs::remove_all(merging);
    fs::create_directories(merging);
    const std::string settings = read_text(fs::path(shard_outs[0]) / "state" / id / "settings.json");
    int chunk = 0;
    for (const std::string& shard : shard_outs) {
      const fs::path dir = fs::path(shard) / "state" / id;
      PIXOOD_CHECK(fs::is_directory(dir), "merge_shards: shard {} has no state for run {}", shard, id);
      PIXOOD_CHECK(read_text(dir / "settings.json") == settings,
                   "merge_shards: shard {} was run with other settings than {} (run {})", shard, shard_outs[0], id);
      for (const fs::path& f : sorted_entries(dir, false)) {
        const std::string name = f.filename().string();
        PIXOOD_CHECK(name.rfind("segments_", 0) != 0, "merge_shards: {} holds segment state (shards run the pixel "
                     "pass only)", dir.string());
        if (is_pixel_chunk(f)) link_or_copy(f, merging / fmt::format("pixels_{:06d}.bin", ++chunk));
      }
      if (fs::is_directory(dir / "maps"))  // a tree: frame ids hold their dataset's sub-folders
        for (const auto& e : fs::recursive_directory_iterator(dir / "maps")) {
          if (!e.is_regular_file()) continue;
          const fs::path to = merging / "maps" / fs::relative(e.path(), dir / "maps");
          fs::create_directories(to.parent_path());
          link_or_copy(e.path(), to);
        }
    }
    write_file_atomic((merging / "settings.json").string(), settings);
    fs::remove_all(state / id);
    fs::rename(merging, state / id);
    chunks_total += static_cast<size_t>(chunk);
  }
  return chunks_total;
}

}  // namespace pixood::eval
