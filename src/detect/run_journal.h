// What a folder run finished, keyed to what it was computed from: the run's settings, each frame's input file and
// each output file as they were when the frame was recorded. A rerun trusts a frame only when all of those still
// hold, so a replaced input, a replaced / truncated / deleted output or other settings never pass as done.
//
// Files: <output>/.pixood-run.json holds the settings every output depends on; <output>/.pixood-run.done is
// append-only, one JSON object per line and frame: {"f": rel, "in": stamp, "out": {suffix: stamp}, "key": k},
// stamps as io/regular_file.h file_stamp_json. A line cut short by a crash does not parse and is ignored; a later
// line of a frame replaces an earlier one. `key` is what the redrawable outputs also depend on (the overlay's
// threshold): another key redraws those outputs only.
#pragma once
#include <cstddef>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace pixood::detect {

// One output file of a frame.
struct OutputSpec {
  std::string suffix;        // the file is <stem><suffix> ...
  bool hidden = false;       // ... or <stem's folder>/.<stem's name><suffix>: for the run's own use, not a result
  bool redrawable = false;   // also depends on the redraw key; can be rewritten from the other outputs
};
std::filesystem::path output_path(const std::filesystem::path& stem, const OutputSpec& spec);
// A file's stamp as the journal stores it ([bytes, mtime_ns, ctime_ns]; null when not a regular file).
nlohmann::json file_stamp_json(const std::filesystem::path& path);

class RunJournal {
 public:
  // Opens the journal in `output` (created if missing). Other settings than the recorded ones: the journal is
  // emptied first (settings_changed() tells whether there were any).
  RunJournal(const std::filesystem::path& output, const nlohmann::json& settings);
  ~RunJournal();
  RunJournal(const RunJournal&) = delete;
  RunJournal& operator=(const RunJournal&) = delete;

  bool settings_changed() const { return settings_changed_; }

  enum class State {
    Todo,     // never finished, or its input or an output changed since: the whole work
    Redraw,   // its results hold, only the redrawable outputs are stale (another key, missing, changed)
    Done,     // every output as recorded
  };
  // `input_changed`, when given, tells whether a recorded frame is Todo because its input file changed.
  State state(const std::string& rel, const std::filesystem::path& input, const std::filesystem::path& stem,
              const std::vector<OutputSpec>& outputs, const std::string& key, bool* input_changed = nullptr) const;
  // Records a finished frame: `input_stamp` taken before the work started (so a change during the work counts),
  // the outputs as they are now.
  void record(const std::string& rel, const nlohmann::json& input_stamp, const std::filesystem::path& stem,
              const std::vector<OutputSpec>& outputs, const std::string& key);

 private:
  void append(const std::string& line);
  std::string path_;
  int fd_ = -1;
  bool settings_changed_ = false;
  std::map<std::string, nlohmann::json> frames_;  // rel → its latest record
};

}  // namespace pixood::detect
