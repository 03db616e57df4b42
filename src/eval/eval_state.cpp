// Run state: per-frame pixel evaluation, in-order merging, chunked checkpoints and their bit-identical replay.
#include "eval/eval_state.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "core/check.h"
#include "core/half.h"
#include "io/atomic_file.h"
#include "io/regular_file.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

// Version 2: frames carry their stamps and score ranges (version 1 chunks are not replayed: their frames redo).
constexpr char kMagic[8] = {'P', 'X', 'E', 'V', 'S', 'T', 'A', '2'};
constexpr uint8_t kPixelChunk = 1, kSegmentChunk = 2;
constexpr size_t kBins = PixelAccumulator::kBins;
constexpr size_t kReplayPixels = size_t{1} << 22;

uint64_t fnv1a(const std::vector<uint8_t>& bytes, size_t n) {
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < n; ++i) h = (h ^ bytes[i]) * 1099511628211ull;
  return h;
}

class Writer {
 public:
  void u8(uint8_t v) { b_.push_back(v); }
  void u32(uint32_t v) { raw(&v, 4); }
  void u64(uint64_t v) { raw(&v, 8); }
  void f64(double v) { raw(&v, 8); }
  void varint(uint64_t v) {
    while (v >= 0x80) {
      b_.push_back(static_cast<uint8_t>(v | 0x80));
      v >>= 7;
    }
    b_.push_back(static_cast<uint8_t>(v));
  }
  void str(const std::string& s) {
    u32(static_cast<uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  void raw(const void* p, size_t n) {
    const auto* c = static_cast<const uint8_t*>(p);
    b_.insert(b_.end(), c, c + n);
  }
  std::vector<uint8_t>& bytes() { return b_; }

 private:
  std::vector<uint8_t> b_;
};

class Reader {
 public:
  Reader(const std::vector<uint8_t>& b, std::string file) : b_(b), file_(std::move(file)) {}
  uint8_t u8() { return *take(1); }
  uint32_t u32() { return get<uint32_t>(); }
  uint64_t u64() { return get<uint64_t>(); }
  double f64() { return get<double>(); }
  uint64_t varint() {
    uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const uint8_t c = u8();
      v |= static_cast<uint64_t>(c & 0x7f) << shift;
      if (!(c & 0x80)) return v;
    }
    fail("{}: bad varint", file_);
  }
  std::string str() {
    const uint32_t n = u32();
    const uint8_t* p = take(n);
    return std::string(reinterpret_cast<const char*>(p), n);
  }
  size_t pos() const { return pos_; }

 private:
  template <class T>
  T get() {
    T v;
    std::memcpy(&v, take(sizeof(T)), sizeof(T));
    return v;
  }
  const uint8_t* take(size_t n) {
    PIXOOD_CHECK(n <= b_.size() - pos_, "{}: truncated state file", file_);
    pos_ += n;
    return b_.data() + pos_ - n;
  }
  const std::vector<uint8_t>& b_;
  std::string file_;
  size_t pos_ = 0;
};

// (key, negatives, positives) for every non-empty key, flattened.
std::vector<uint64_t> sparse_hist(const PixelAccumulator& acc) {
  std::vector<uint64_t> out;
  for (size_t k = 0; k < kBins; ++k) {
    const uint64_t n = acc.count(false, static_cast<uint16_t>(k)), p = acc.count(true, static_cast<uint16_t>(k));
    if (n + p == 0) continue;
    out.insert(out.end(), {k, n, p});
  }
  return out;
}

void write_hist(Writer& w, const std::vector<uint64_t>& flat) {
  w.u32(static_cast<uint32_t>(flat.size() / 3));
  uint64_t prev = 0;
  for (size_t i = 0; i < flat.size(); i += 3) {
    w.varint(flat[i] - prev);
    w.varint(flat[i + 1]);
    w.varint(flat[i + 2]);
    prev = flat[i];
  }
}

std::vector<uint64_t> read_hist(Reader& r, const std::string& file) {
  const uint32_t n = r.u32();
  std::vector<uint64_t> flat;
  flat.reserve(static_cast<size_t>(n) * 3);
  uint64_t key = 0;
  for (uint32_t i = 0; i < n; ++i) {
    key += r.varint();
    PIXOOD_CHECK(key < kBins, "{}: histogram key out of range", file);
    flat.push_back(key);
    flat.push_back(r.varint());
    flat.push_back(r.varint());
  }
  return flat;
}

template <class T>
void write_vec(Writer& w, const std::vector<T>& v) {
  w.u32(static_cast<uint32_t>(v.size()));
  for (const T& x : v) w.raw(&x, sizeof(T));
}

template <class T>
std::vector<T> read_vec(Reader& r) {
  const uint32_t n = r.u32();
  std::vector<T> v(n);
  for (T& x : v) {
    if constexpr (sizeof(T) == 8 && std::is_floating_point_v<T>) x = r.f64();
    else x = static_cast<T>(r.u64());
  }
  return v;
}

void write_chunk(const fs::path& path, Writer& w) {
  const uint64_t sum = fnv1a(w.bytes(), w.bytes().size());
  w.u64(sum);
  AtomicFile f(path.string());
  f.write(w.bytes().data(), w.bytes().size());
  f.commit();
}

std::vector<uint8_t> read_chunk(const fs::path& path, uint8_t kind) {
  std::ifstream in(path, std::ios::binary);
  std::vector<uint8_t> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  PIXOOD_CHECK(b.size() >= sizeof(kMagic) + 2 + 8, "{}: truncated state file", path.string());
  PIXOOD_CHECK(std::memcmp(b.data(), kMagic, sizeof(kMagic)) == 0 && b[sizeof(kMagic)] == kind,
               "{}: not a pixood eval state chunk", path.string());
  uint64_t sum = 0;
  std::memcpy(&sum, b.data() + b.size() - 8, 8);
  PIXOOD_CHECK(sum == fnv1a(b, b.size() - 8), "{}: checksum mismatch", path.string());
  b.resize(b.size() - 8);
  return b;
}

std::vector<fs::path> chunk_files(const fs::path& dir, std::string_view prefix) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.rfind(prefix, 0) == 0 && e.path().extension() == ".bin") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Refills `acc` with the pixels a histogram describes (every key's value as float16, labels 0 / 1), `per_call`
// pixels per add_frame at most (all at once for a frame's SMIYC bins).
void replay(PixelAccumulator& acc, const std::vector<uint64_t>& flat, size_t per_call) {
  std::vector<float> scores;
  std::vector<uint8_t> labels;
  auto flush = [&] {
    acc.add_frame(scores, labels, "restored state");
    scores.clear();
    labels.clear();
  };
  for (size_t i = 0; i < flat.size(); i += 3) {
    const float v = f16_to_f32(f16_from_order_key(static_cast<uint16_t>(flat[i])));
    for (int cls = 0; cls < 2; ++cls) {
      for (uint64_t left = flat[i + 1 + static_cast<size_t>(cls)]; left > 0;) {
        const uint64_t take = std::min<uint64_t>(left, per_call - scores.size());
        scores.insert(scores.end(), take, v);
        labels.insert(labels.end(), take, static_cast<uint8_t>(cls));
        left -= take;
        if (scores.size() == per_call) flush();
      }
    }
  }
  if (!scores.empty() || per_call == SIZE_MAX) flush();
}

}  // namespace

std::string frame_stamp(std::initializer_list<std::string> paths) {
  std::string s;
  for (const std::string& p : paths) {
    if (!s.empty()) s += ';';
    if (p.empty()) {
      s += '-';
      continue;
    }
    const std::optional<FileStamp> st = file_stamp(p);
    s += st ? fmt::format("{}:{}:{}", st->bytes, st->mtime_ns, st->ctime_ns) : std::string("missing");
  }
  return s;
}

FramePixels evaluate_frame_pixels(std::span<const float> scores, const GroundTruth& gt, const std::string& frame,
                                  bool smiyc_bins) {
  PIXOOD_CHECK(scores.size() == gt.labels.size(), "{}: {} scores for {} labelled pixels", frame, scores.size(),
               gt.labels.size());
  FramePixels f;
  f.pixels = std::make_unique<PixelAccumulator>(smiyc_bins);
  f.pixels->add_frame(scores, gt.labels, frame);  // refuses NaN on valid pixels
  const PixelMetrics m = f.pixels->metrics(Compat::Exact);
  f.row.frame = frame;
  f.row.counts = count_pixels(gt.labels);
  f.row.ap = m.ap;
  f.row.fpr95 = m.fpr95;
  f.row.auroc = m.auroc;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (size_t i = 0; i < scores.size(); ++i)
    if (gt.labels[i] < 2) lo = std::min(lo, scores[i]), hi = std::max(hi, scores[i]);
  f.row.lo = lo <= hi ? lo : std::nan("");
  f.row.hi = lo <= hi ? hi : std::nan("");
  return f;
}

RunState::RunState(std::vector<std::string> protocols, bool smiyc_bins)
    : protocols_(std::move(protocols)), smiyc_(smiyc_bins) {
  reset();
}

void RunState::reset() {
  const size_t n = protocols_.size();
  frame_ids_.clear();
  stamps_.clear();
  pixels_.clear();
  for (size_t k = 0; k < n; ++k) pixels_.push_back(std::make_unique<PixelAccumulator>(smiyc_));
  rows_.assign(n, {});
  chunks_written_ = 0;
  pending_from_ = 0;
  pending_counts_.assign(n, smiyc_ ? std::vector<uint64_t>{} : std::vector<uint64_t>(2 * kBins, 0));
  pending_frames_.assign(n, {});
}

void RunState::add_frame(const std::string& frame_id, const std::string& stamp, std::vector<FramePixels> per_protocol) {
  PIXOOD_CHECK(per_protocol.size() == protocols_.size(), "{}: results for {} protocols, expected {}", frame_id,
               per_protocol.size(), protocols_.size());
  for (size_t k = 0; k < protocols_.size(); ++k) {
    const PixelAccumulator& f = *per_protocol[k].pixels;
    PIXOOD_CHECK(f.smiyc_bins() == smiyc_, "{}: frame accumulator with other SMIYC settings", frame_id);
    pixels_[k]->merge(f);
    if (smiyc_) {
      pending_frames_[k].push_back(sparse_hist(f));
    } else {
      std::vector<uint64_t>& c = pending_counts_[k];
      for (size_t key = 0; key < kBins; ++key) {
        c[key] += f.count(false, static_cast<uint16_t>(key));
        c[kBins + key] += f.count(true, static_cast<uint16_t>(key));
      }
    }
    rows_[k].push_back(std::move(per_protocol[k].row));
  }
  frame_ids_.push_back(frame_id);
  stamps_.push_back(stamp);
}

void RunState::start_segments(std::vector<SegmentConfig> per_protocol) {
  PIXOOD_CHECK(per_protocol.size() == protocols_.size(), "segment configs for {} protocols, expected {}",
               per_protocol.size(), protocols_.size());
  segment_configs_ = per_protocol;
  segments_.clear();
  for (const SegmentConfig& c : per_protocol) segments_.emplace_back(c);
  segment_ids_.clear();
  pending_segments_.clear();
  segment_chunks_written_ = 0;
}

void RunState::add_segments(const std::string& frame_id, std::vector<FrameSegments> per_protocol) {
  PIXOOD_CHECK(per_protocol.size() == segments_.size(), "{}: segments for {} protocols, expected {}", frame_id,
               per_protocol.size(), segments_.size());
  for (size_t k = 0; k < segments_.size(); ++k) segments_[k].add(per_protocol[k]);
  segment_ids_.push_back(frame_id);
  pending_segments_.push_back(std::move(per_protocol));
}

void RunState::checkpoint(const std::string& dir) {
  fs::create_directories(dir);
  const size_t nproto = protocols_.size();
  if (pending_from_ < frame_ids_.size()) {
    Writer w;
    w.raw(kMagic, sizeof(kMagic));
    w.u8(kPixelChunk);
    w.u8(smiyc_ ? 1 : 0);
    w.u32(static_cast<uint32_t>(nproto));
    w.u32(static_cast<uint32_t>(frame_ids_.size() - pending_from_));
    for (size_t i = pending_from_; i < frame_ids_.size(); ++i) {
      w.str(frame_ids_[i]);
      w.str(stamps_[i]);
      for (size_t k = 0; k < nproto; ++k) {
        const FrameRow& r = rows_[k][i];
        w.u64(r.counts.negatives);
        w.u64(r.counts.positives);
        w.u64(r.counts.void_pixels);
        w.f64(r.ap);
        w.f64(r.fpr95);
        w.f64(r.auroc);
        w.f64(r.lo);
        w.f64(r.hi);
        if (smiyc_) write_hist(w, pending_frames_[k][i - pending_from_]);
      }
    }
    if (!smiyc_) {
      for (size_t k = 0; k < nproto; ++k) {
        std::vector<uint64_t> flat;
        for (size_t key = 0; key < kBins; ++key)
          if (pending_counts_[k][key] + pending_counts_[k][kBins + key] > 0)
            flat.insert(flat.end(), {key, pending_counts_[k][key], pending_counts_[k][kBins + key]});
        write_hist(w, flat);
      }
    }
    write_chunk(fs::path(dir) / fmt::format("pixels_{:06d}.bin", ++chunks_written_), w);
    pending_from_ = frame_ids_.size();
    for (auto& c : pending_counts_) std::fill(c.begin(), c.end(), 0);
    for (auto& f : pending_frames_) f.clear();
  }
  if (!pending_segments_.empty()) {
    Writer w;
    w.raw(kMagic, sizeof(kMagic));
    w.u8(kSegmentChunk);
    w.u8(0);
    w.u32(static_cast<uint32_t>(nproto));
    w.u32(static_cast<uint32_t>(pending_segments_.size()));
    const size_t first = segment_ids_.size() - pending_segments_.size();
    for (size_t i = 0; i < pending_segments_.size(); ++i) {
      w.str(segment_ids_[first + i]);
      for (const FrameSegments& s : pending_segments_[i]) {
        write_vec(w, s.siou_gt);
        write_vec(w, s.size_gt);
        write_vec(w, s.siou_pred);
        write_vec(w, s.precision_pred);
        write_vec(w, s.size_pred);
      }
    }
    write_chunk(fs::path(dir) / fmt::format("segments_{:06d}.bin", ++segment_chunks_written_), w);
    pending_segments_.clear();
  }
}

void RunState::replay_pooled(size_t protocol, const std::vector<uint64_t>& counts) {
  std::vector<uint64_t> flat;
  for (size_t key = 0; key < kBins; ++key)
    if (counts[key] + counts[kBins + key] > 0) flat.insert(flat.end(), {key, counts[key], counts[kBins + key]});
  replay(*pixels_[protocol], flat, kReplayPixels);
}

bool RunState::restore(const std::string& dir, std::span<const std::string> expected_ids,
                       std::span<const std::string> expected_stamps, std::string* why) {
  reset();
  const size_t nproto = protocols_.size();
  std::vector<std::vector<uint64_t>> pooled(nproto, std::vector<uint64_t>(smiyc_ ? 0 : 2 * kBins, 0));
  const std::vector<fs::path> chunks = chunk_files(dir, "pixels_");
  try {
    for (size_t c = 0; c < chunks.size(); ++c) {
      const std::string file = chunks[c].string();
      const std::vector<uint8_t> bytes = read_chunk(chunks[c], kPixelChunk);
      Reader r(bytes, file);
      for (size_t i = 0; i < sizeof(kMagic) + 1; ++i) r.u8();
      PIXOOD_CHECK(r.u8() == (smiyc_ ? 1 : 0), "{}: written with other SMIYC settings", file);
      PIXOOD_CHECK(r.u32() == nproto, "{}: written for other protocols", file);
      // The whole chunk is read before any of it is kept: a frame changed since ends the replay before it.
      const uint32_t frames = r.u32();
      std::vector<std::string> ids, stamps;
      std::vector<std::vector<FrameRow>> rows(nproto);
      std::vector<std::vector<std::vector<uint64_t>>> hists(nproto);
      std::string changed;
      for (uint32_t i = 0; i < frames; ++i) {
        const std::string id = r.str(), stamp = r.str();
        const size_t at = frame_ids_.size() + ids.size();
        PIXOOD_CHECK(at < expected_ids.size() && expected_ids[at] == id,
                     "{}: frame '{}' is not frame #{} of the dataset", file, id, at);
        if (changed.empty() && at < expected_stamps.size() && expected_stamps[at] != stamp)
          changed = fmt::format("frame '{}' (#{}): its files changed since it was evaluated", id, at);
        ids.push_back(id);
        stamps.push_back(stamp);
        for (size_t k = 0; k < nproto; ++k) {
          FrameRow row;
          row.frame = id;
          row.counts.negatives = r.u64();
          row.counts.positives = r.u64();
          row.counts.void_pixels = r.u64();
          row.ap = r.f64();
          row.fpr95 = r.f64();
          row.auroc = r.f64();
          row.lo = r.f64();
          row.hi = r.f64();
          rows[k].push_back(std::move(row));
          if (smiyc_) hists[k].push_back(read_hist(r, file));
        }
      }
      std::vector<std::vector<uint64_t>> chunk_pooled(nproto);
      if (!smiyc_)
        for (size_t k = 0; k < nproto; ++k) chunk_pooled[k] = read_hist(r, file);
      PIXOOD_CHECK(r.pos() == bytes.size(), "{}: trailing bytes", file);
      if (!changed.empty()) {
        // This chunk and the later ones are redone; the segment pass depends on the whole pixel pass.
        for (size_t d = c; d < chunks.size(); ++d) fs::remove(chunks[d]);
        for (const fs::path& p : chunk_files(dir, "segments_")) fs::remove(p);
        if (why) *why = fmt::format("{}; redoing from frame #{}", changed, frame_ids_.size());
        break;
      }
      for (size_t i = 0; i < ids.size(); ++i) {
        frame_ids_.push_back(ids[i]);
        stamps_.push_back(stamps[i]);
      }
      for (size_t k = 0; k < nproto; ++k) {
        for (size_t i = 0; i < ids.size(); ++i) {
          rows_[k].push_back(std::move(rows[k][i]));
          if (smiyc_) replay(*pixels_[k], hists[k][i], SIZE_MAX);
        }
        const std::vector<uint64_t>& flat = chunk_pooled[k];
        for (size_t i = 0; i < flat.size(); i += 3) {
          pooled[k][flat[i]] += flat[i + 1];
          pooled[k][kBins + flat[i]] += flat[i + 2];
        }
      }
      ++chunks_written_;
    }
    if (!smiyc_)
      for (size_t k = 0; k < nproto; ++k) replay_pooled(k, pooled[k]);
  } catch (const Error& e) {
    if (why) *why = e.what();
    reset();
    return false;
  }
  pending_from_ = frame_ids_.size();
  return true;
}

bool RunState::restore_segments(const std::string& dir, std::span<const std::string> expected_ids,
                                std::string* why) {
  PIXOOD_CHECK(!segments_.empty(), "restore_segments before start_segments");
  const std::vector<SegmentConfig> configs = segment_configs_;
  const size_t nproto = protocols_.size();
  try {
    for (const fs::path& path : chunk_files(dir, "segments_")) {
      const std::string file = path.string();
      const std::vector<uint8_t> bytes = read_chunk(path, kSegmentChunk);
      Reader r(bytes, file);
      for (size_t i = 0; i < sizeof(kMagic) + 2; ++i) r.u8();
      PIXOOD_CHECK(r.u32() == nproto, "{}: written for other protocols", file);
      const uint32_t frames = r.u32();
      for (uint32_t i = 0; i < frames; ++i) {
        const std::string id = r.str();
        const size_t at = segment_ids_.size();
        PIXOOD_CHECK(at < expected_ids.size() && expected_ids[at] == id,
                     "{}: frame '{}' is not frame #{} of the dataset", file, id, at);
        for (size_t k = 0; k < nproto; ++k) {
          FrameSegments s;
          s.siou_gt = read_vec<double>(r);
          s.size_gt = read_vec<int64_t>(r);
          s.siou_pred = read_vec<double>(r);
          s.precision_pred = read_vec<double>(r);
          s.size_pred = read_vec<int64_t>(r);
          segments_[k].add(s);
        }
        segment_ids_.push_back(id);
      }
      PIXOOD_CHECK(r.pos() == bytes.size(), "{}: trailing bytes", file);
      ++segment_chunks_written_;
    }
  } catch (const Error& e) {
    if (why) *why = e.what();
    start_segments(configs);
    return false;
  }
  return true;
}

}  // namespace pixood::eval
