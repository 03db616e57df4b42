// The resume journal of folder runs: settings file, one JSON line per finished frame, stamps of inputs and outputs.
#include "detect/run_journal.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/check.h"
#include "io/atomic_file.h"
#include "io/json_file.h"
#include "io/regular_file.h"

namespace pixood::detect {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSettingsFile = ".pixood-run.json";
constexpr const char* kDoneFile = ".pixood-run.done";

// The records of the journal's whole, well-formed lines (a line cut short by a crash is not JSON); `whole`: the
// bytes up to the end of the last whole line, `lines`: how many whole lines.
std::map<std::string, nlohmann::json> read_records(const fs::path& path, size_t& whole, size_t& lines) {
  std::map<std::string, nlohmann::json> out;
  whole = lines = 0;
  std::string text;
  try {
    const std::vector<uint8_t> bytes = read_regular_file(path.string(), "run journal");
    text.assign(bytes.begin(), bytes.end());
  } catch (const Error&) {
    return out;  // missing (a first run) or unreadable: nothing is trusted
  }
  size_t pos = 0;
  for (size_t nl; (nl = text.find('\n', pos)) != std::string::npos; pos = nl + 1) {
    ++lines;
    nlohmann::json j;
    try {  // bounded nesting, as every JSON pixood reads: a tampered line is not trusted, never a crash
      j = parse_json(std::string_view(text).substr(pos, nl - pos), "run journal line");
    } catch (const Error&) {
      continue;
    }
    if (j.is_object() && j.contains("f") && j["f"].is_string() && j.contains("in") && j.contains("out") &&
        j["out"].is_object())
      out[j["f"].get<std::string>()] = j;
  }
  whole = pos;
  return out;
}

}  // namespace

nlohmann::json file_stamp_json(const fs::path& path) {
  const std::optional<FileStamp> s = file_stamp(path.string());
  if (!s) return nullptr;
  return nlohmann::json::array({s->bytes, s->mtime_ns, s->ctime_ns});
}

fs::path output_path(const fs::path& stem, const OutputSpec& spec) {
  if (!spec.hidden) return fs::path(stem.string() + spec.suffix);
  return stem.parent_path() / ("." + stem.filename().string() + spec.suffix);
}

RunJournal::RunJournal(const fs::path& output, const nlohmann::json& settings)
    : path_((output / kDoneFile).string()) {
  const fs::path settings_file = output / kSettingsFile;
  // pixood's own record files: anything but a regular file there (a FIFO would take the journal's lines and block
  // once its buffer is full) is refused rather than written into.
  for (const fs::path& p : {settings_file, fs::path(path_)}) {
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(p, ec);
    PIXOOD_CHECK(!fs::exists(st) || fs::is_regular_file(st),
                 "'{}' is not a regular file: pixood keeps its run record there; remove it", p.string());
  }
  const nlohmann::json old = read_json_or_null(settings_file);
  size_t whole = 0, lines = 0;
  std::error_code ec;
  if (old == settings) {
    frames_ = read_records(path_, whole, lines);
  } else {
    settings_changed_ = !old.is_null();
    fs::remove(path_, ec);  // first: a crash before the new settings are written reuses nothing either
    write_file_atomic(settings_file.string(), settings.dump(2) + "\n");
  }
  if (lines > 2 * frames_.size() + 64) {  // mostly superseded lines (many redraws): keep the latest of each frame
    std::string text;
    for (const auto& [rel, j] : frames_) text += j.dump() + "\n";
    write_file_atomic(path_, text);
    whole = text.size();
  }
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  PIXOOD_CHECK(fd_ >= 0, "cannot write '{}': {}", path_, std::strerror(errno));
  // Cuts a line left short by a crash, so that it never joins the next one.
  if (::ftruncate(fd_, static_cast<off_t>(whole)) != 0) {
    const int err = errno;
    ::close(fd_);
    fail("cannot write '{}': {}", path_, std::strerror(err));
  }
}

RunJournal::~RunJournal() { ::close(fd_); }

RunJournal::State RunJournal::state(const std::string& rel, const fs::path& input, const fs::path& stem,
                                    const std::vector<OutputSpec>& outputs, const std::string& key,
                                    bool* input_changed) const {
  if (input_changed) *input_changed = false;
  const auto found = frames_.find(rel);
  if (found == frames_.end()) return State::Todo;
  const nlohmann::json& rec = found->second;
  if (rec["in"] != file_stamp_json(input)) {
    if (input_changed) *input_changed = true;
    return State::Todo;
  }
  const bool same_key = rec.value("key", std::string()) == key;
  State s = State::Done;
  for (const OutputSpec& o : outputs) {
    const nlohmann::json now = file_stamp_json(output_path(stem, o));
    const bool holds = !now.is_null() && rec["out"].contains(o.suffix) && rec["out"][o.suffix] == now;
    if (!o.redrawable && !holds) return State::Todo;
    if (o.redrawable && (!holds || !same_key)) s = State::Redraw;
  }
  return s;
}

void RunJournal::record(const std::string& rel, const nlohmann::json& input_stamp, const fs::path& stem,
                        const std::vector<OutputSpec>& outputs, const std::string& key) {
  nlohmann::json j = {{"f", rel}, {"in", input_stamp}, {"out", nlohmann::json::object()}, {"key", key}};
  for (const OutputSpec& o : outputs) j["out"][o.suffix] = file_stamp_json(output_path(stem, o));
  append(j.dump() + "\n");
  frames_[rel] = std::move(j);
}

void RunJournal::append(const std::string& line) {
  // One write: appended whole or, after a crash, cut short and ignored.
  const ssize_t n = ::write(fd_, line.data(), line.size());
  PIXOOD_CHECK(n == static_cast<ssize_t>(line.size()), "cannot write '{}': {}", path_, std::strerror(errno));
}

}  // namespace pixood::detect
