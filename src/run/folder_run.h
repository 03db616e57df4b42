// Running per-image work over an image or a folder tree: listing the inputs, mirroring the input tree in the
// output folder, skipping frames an earlier run of the same settings finished, skipping and listing bad files.
//
// Contract:
// - Inputs: the image itself, or every file below the folder (recursive, symlinked folders followed, sorted by
//   path) whose extension is .png/.jpg/.jpeg (any case). Files of other image formats (.webp, .bmp, .tif, ...)
//   are listed as unsupported, never skipped silently. Nothing below the output folder is ever an input (an
//   output folder inside the input folder), nor are files named like outputs (NAME<suffix> for a suffix of
//   the run).
// - Outputs of an input at <input>/<rel>/<name>.<ext> are <output>/<rel>/<name><suffix>, one per suffix: the
//   output tree mirrors the input tree, so equal names in different folders never collide. Two inputs of one
//   folder with the same name (a.png, a.jpg) are an error before any work.
// - Resuming: <output>/.pixood-run.json holds the settings the outputs depend on; <output>/.pixood-run.done
//   lists (append-only, one line per frame) the frames whose outputs were all written. A rerun with the same
//   settings skips every listed frame whose outputs all exist; other settings start over (nothing is reused).
//   The work writes each output through AtomicFile, so no half-written file ever has its final name, and a run
//   killed at any point resumes to the outputs of an uninterrupted run.
// - keep_going: a frame whose work throws is listed in the result and the run goes on; otherwise the first
//   failure ends the run (the frames finished before it stay done).
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace pixood::run {

struct FolderItem {
  std::filesystem::path input;  // the image
  std::string rel;              // <rel>/<name>, '/'-separated, no extension: the frame's name in messages
  std::filesystem::path stem;   // <output>/<rel>/<name>: outputs are stem + suffix
};

struct FolderListing {
  std::vector<FolderItem> items;
  std::vector<std::filesystem::path> unsupported;  // image files in formats the decoders do not read
  size_t excluded = 0;                             // files below the output folder or named like outputs
};

// The inputs of `input` (a file or a folder) and their outputs under `output`. Errors: a missing input, a
// folder without any image (supported or not), two inputs with one output stem.
FolderListing list_inputs(const std::string& input, const std::string& output,
                          const std::vector<std::string>& suffixes);

struct FolderRunOptions {
  std::vector<std::string> suffixes;                    // the outputs of a frame, e.g. ".anomaly.npy"
  nlohmann::json settings = nlohmann::json::object();   // what the outputs depend on (the resume key)
  bool keep_going = false;
  std::function<void(int64_t done, int64_t total, const std::string& frame)> progress;
};

struct FailedFrame {
  std::string path;
  std::string message;
};

struct FolderRunResult {
  size_t processed = 0;  // frames done by this run
  size_t reused = 0;     // frames an earlier run with the same settings had finished
  bool settings_changed = false;  // an earlier run with other settings was found (nothing reused)
  std::vector<FailedFrame> failed;
};

// Runs `work` on every item not finished yet. The work writes item.stem + suffix for every suffix.
FolderRunResult run_folder(const FolderListing& listing, const std::string& output, const FolderRunOptions& options,
                           const std::function<void(const FolderItem&)>& work);

}  // namespace pixood::run
