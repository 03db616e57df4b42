// Running per-image work over an image or a folder tree: listing the inputs, mirroring the input tree in the
// output folder, skipping frames an earlier run of the same settings finished, skipping and listing bad files.
//
// Contract:
// - Inputs: the image itself, or every file below the folder (recursive, symlinked folders followed, sorted by
//   path) whose extension is .png/.jpg/.jpeg (any case). Files of other image formats (.webp, .bmp, .tif, ...)
//   are listed as unsupported, never skipped silently; so are image-named entries that are no regular file (a
//   FIFO, a device, a broken symlink), symlinks that lead back into their own folder (a loop, not followed) and
//   folders that cannot be listed. Nothing below the output folder is ever an input (an output folder inside
//   the input folder), nor are files named like outputs (NAME<suffix> for a suffix of the run).
// - Outputs of an input at <input>/<rel>/<name>.<ext> are <output>/<rel>/<name><suffix>, one per suffix: the
//   output tree mirrors the input tree, so equal names in different folders never collide. Two inputs of one
//   folder with the same name (a.png, a.jpg) are an error before any work, and so is an output that is an input.
// - Resuming (detect/run_journal.h): a frame is done when the settings, its input file and every output file are as
//   they were when it was recorded; otherwise it is redone, or only its redrawable outputs are redrawn when only
//   those are stale (e.g. another overlay threshold). Outputs are written through AtomicFile, so no half-written
//   file ever has its final name, and a run killed at any point resumes to the outputs of an uninterrupted run.
// - keep_going: a frame whose work throws is listed in the result and the run goes on; otherwise the first
//   failure ends the run (the frames finished before it stay done).
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "detect/run_journal.h"

namespace pixood::detect {

struct FailedFrame {
  std::string path;
  std::string message;
};

struct FolderItem {
  std::filesystem::path input;  // the image
  std::string rel;              // <rel>/<name>, '/'-separated, no extension: the frame's name in messages
  std::filesystem::path stem;   // <output>/<rel>/<name>: outputs are stem + suffix
};

struct FolderListing {
  std::vector<FolderItem> items;
  std::vector<std::filesystem::path> unsupported;  // image files in formats the decoders do not read
  std::vector<FailedFrame> unreadable;             // non-regular image entries, symlink loops, unlistable folders
  size_t excluded = 0;                             // files below the output folder or named like outputs
};

// The inputs of `input` (a file or a folder) and their outputs under `output`. Errors: a missing input, an input
// that is not a regular file or folder, a folder without any image (supported or not), two inputs with one
// output stem.
FolderListing list_inputs(const std::string& input, const std::string& output,
                          const std::vector<std::string>& suffixes);

struct FolderRunOptions {
  std::vector<OutputSpec> outputs;                      // the files a frame's work writes, e.g. ".anomaly.npy"
  nlohmann::json settings = nlohmann::json::object();   // what every output depends on (the resume key)
  std::string redraw_key;                               // what the redrawable outputs also depend on
  bool keep_going = false;
  std::function<void(int64_t done, int64_t total, const std::string& frame)> progress;
};

struct FolderRunResult {
  size_t processed = 0;  // frames computed by this run
  size_t redrawn = 0;    // frames whose redrawable outputs only were rewritten
  size_t reused = 0;     // frames an earlier run with the same settings had finished, inputs and outputs unchanged
  size_t changed = 0;    // of the processed: recorded as done, but their input file changed since
  bool settings_changed = false;  // an earlier run with other settings was found (nothing reused)
  std::vector<FailedFrame> failed;
};

// An Error naming the listing's unsupported and unreadable entries, if any (what run_folder refuses without
// keep_going), for callers that run the items themselves (the Ray runner).
void refuse_bad_files(const FolderListing& listing);

// Suffixes of the outputs (for list_inputs' exclusion of files named like outputs).
std::vector<std::string> output_suffixes(const std::vector<OutputSpec>& outputs);

// Runs `work` on every item not finished yet, `redraw` (when given) on those whose redrawable outputs only are
// stale. The work writes output_path(item.stem, spec) for every output; redraw the redrawable ones.
FolderRunResult run_folder(const FolderListing& listing, const std::string& output, const FolderRunOptions& options,
                           const std::function<void(const FolderItem&)>& work,
                           const std::function<void(const FolderItem&)>& redraw = {});

}  // namespace pixood::detect
