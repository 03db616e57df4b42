// The MCAP reader: the summary and its index when they can be trusted, a linear scan otherwise; a plan of
// (log time, place) entries sorted once, then chunks decompressed on demand through a small cache.
#include "robotlog/mcap_reader.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <list>
#include <optional>

#include "core/check.h"
#include "core/limits.h"
#include "core/warn.h"
#include "io/mapped_file.h"
#include "robotlog/chunk_codec.h"

namespace pixood::robotlog {

namespace {

constexpr uint32_t kLoose = UINT32_MAX;  // an entry outside any chunk
constexpr size_t kFooterRecord = kRecordPrefix + 20;
constexpr size_t kCacheChunks = 4;

struct Chunk {
  uint64_t offset = 0;  // of the Chunk record in the file
  ChunkRecord record;
  std::map<uint16_t, uint64_t> index_offsets;  // Message Index records (file offsets); empty = none
  bool bad = false, verified = false;
};

struct Entry {
  uint64_t log_time = 0;
  uint64_t file_pos = 0;  // the chunk's offset (or the loose message's): ties in log time keep file order
  uint64_t offset = 0;    // in the chunk's records (loose: in the file)
  uint32_t chunk = kLoose;
  uint16_t channel = 0;
  int64_t index = 0;
};

struct ChunkData {
  std::span<const std::byte> bytes;
  std::shared_ptr<const void> keep;
};

uint64_t load_u64(std::span<const std::byte> b, size_t at) {
  uint64_t v = 0;
  for (size_t i = 0; i < 8; ++i) v |= static_cast<uint64_t>(b[at + i]) << (8 * i);
  return v;
}

}  // namespace

struct McapReader::Impl {
  std::string path;
  McapReadOptions options;
  std::shared_ptr<const void> file;  // keeps `bytes` alive
  std::span<const std::byte> bytes;
  std::string profile;
  bool indexed = false;
  std::map<uint16_t, SchemaRecord> schemas;
  std::map<uint16_t, McapChannel> channels;
  std::vector<Chunk> chunks;
  std::vector<Entry> all;  // linear scan: every message found
  std::optional<McapDamage> fatal;  // where a linear scan had to stop
  std::vector<McapDamage> damage;
  uint64_t start_time = 0, end_time = 0;
  bool any_message = false;
  std::vector<Entry> plan;
  size_t next_entry = 0;
  std::list<std::pair<uint32_t, ChunkData>> cache;  // most recent first

  // "drive.mcap: Chunk record at offset 1234" (op 0: a record not read yet).
  std::string at(uint8_t op, uint64_t offset) const {
    return fmt::format("{}: {}record at offset {}", path, op == 0 ? "" : op_name(op) + " ", offset);
  }
  std::string in_chunk(uint8_t op, uint64_t offset, uint64_t chunk) const {
    return fmt::format("{}: {}record at offset {} of the chunk at offset {}", path, op == 0 ? "" : op_name(op) + " ",
                       offset, chunk);
  }

  // The record framed at `pos` of `data` (the file or a chunk's records): opcode, content. Throws naming `where`.
  static std::pair<uint8_t, std::span<const std::byte>> frame(std::span<const std::byte> data, uint64_t pos,
                                                              const std::function<std::string(uint8_t)>& where,
                                                              const char* container) {
    if (pos > data.size())
      fail("{}: lies past the end of the {} ({} bytes)", where(0), container, data.size());
    if (data.size() - pos < kRecordPrefix)
      fail("{}: only {} byte(s) remain in the {}, less than a record's opcode and length (9 bytes): the {} is "
           "truncated", where(0), data.size() - pos, container, container);
    const auto op = static_cast<uint8_t>(data[pos]);
    const uint64_t len = load_u64(data, pos + 1);
    const uint64_t left = data.size() - pos - kRecordPrefix;
    if (len > left)
      fail("{}: declares {} content bytes, but only {} remain in the {} (truncated, or a corrupt length)", where(op),
           len, left, container);
    return {op, data.subspan(pos + kRecordPrefix, len)};
  }

  void add_schema(ByteReader& r) {
    SchemaRecord s = parse_schema(r);
    if (s.id != 0) schemas.try_emplace(s.id, std::move(s));
  }
  void add_channel(ByteReader& r) {
    ChannelRecord c = parse_channel(r);
    if (channels.count(c.id)) return;
    McapChannel& ch = channels[c.id];
    ch.id = c.id, ch.schema_id = c.schema_id, ch.topic = std::move(c.topic);
    ch.message_encoding = std::move(c.message_encoding), ch.metadata = std::move(c.metadata);
  }
  void note_time(uint64_t t) {
    start_time = any_message ? std::min(start_time, t) : t;
    end_time = any_message ? std::max(end_time, t) : t;
    any_message = true;
  }

  void open() {
    PIXOOD_CHECK(bytes.size() >= kMcapMagic.size() &&
                     std::memcmp(bytes.data(), kMcapMagic.data(), kMcapMagic.size()) == 0,
                 "{}: not an MCAP file (it does not start with the MCAP magic bytes 89 4D 43 41 50 30 0D 0A)", path);
    read_header();
    if (!read_summary()) {  // what a summary that was not trusted left is forgotten
      schemas.clear(), channels.clear(), chunks.clear();
      start_time = end_time = 0, any_message = false;
      scan();
    }
    for (auto& [id, ch] : channels) {
      const auto it = schemas.find(ch.schema_id);
      ch.schema = it == schemas.end() ? nullptr : &it->second;
    }
  }

  void read_header() {
    const uint64_t pos = kMcapMagic.size();
    const auto [op, content] = frame(bytes, pos, [&](uint8_t o) { return at(o, pos); }, "file");
    PIXOOD_CHECK(op == static_cast<uint8_t>(Op::Header),
                 "{}: the first record is a {} record; an MCAP file starts with a Header", path, op_name(op));
    ByteReader r(content, [&, op = op] { return at(op, pos); });
    profile = r.string("profile");
  }

  // The summary and its chunk index; false where the file must be scanned instead.
  bool read_summary() {
    const size_t n = bytes.size();
    if (n < kMcapMagic.size() * 2 + kFooterRecord) return false;
    if (std::memcmp(bytes.data() + n - kMcapMagic.size(), kMcapMagic.data(), kMcapMagic.size()) != 0) return false;
    const uint64_t footer_at = n - kMcapMagic.size() - kFooterRecord;
    if (static_cast<uint8_t>(bytes[footer_at]) != static_cast<uint8_t>(Op::Footer) ||
        load_u64(bytes, footer_at + 1) != 20)
      return false;
    ByteReader fr(bytes.subspan(footer_at + kRecordPrefix, 20), [&] { return at(2, footer_at); });
    const FooterRecord footer = parse_footer(fr);
    if (footer.summary_start == 0) return false;  // no summary: only a scan finds the messages
    if (footer.summary_start < kMcapMagic.size() || footer.summary_start > footer_at) {
      warn(fmt::format("{}: the footer's summary offset {} lies outside the file; reading the file from the start",
                       path, footer.summary_start));
      return false;
    }
    if (footer.summary_crc != 0) {
      const uint32_t crc = crc32_of(bytes.subspan(footer.summary_start, footer_at + kRecordPrefix + 16 -
                                                                            footer.summary_start));
      if (crc != footer.summary_crc) {
        warn(fmt::format("{}: the summary's CRC does not match (0x{:08x}, the footer says 0x{:08x}); reading the "
                         "file from the start", path, crc, footer.summary_crc));
        return false;
      }
    }
    std::optional<StatisticsRecord> stats;
    try {
      const auto summary = bytes.subspan(0, footer_at);
      for (uint64_t pos = footer.summary_start; pos < footer_at;) {
        const auto [op, content] = frame(summary, pos, [&](uint8_t o) { return at(o, pos); }, "summary");
        ByteReader r(content, [&, op = op] { return at(op, pos); });
        switch (static_cast<Op>(op)) {
          case Op::Schema: add_schema(r); break;
          case Op::Channel: add_channel(r); break;
          case Op::Statistics: stats = parse_statistics(r); break;
          case Op::ChunkIndex: add_chunk(parse_chunk_index(r), pos); break;
          default: break;
        }
        pos += kRecordPrefix + content.size();
      }
    } catch (const Error& e) {
      warn(fmt::format("{}; reading the file from the start", e.what()));
      return false;
    }
    if (chunks.empty()) return false;  // an unchunked file: its messages are found by a scan
    std::sort(chunks.begin(), chunks.end(), [](const Chunk& a, const Chunk& b) { return a.offset < b.offset; });
    for (const Chunk& c : chunks) {
      if (c.record.message_start_time == 0 && c.record.message_end_time == 0) continue;
      note_time(c.record.message_start_time);
      note_time(c.record.message_end_time);
    }
    if (stats && stats->message_count > 0) {
      start_time = stats->message_start_time, end_time = stats->message_end_time, any_message = true;
    }
    indexed = true;
    return count_indexed(stats);
  }

  void add_chunk(const ChunkIndexRecord& ci, uint64_t index_pos) {
    const uint64_t n = bytes.size();
    if (ci.chunk_start_offset >= n || ci.chunk_length > n - ci.chunk_start_offset)
      fail("{}: points to a chunk of {} bytes at offset {}, past the end of the file ({} bytes)",
           at(static_cast<uint8_t>(Op::ChunkIndex), index_pos), ci.chunk_length, ci.chunk_start_offset, n);
    const auto [op, content] = frame(bytes.subspan(0, ci.chunk_start_offset + ci.chunk_length),
                                     ci.chunk_start_offset, [&](uint8_t o) { return at(o, ci.chunk_start_offset); },
                                     "chunk the index points to");
    if (op != static_cast<uint8_t>(Op::Chunk))
      fail("{}: points to offset {}, which holds a {} record, not a chunk",
           at(static_cast<uint8_t>(Op::ChunkIndex), index_pos), ci.chunk_start_offset, op_name(op));
    Chunk c;
    c.offset = ci.chunk_start_offset;
    ByteReader r(content, [&] { return at(static_cast<uint8_t>(Op::Chunk), c.offset); });
    c.record = parse_chunk(r);
    c.index_offsets = ci.message_index_offsets;
    chunks.push_back(std::move(c));
  }

  // A channel's Message Index entries (log time, offset in the chunk's records).
  std::vector<std::pair<uint64_t, uint64_t>> message_index(const Chunk& c, uint16_t channel, uint64_t pos) const {
    const auto [op, content] = frame(bytes, pos, [&](uint8_t o) { return at(o, pos); }, "file");
    if (op != static_cast<uint8_t>(Op::MessageIndex))
      fail("{}: the chunk index of the chunk at offset {} points to offset {} for channel {}, which holds a {} "
           "record, not a Message Index", path, c.offset, pos, channel, op_name(op));
    ByteReader r(content, [&, op = op] { return at(op, pos); });
    const uint16_t id = r.u16("channel_id");
    PIXOOD_CHECK(id == channel, "{}: is for channel {}; the chunk index says channel {}", at(op, pos), id, channel);
    ByteReader list(r.bytes32("records"), [&, op = op] { return at(op, pos); });
    std::vector<std::pair<uint64_t, uint64_t>> out;
    while (list.remaining() > 0) {
      const uint64_t t = list.u64("log_time");
      out.emplace_back(t, list.u64("offset"));
    }
    return out;
  }

  // Message counts per channel from the index; false (scan instead) when they disagree with the statistics.
  bool count_indexed(const std::optional<StatisticsRecord>& stats) {
    std::map<uint16_t, uint64_t> counted;
    bool complete = true;
    try {
      for (const Chunk& c : chunks) {
        if (c.index_offsets.empty()) complete = false;
        for (const auto& [channel, pos] : c.index_offsets) counted[channel] += message_index(c, channel, pos).size();
      }
    } catch (const Error& e) {
      warn(fmt::format("{}; reading the file from the start", e.what()));
      return false;
    }
    const bool have_stats = stats && !stats->channel_message_counts.empty();
    for (auto& [id, ch] : channels) {
      const uint64_t from_index = counted.count(id) ? counted[id] : 0;
      const uint64_t from_stats = have_stats && stats->channel_message_counts.count(id)
                                      ? stats->channel_message_counts.at(id) : 0;
      if (complete && have_stats && from_index != from_stats) {
        warn(fmt::format("{}: the index holds {} message(s) of {} but the statistics count {}; reading the file "
                         "from the start", path, from_index, ch.topic, from_stats));
        indexed = false;
        return false;
      }
      ch.messages = complete || !have_stats ? from_index : from_stats;
    }
    return true;
  }

  // Damage found by the scan: a bad chunk is skipped with keep_going; anything else ends the scan.
  bool scan_damage(uint64_t offset, const std::string& message, bool chunk) {
    if (chunk && options.keep_going) {
      damage.push_back({offset, message});
      return true;
    }
    fatal = McapDamage{offset, message};
    return false;
  }

  void scan() {
    indexed = false;
    uint64_t pos = kMcapMagic.size();
    bool ended = false;
    while (!ended) {
      if (pos == bytes.size()) {
        scan_damage(pos, fmt::format("{}: the file ends at offset {} without a Data End and Footer record: it is "
                                     "truncated (or still being recorded)", path, pos), false);
        return;
      }
      std::pair<uint8_t, std::span<const std::byte>> rec;
      try {
        rec = frame(bytes, pos, [&](uint8_t o) { return at(o, pos); }, "file");
      } catch (const Error& e) {
        scan_damage(pos, e.what(), false);
        return;
      }
      const auto [op, content] = rec;
      try {
        ByteReader r(content, [&, op = op] { return at(op, pos); });
        switch (static_cast<Op>(op)) {
          case Op::Schema: add_schema(r); break;
          case Op::Channel: add_channel(r); break;
          case Op::Message: add_message(parse_message(r), kLoose, pos, pos); break;
          case Op::Chunk: {
            Chunk c;
            c.offset = pos;
            c.record = parse_chunk(r);
            chunks.push_back(std::move(c));
            try {
              scan_chunk(static_cast<uint32_t>(chunks.size() - 1));
            } catch (const Error& e) {
              chunks.back().bad = true;
              if (!scan_damage(pos, e.what(), true)) return;
            }
            break;
          }
          case Op::DataEnd: {
            const uint32_t crc = r.u32("data_section_crc");
            if (crc != 0 && crc32_of(bytes.subspan(0, pos)) != crc)
              fail("{}: CRC mismatch of the data section (0x{:08x}; the Data End record says 0x{:08x})", path,
                   crc32_of(bytes.subspan(0, pos)), crc);
            ended = true;
            break;
          }
          case Op::Footer: ended = true; break;
          default: break;  // indexes, attachments, metadata, records of later versions
        }
      } catch (const Error& e) {
        scan_damage(pos, e.what(), false);
        return;
      }
      pos += kRecordPrefix + content.size();
    }
  }

  void add_message(const MessageRecord& m, uint32_t chunk, uint64_t file_pos, uint64_t offset) {
    all.push_back({m.log_time, file_pos, offset, chunk, m.channel_id, 0});
    note_time(m.log_time);
    const auto it = channels.find(m.channel_id);
    if (it != channels.end()) ++it->second.messages;
  }

  // Every record of a chunk (its schemas and channels, and its messages when `collect`).
  template <class F>
  void each_record(uint32_t index, std::span<const std::byte> data, F&& on_message) {
    const uint64_t chunk_at = chunks[index].offset;
    for (uint64_t pos = 0; pos < data.size();) {
      const auto [op, content] = frame(data, pos, [&](uint8_t o) { return in_chunk(o, pos, chunk_at); }, "chunk");
      ByteReader r(content, [&, op = op] { return in_chunk(op, pos, chunk_at); });
      switch (static_cast<Op>(op)) {
        case Op::Schema: add_schema(r); break;
        case Op::Channel: add_channel(r); break;
        case Op::Message: on_message(parse_message(r), pos); break;
        default: break;
      }
      pos += kRecordPrefix + content.size();
    }
  }

  void scan_chunk(uint32_t index) {
    const ChunkData d = load(index);
    std::vector<Entry> found;  // kept only if the whole chunk parses
    each_record(index, d.bytes, [&](const MessageRecord& m, uint64_t pos) {
      found.push_back({m.log_time, chunks[index].offset, pos, index, m.channel_id, 0});
    });
    for (const Entry& e : found) {
      all.push_back(e);
      note_time(e.log_time);
      const auto it = channels.find(e.channel);
      if (it != channels.end()) ++it->second.messages;
    }
  }

  // A chunk's records, decompressed and CRC-checked once, through the cache.
  ChunkData load(uint32_t index) {
    for (auto it = cache.begin(); it != cache.end(); ++it)
      if (it->first == index) {
        cache.splice(cache.begin(), cache, it);
        return cache.front().second;
      }
    Chunk& c = chunks[index];
    const std::string where = at(static_cast<uint8_t>(Op::Chunk), c.offset);
    if (!within_limit(Limit::TensorBytes, c.record.uncompressed_size))
      fail("{}: declares {} uncompressed bytes; {}", where, c.record.uncompressed_size, limit_note(Limit::TensorBytes));
    if (!known_compression(c.record.compression))
      fail("{}: compression '{}' is not one MCAP defines (none, zstd, lz4)", where, c.record.compression);
    ChunkData d;
    if (c.record.compression.empty()) {
      PIXOOD_CHECK(c.record.records.size() == c.record.uncompressed_size,
                   "{}: holds {} uncompressed bytes but declares {}", where, c.record.records.size(),
                   c.record.uncompressed_size);
      d = {c.record.records, file};
    } else {
      auto out = std::make_shared<std::vector<std::byte>>(
          decompress_chunk(c.record.compression, c.record.records, c.record.uncompressed_size, where));
      d = {*out, out};
    }
    if (!c.verified && c.record.uncompressed_crc != 0) {
      const uint32_t crc = crc32_of(d.bytes);
      if (crc != c.record.uncompressed_crc)
        fail("{}: CRC mismatch of its {} records (0x{:08x}; the chunk says 0x{:08x})", where,
             c.record.compression.empty() ? "uncompressed" : c.record.compression + "-decompressed", crc,
             c.record.uncompressed_crc);
    }
    c.verified = true;
    cache.emplace_front(index, d);
    if (cache.size() > kCacheChunks) cache.pop_back();
    return d;
  }

  void select(const McapSelection& s) {
    plan.clear();
    next_entry = 0;
    if (indexed) {
      for (uint32_t i = 0; i < chunks.size(); ++i) plan_chunk(i, s);
    } else {
      for (const Entry& e : all)
        if (s.channels.count(e.channel) && e.log_time >= s.start && e.log_time <= s.end) plan.push_back(e);
    }
    std::stable_sort(plan.begin(), plan.end(), [](const Entry& a, const Entry& b) {
      if (a.log_time != b.log_time) return a.log_time < b.log_time;
      if (a.file_pos != b.file_pos) return a.file_pos < b.file_pos;
      return a.offset < b.offset;
    });
    std::map<uint16_t, int64_t> seen;
    std::vector<Entry> kept;
    for (Entry& e : plan) {
      const int64_t k = seen[e.channel]++;
      if (k % s.every != 0) continue;
      e.index = k / s.every;
      kept.push_back(e);
    }
    plan = std::move(kept);
  }

  void plan_chunk(uint32_t i, const McapSelection& s) {
    const Chunk& c = chunks[i];
    if (c.record.message_end_time < s.start || c.record.message_start_time > s.end) return;
    try {
      if (!c.index_offsets.empty()) {
        for (const auto& [channel, pos] : c.index_offsets) {
          if (!s.channels.count(channel)) continue;
          for (const auto& [t, offset] : message_index(c, channel, pos))
            if (t >= s.start && t <= s.end) plan.push_back({t, c.offset, offset, i, channel, 0});
        }
        return;
      }
      // No message index: the chunk itself says what it holds.
      const ChunkData d = load(i);
      each_record(i, d.bytes, [&](const MessageRecord& m, uint64_t pos) {
        if (s.channels.count(m.channel_id) && m.log_time >= s.start && m.log_time <= s.end)
          plan.push_back({m.log_time, c.offset, pos, i, m.channel_id, 0});
      });
    } catch (const Error& e) {
      if (!options.keep_going) throw;
      chunks[i].bad = true;
      damage.push_back({c.offset, e.what()});
    }
  }

  bool next(McapMessage& out) {
    while (next_entry < plan.size()) {
      const Entry& e = plan[next_entry++];
      if (e.chunk != kLoose && chunks[e.chunk].bad) continue;
      try {
        read_entry(e, out);
        return true;
      } catch (const Error& err) {
        if (e.chunk == kLoose || !options.keep_going) throw;
        chunks[e.chunk].bad = true;
        damage.push_back({chunks[e.chunk].offset, err.what()});
      }
    }
    if (fatal) throw Error(fatal->message);
    return false;
  }

  void read_entry(const Entry& e, McapMessage& out) {
    ChunkData d{bytes, file};
    std::function<std::string(uint8_t)> where = [&](uint8_t o) { return at(o, e.offset); };
    if (e.chunk != kLoose) {
      d = load(e.chunk);
      where = [&](uint8_t o) { return in_chunk(o, e.offset, chunks[e.chunk].offset); };
      if (e.offset >= d.bytes.size())
        fail("{}: the message index of the chunk at offset {} points to offset {}, past its {} bytes of records", path,
             chunks[e.chunk].offset, e.offset, d.bytes.size());
    }
    const auto [op, content] = frame(d.bytes, e.offset, where, e.chunk == kLoose ? "file" : "chunk");
    if (op != static_cast<uint8_t>(Op::Message))
      fail("{}: the message index points here, but this is not a Message record", where(op));
    ByteReader r(content, [&, op = op] { return where(op); });
    const MessageRecord m = parse_message(r);
    if (m.channel_id != e.channel || m.log_time != e.log_time)
      fail("{}: holds channel {} at log time {}; the message index says channel {} at {}", where(op), m.channel_id,
           m.log_time, e.channel, e.log_time);
    out.channel_id = m.channel_id, out.sequence = m.sequence, out.log_time = m.log_time;
    out.publish_time = m.publish_time, out.data = m.data, out.keep = d.keep, out.index = e.index;
  }
};

McapReader::McapReader(const std::string& path, const McapReadOptions& options) : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->options = options;
  const std::shared_ptr<const MappedFile> file = MappedFile::open(path);
  impl_->bytes = file->bytes();
  impl_->file = file;
  impl_->open();
}

McapReader::McapReader(std::span<const std::byte> bytes, std::shared_ptr<const void> keep_alive,
                       const std::string& name, const McapReadOptions& options)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = name;
  impl_->options = options;
  impl_->bytes = bytes;
  impl_->file = std::move(keep_alive);
  impl_->open();
}
McapReader::~McapReader() = default;

const std::string& McapReader::path() const { return impl_->path; }
const std::string& McapReader::profile() const { return impl_->profile; }
bool McapReader::indexed() const { return impl_->indexed; }
const std::map<uint16_t, McapChannel>& McapReader::channels() const { return impl_->channels; }
const std::map<uint16_t, SchemaRecord>& McapReader::schemas() const { return impl_->schemas; }
uint64_t McapReader::message_start_time() const { return impl_->start_time; }
uint64_t McapReader::message_end_time() const { return impl_->end_time; }
void McapReader::select(const McapSelection& s) {
  PIXOOD_CHECK(s.every >= 1, "MCAP selection: every {} is not a positive number", s.every);
  impl_->select(s);
}
size_t McapReader::selected() const { return impl_->plan.size(); }
bool McapReader::next(McapMessage& out) { return impl_->next(out); }
const std::vector<McapDamage>& McapReader::damage() const { return impl_->damage; }

}  // namespace pixood::robotlog
