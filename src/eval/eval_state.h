// One evaluated run's state: pooled pixel accumulators and per-frame rows per protocol, segment sums, checkpoints.
// Each frame's row carries what it was computed from (the stamps of its files), so a resumed run never reuses a
// frame whose labels, map or image were replaced since.
#pragma once
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "eval/datasets.h"
#include "eval/pixel_metrics.h"
#include "eval/segment_metrics.h"

namespace pixood::eval {

// One frame under one protocol. Metrics are the exact ones over this frame's pixels alone; NaN when undefined.
struct FrameRow {
  std::string frame;  // EvalFrame::id
  PixelCounts counts;
  double ap = 0, fpr95 = 0, auroc = 0;
  double lo = 0, hi = 0;  // the least and greatest score of the valid pixels (NaN without any)
};

// One frame's contribution to one protocol, computed off the main thread, merged in frame order.
struct FramePixels {
  FrameRow row;
  std::unique_ptr<PixelAccumulator> pixels;  // this frame alone (with SMIYC bins when the run keeps them)
};
// The identity of the files a frame's numbers come from ("" for a path not given), for RunState: sizes and
// modification / status-change times (io/regular_file.h FileStamp). A missing file has its own stamp.
std::string frame_stamp(std::initializer_list<std::string> paths);
// Errors name the frame (a NaN score, a size mismatch).
FramePixels evaluate_frame_pixels(std::span<const float> scores, const GroundTruth& gt, const std::string& frame,
                                  bool smiyc_bins);

// The state of one run (one score source) over every protocol. Frames are added in dataset order; checkpoint()
// writes the frames added since the previous checkpoint as one new chunk file, so that an interrupted run loses at
// most those. restore() rebuilds a bit-identical state from the chunks (the accumulators are refilled from the
// stored histograms: per frame when SMIYC bins are kept, pooled per chunk otherwise).
class RunState {
 public:
  RunState(std::vector<std::string> protocols, bool smiyc_bins);

  const std::vector<std::string>& protocols() const { return protocols_; }
  bool smiyc_bins() const { return smiyc_; }
  size_t frames_done() const { return frame_ids_.size(); }
  const std::vector<std::string>& frame_ids() const { return frame_ids_; }

  // per_protocol[k] belongs to protocols()[k]; `stamp` is what the frame was computed from (frame_stamp()).
  void add_frame(const std::string& frame_id, const std::string& stamp, std::vector<FramePixels> per_protocol);
  const PixelAccumulator& pixels(size_t protocol) const { return *pixels_[protocol]; }
  const std::vector<FrameRow>& rows(size_t protocol) const { return rows_[protocol]; }

  // Segment pass (after the pixel pass): one accumulator per protocol, frames again in dataset order.
  void start_segments(std::vector<SegmentConfig> per_protocol);
  bool segments_started() const { return !segments_.empty(); }
  size_t segment_frames_done() const { return segment_ids_.size(); }
  void add_segments(const std::string& frame_id, std::vector<FrameSegments> per_protocol);
  const SegmentAccumulator& segments(size_t protocol) const { return segments_.at(protocol); }

  // Writes the pending frames (pixel and segment passes) as chunk files in `dir`; nothing when none is pending.
  void checkpoint(const std::string& dir);
  // Replays every chunk in `dir` whose frames continue `expected_ids` (the dataset's frame ids, in order) with the
  // same `expected_stamps` (what each frame was computed from: its files' sizes and times, frame_stamp()). Returns
  // false, leaving the state empty, when a chunk is unreadable or lists other frames; `why` says which. A frame
  // whose stamp differs (a replaced label, map or image) ends the replay before its chunk: that chunk and the
  // later ones (and every segment chunk) are deleted, `why` names the frame, and true is returned.
  bool restore(const std::string& dir, std::span<const std::string> expected_ids,
               std::span<const std::string> expected_stamps, std::string* why = nullptr);
  // Segment chunks need start_segments() first, with the same configs as when they were written.
  bool restore_segments(const std::string& dir, std::span<const std::string> expected_ids,
                        std::string* why = nullptr);

 private:
  void reset();
  void replay_pooled(size_t protocol, const std::vector<uint64_t>& counts);

  std::vector<std::string> protocols_;
  bool smiyc_ = false;
  std::vector<std::string> frame_ids_, stamps_;
  std::vector<std::unique_ptr<PixelAccumulator>> pixels_;
  std::vector<std::vector<FrameRow>> rows_;
  int chunks_written_ = 0;
  size_t pending_from_ = 0;  // frames [pending_from_, frames_done()) are not in a chunk yet
  std::vector<std::vector<uint64_t>> pending_counts_;  // without SMIYC bins: pooled [2 * 65536] per protocol
  std::vector<std::vector<std::vector<uint64_t>>> pending_frames_;  // with them: sparse histogram per frame

  std::vector<SegmentConfig> segment_configs_;
  std::vector<SegmentAccumulator> segments_;
  std::vector<std::string> segment_ids_;
  std::vector<std::vector<FrameSegments>> pending_segments_;  // [frame][protocol]
  int segment_chunks_written_ = 0;
};

}  // namespace pixood::eval
