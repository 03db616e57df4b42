// Folder runs: input listing, mirrored output paths, the resume journal, keep-going.
#include "detect/folder_run.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <map>
#include <optional>
#include <set>

#include <fmt/format.h>

#include "core/check.h"
#include "io/regular_file.h"

namespace pixood::detect {

namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool supported(const std::string& ext) { return ext == ".png" || ext == ".jpg" || ext == ".jpeg"; }

bool other_image_format(const std::string& ext) {
  static const std::set<std::string> k = {".webp", ".bmp", ".tif", ".tiff", ".gif", ".ppm", ".pgm", ".pnm",
                                          ".pbm",  ".avif", ".heic", ".heif", ".jp2", ".jxl", ".exr", ".tga"};
  return k.count(ext) > 0;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// The absolute, normalised form of a path that may not exist yet (symlinks of its existing part resolved).
fs::path resolved(const fs::path& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal() : r;
}

bool is_below(const fs::path& path, const fs::path& dir) {
  auto d = dir.begin(), p = path.begin();
  for (; d != dir.end(); ++d, ++p) {
    if (d->empty()) continue;  // a trailing separator
    if (p == path.end() || *p != *d) return false;
  }
  return true;
}

// What a non-regular directory entry is, for the listing's message.
std::string entry_kind(const fs::file_status& st) {
  switch (st.type()) {
    case fs::file_type::fifo: return "a FIFO (named pipe), not a regular file";
    case fs::file_type::character: return "a character device, not a regular file";
    case fs::file_type::block: return "a block device, not a regular file";
    case fs::file_type::socket: return "a socket, not a regular file";
    case fs::file_type::not_found: return "a broken symbolic link (its target does not exist)";
    default: return "not a regular file";
  }
}

struct FileId {
  dev_t dev;
  ino_t ino;
  bool operator==(const FileId&) const = default;
};

std::optional<FileId> file_id(const fs::path& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) return std::nullopt;
  return FileId{st.st_dev, st.st_ino};
}

}  // namespace

FolderListing list_inputs(const std::string& input, const std::string& output,
                          const std::vector<std::string>& suffixes) {
  std::error_code ec;
  const fs::file_status st = fs::status(input, ec);
  if (st.type() == fs::file_type::not_found || (ec && st.type() == fs::file_type::none))
    fail("input '{}' does not exist", input);
  FolderListing l;
  const fs::path out(output);
  const auto add = [&](const fs::path& file, const fs::path& rel_no_ext) {
    l.items.push_back({file, rel_no_ext.generic_string(), out / rel_no_ext});
  };
  if (!fs::is_directory(st)) {
    require_regular_file(input, "--input");  // a FIFO or a device would block the reader
    add(fs::path(input), fs::path(input).stem());
    return l;
  }
  // Outputs written beside the inputs (--out = --input) are told apart by their names alone.
  const fs::path out_abs = resolved(output), in_abs = resolved(input);
  const bool separate = out_abs != in_abs;
  std::vector<fs::path> files;
  // Depth first, with the folders on the way (device and inode): a symlink back to one of them is a loop.
  std::vector<FileId> path_ids;
  const std::function<void(const fs::path&)> walk = [&](const fs::path& dir) {
    std::error_code e;
    fs::directory_iterator it(dir, e), end;
    if (e) {
      l.unreadable.push_back({dir.string(), "cannot list this folder: " + e.message()});
      return;
    }
    std::vector<fs::path> subdirs;
    for (; it != end; it.increment(e)) {
      const fs::path p = it->path();
      std::error_code se;
      const fs::file_status s = fs::status(p, se);
      if (fs::is_directory(s)) {
        subdirs.push_back(p);
      } else if (fs::is_regular_file(s)) {
        files.push_back(p);
      } else {
        const std::string ext = lower(p.extension().string());
        if (se.value() == ELOOP)
          l.unreadable.push_back({p.string(), "a symlink loop (too many levels of symbolic links): not followed"});
        else if (supported(ext) || other_image_format(ext))
          l.unreadable.push_back({p.string(), "is " + entry_kind(s) + ": pixood reads regular files only"});
      }
    }
    if (e) l.unreadable.push_back({dir.string(), "cannot list this folder: " + e.message()});
    std::sort(subdirs.begin(), subdirs.end());
    for (const fs::path& d : subdirs) {
      if (separate && is_below(resolved(d), out_abs)) {
        ++l.excluded;  // the run's own outputs are never inputs
        continue;
      }
      const std::optional<FileId> id = file_id(d);
      if (!id) continue;
      if (std::find(path_ids.begin(), path_ids.end(), *id) != path_ids.end()) {
        l.unreadable.push_back({d.string(), fmt::format("a symlink loop: it leads back to '{}', which holds it; "
                                                        "not followed",
                                                        resolved(d).string())});
        continue;
      }
      path_ids.push_back(*id);
      walk(d);
      path_ids.pop_back();
    }
  };
  if (const std::optional<FileId> root = file_id(input)) path_ids.push_back(*root);
  walk(fs::path(input));
  std::sort(files.begin(), files.end());
  for (const fs::path& f : files) {
    const std::string ext = lower(f.extension().string());
    const std::string name = f.filename().string();
    if (std::any_of(suffixes.begin(), suffixes.end(), [&](const std::string& s) { return ends_with(name, s); })) {
      ++l.excluded;
      continue;
    }
    if (other_image_format(ext)) l.unsupported.push_back(f);
    if (!supported(ext)) continue;
    add(f, f.lexically_relative(input).replace_extension());
  }
  PIXOOD_CHECK(!l.items.empty() || !l.unsupported.empty() || !l.unreadable.empty(),
               "folder '{}' holds no .png / .jpg / .jpeg images", input);
  std::map<std::string, const FolderItem*> seen;
  for (const FolderItem& it : l.items) {
    const auto [prev, fresh] = seen.emplace(it.rel, &it);
    PIXOOD_CHECK(fresh, "'{}' and '{}' would write the same outputs ('{}'): rename one of them",
                 prev->second->input.string(), it.input.string(), it.stem.string() + suffixes.at(0));
  }
  return l;
}

std::vector<std::string> output_suffixes(const std::vector<OutputSpec>& outputs) {
  std::vector<std::string> s;
  for (const OutputSpec& o : outputs) s.push_back(o.suffix);
  return s;
}

namespace {

// Listed files that cannot be run: an error naming them, or (keep_going) failures of the run.
void report_bad_files(const FolderListing& listing, bool keep_going, FolderRunResult& r) {
  std::vector<FailedFrame> bad;
  for (const fs::path& p : listing.unsupported)
    bad.push_back({p.string(), "not a PNG or JPEG file: pixood decodes PNG and JPEG only; convert it"});
  bad.insert(bad.end(), listing.unreadable.begin(), listing.unreadable.end());
  if (bad.empty()) return;
  if (!keep_going) {
    std::string names;
    for (size_t i = 0; i < bad.size() && i < 5; ++i) names += (i ? "; " : "") + bad[i].path + ": " + bad[i].message;
    if (bad.size() > 5) names += fmt::format("; and {} more", bad.size() - 5);
    if (listing.unreadable.empty())
      fail("{} image file(s) in a format pixood cannot decode (it reads PNG and JPEG): {}; convert them, or pass "
           "--keep-going to skip them (they are listed at the end)",
           bad.size(), names);
    fail("{} input(s) cannot be read: {}; fix or remove them, or pass --keep-going to skip them (they are listed "
         "at the end)",
         bad.size(), names);
  }
  r.failed = std::move(bad);
}

// An input that is also one of the run's outputs (same file, by device and inode) would be overwritten.
void check_outputs_are_not_inputs(const FolderListing& listing, const std::vector<OutputSpec>& outputs) {
  for (const FolderItem& it : listing.items) {
    const std::optional<FileId> in = file_id(it.input);
    for (const OutputSpec& o : outputs) {
      const fs::path p = output_path(it.stem, o);
      const std::optional<FileId> out = file_id(p);
      PIXOOD_CHECK(!(in && out && *in == *out), "output '{}' is the input '{}': it would be overwritten; choose "
                   "another --out", p.string(), it.input.string());
    }
  }
}

}  // namespace

void refuse_bad_files(const FolderListing& listing) {
  FolderRunResult unused;
  report_bad_files(listing, false, unused);
}

FolderRunResult run_folder(const FolderListing& listing, const std::string& output, const FolderRunOptions& o,
                           const std::function<void(const FolderItem&)>& work,
                           const std::function<void(const FolderItem&)>& redraw) {
  PIXOOD_CHECK(!o.outputs.empty(), "folder run: no outputs");
  const fs::path out(output);
  std::error_code ec;
  fs::create_directories(out, ec);
  PIXOOD_CHECK(fs::is_directory(out, ec), "--out '{}' is not a folder{}", output, ec ? ": " + ec.message() : "");
  FolderRunResult r;
  report_bad_files(listing, o.keep_going, r);
  check_outputs_are_not_inputs(listing, o.outputs);
  RunJournal journal(out, o.settings);
  r.settings_changed = journal.settings_changed();
  // Temporary files of a killed run (AtomicFile's NAME<suffix>.tmp.XXXXXX): never outputs, removed.
  const std::vector<std::string> suffixes = output_suffixes(o.outputs);
  for (auto it = fs::recursive_directory_iterator(out, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const size_t tmp = name.rfind(".tmp.");
    if (tmp == std::string::npos || name.size() != tmp + 11 || !it->is_regular_file(ec)) continue;
    const std::string target = name.substr(0, tmp);
    if (std::any_of(suffixes.begin(), suffixes.end(), [&](const std::string& x) { return ends_with(target, x); }))
      fs::remove(it->path(), ec);
  }
  ec.clear();
  const auto total = static_cast<int64_t>(listing.items.size());
  int64_t k = 0;
  for (const FolderItem& it : listing.items) {
    ++k;
    bool input_changed = false;
    RunJournal::State state = journal.state(it.rel, it.input, it.stem, o.outputs, o.redraw_key, &input_changed);
    if (state == RunJournal::State::Redraw && !redraw) state = RunJournal::State::Todo;
    if (state == RunJournal::State::Done) {
      ++r.reused;
      if (o.progress) o.progress(k, total, it.rel);
      continue;
    }
    const nlohmann::json input_stamp = file_stamp_json(it.input);  // before the work: a change during it counts
    fs::create_directories(it.stem.parent_path(), ec);
    try {
      (state == RunJournal::State::Redraw ? redraw : work)(it);
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::exception& e) {
      // The stages do not know the file: name it, unless the message already does.
      const std::string path = it.input.string();
      const std::string what = e.what();
      if (!o.keep_going) throw Error(what.find(path) == std::string::npos ? path + ": " + what : what);
      r.failed.push_back({it.input.string(), e.what()});
      if (o.progress) o.progress(k, total, it.rel);
      continue;
    }
    journal.record(it.rel, input_stamp, it.stem, o.outputs, o.redraw_key);
    if (state == RunJournal::State::Redraw) {
      ++r.redrawn;
    } else {
      ++r.processed;
      if (input_changed) ++r.changed;
    }
    if (o.progress) o.progress(k, total, it.rel);
  }
  return r;
}

}  // namespace pixood::detect
