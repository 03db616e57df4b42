// A distributed evaluation's shards joined into one run state (python -m pixood.ray eval).
#pragma once
#include <string>
#include <vector>

namespace pixood::eval {

// Joins the states of the shards (run_eval with EvalOptions::shard_begin / shard_end; `shard_outs` in frame order)
// into `out`/state/, so that run_eval with `out` finishes the run (segment pass, overlays, report) as a resumed
// one: per run, the shards' pixel chunks renumbered in order, their cached maps and their settings (which must
// agree). Frames no shard covers are left to that run_eval. Each run's merged folder is built beside it and
// renamed into place, so an interrupted merge leaves the old one; the shards' folders are left as they are.
// Returns the pixel chunk files merged.
size_t merge_shards(const std::string& out, const std::vector<std::string>& shard_outs);

}  // namespace pixood::eval
