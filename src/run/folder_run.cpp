// Folder runs: input listing, mirrored output paths, the resume journal, keep-going.
#include "run/folder_run.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "core/check.h"
#include "io/atomic_file.h"
#include "io/json_file.h"

namespace pixood::run {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSettingsFile = ".pixood-run.json";
constexpr const char* kDoneFile = ".pixood-run.done";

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

void write_text_atomic(const fs::path& path, const std::string& text) {
  AtomicFile f(path.string());
  f.write(text.data(), text.size());
  f.commit();
}

// Only whole lines count: a line cut short by a crash is ignored (`whole`: the bytes of the whole lines).
std::set<std::string> read_done(const fs::path& path, size_t& whole) {
  std::set<std::string> done;
  whole = 0;
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = ss.str();
  size_t pos = 0;
  for (size_t nl; (nl = text.find('\n', pos)) != std::string::npos; pos = nl + 1) done.insert(text.substr(pos, nl - pos));
  whole = pos;
  return done;
}

class Journal {
 public:
  explicit Journal(const fs::path& path) : path_(path.string()) {
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    PIXOOD_CHECK(fd_ >= 0, "cannot write '{}': {}", path_, std::strerror(errno));
  }
  // Cuts a line left short by a crash, so that it never joins the next one into another name.
  void truncate(size_t whole_lines_bytes) {
    PIXOOD_CHECK(::ftruncate(fd_, static_cast<off_t>(whole_lines_bytes)) == 0, "cannot write '{}': {}", path_,
                 std::strerror(errno));
  }
  ~Journal() { ::close(fd_); }
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;
  void add(const std::string& rel) {
    const std::string line = rel + "\n";  // one write: appended whole or, after a crash, cut and ignored
    const ssize_t n = ::write(fd_, line.data(), line.size());
    PIXOOD_CHECK(n == static_cast<ssize_t>(line.size()), "cannot write '{}': {}", path_, std::strerror(errno));
  }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace

FolderListing list_inputs(const std::string& input, const std::string& output,
                          const std::vector<std::string>& suffixes) {
  std::error_code ec;
  PIXOOD_CHECK(fs::exists(input, ec), "input '{}' does not exist", input);
  FolderListing l;
  const fs::path out(output);
  const auto add = [&](const fs::path& file, const fs::path& rel_no_ext) {
    l.items.push_back({file, rel_no_ext.generic_string(), out / rel_no_ext});
  };
  if (!fs::is_directory(input, ec)) {
    add(fs::path(input), fs::path(input).stem());
    return l;
  }
  // Outputs written beside the inputs (--output = --input) are told apart by their names alone.
  const fs::path out_abs = resolved(output), in_abs = resolved(input);
  const bool separate = out_abs != in_abs;
  std::vector<fs::path> files;
  for (auto it = fs::recursive_directory_iterator(input, fs::directory_options::follow_directory_symlink);
       it != fs::recursive_directory_iterator(); ++it) {
    if (separate && it->is_directory() && is_below(resolved(it->path()), out_abs)) {
      it.disable_recursion_pending();  // the run's own outputs are never inputs
      ++l.excluded;
      continue;
    }
    if (it->is_regular_file()) files.push_back(it->path());
  }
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
  PIXOOD_CHECK(!l.items.empty() || !l.unsupported.empty(), "folder '{}' holds no .png / .jpg / .jpeg images", input);
  std::map<std::string, const FolderItem*> seen;
  for (const FolderItem& it : l.items) {
    const auto [prev, fresh] = seen.emplace(it.rel, &it);
    PIXOOD_CHECK(fresh, "'{}' and '{}' would write the same outputs ('{}'): rename one of them",
                 prev->second->input.string(), it.input.string(), it.stem.string() + suffixes.at(0));
  }
  return l;
}

FolderRunResult run_folder(const FolderListing& listing, const std::string& output, const FolderRunOptions& o,
                           const std::function<void(const FolderItem&)>& work) {
  PIXOOD_CHECK(!o.suffixes.empty(), "folder run: no outputs");
  const fs::path out(output);
  std::error_code ec;
  fs::create_directories(out, ec);
  PIXOOD_CHECK(fs::is_directory(out, ec), "--output '{}' is not a folder{}", output, ec ? ": " + ec.message() : "");
  FolderRunResult r;
  if (!listing.unsupported.empty()) {
    std::string names;
    for (size_t i = 0; i < listing.unsupported.size() && i < 5; ++i)
      names += (i ? ", " : "") + listing.unsupported[i].string();
    if (listing.unsupported.size() > 5) names += fmt::format(" and {} more", listing.unsupported.size() - 5);
    PIXOOD_CHECK(o.keep_going,
                 "{} image file(s) in a format pixood cannot decode (it reads PNG and JPEG): {}; convert them, or pass "
                 "--keep-going to skip them (they are listed at the end)",
                 listing.unsupported.size(), names);
    for (const fs::path& p : listing.unsupported)
      r.failed.push_back({p.string(), "not a PNG or JPEG file: pixood decodes PNG and JPEG only; convert it"});
  }
  const fs::path settings_file = out / kSettingsFile, done_file = out / kDoneFile;
  const nlohmann::json old = read_json_or_null(settings_file);
  std::set<std::string> done;
  size_t whole = 0;
  if (old == o.settings) {
    done = read_done(done_file, whole);
  } else {
    r.settings_changed = !old.is_null();
    fs::remove(done_file, ec);  // first: a crash before the new settings are written reuses nothing either
    write_text_atomic(settings_file, o.settings.dump(2) + "\n");
  }
  Journal journal(done_file);
  journal.truncate(whole);
  // Temporary files of a killed run (AtomicFile's NAME<suffix>.tmp.XXXXXX): never outputs, removed.
  for (auto it = fs::recursive_directory_iterator(out, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const size_t tmp = name.rfind(".tmp.");
    if (tmp == std::string::npos || name.size() != tmp + 11 || !it->is_regular_file(ec)) continue;
    const std::string target = name.substr(0, tmp);
    if (std::any_of(o.suffixes.begin(), o.suffixes.end(), [&](const std::string& x) { return ends_with(target, x); }))
      fs::remove(it->path(), ec);
  }
  ec.clear();
  const auto complete = [&](const FolderItem& it) {
    if (!done.count(it.rel)) return false;
    for (const std::string& s : o.suffixes)
      if (!fs::is_regular_file(it.stem.string() + s, ec)) return false;
    return true;
  };
  const auto total = static_cast<int64_t>(listing.items.size());
  int64_t k = 0;
  for (const FolderItem& it : listing.items) {
    ++k;
    if (complete(it)) {
      ++r.reused;
      if (o.progress) o.progress(k, total, it.rel);
      continue;
    }
    fs::create_directories(it.stem.parent_path(), ec);
    try {
      work(it);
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
    journal.add(it.rel);
    ++r.processed;
    if (o.progress) o.progress(k, total, it.rel);
  }
  return r;
}

}  // namespace pixood::run
