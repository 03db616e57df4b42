#include "robotlog/mcap_writer.h"

#include <algorithm>
#include <vector>

#include "core/check.h"
#include "io/atomic_file.h"
#include "pixood/version.h"
#include "robotlog/chunk_codec.h"
#include "robotlog/mcap_records.h"

namespace pixood::robotlog {

struct McapWriter::Impl {
  std::string path;
  McapWriterOptions options;
  AtomicFile file;
  uint64_t offset = 0;  // bytes written so far
  uint32_t data_crc = 0;
  bool finished = false;
  std::vector<SchemaRecord> schemas;
  std::vector<ChannelRecord> channels;
  std::map<uint16_t, uint64_t> counts;
  std::vector<ChunkIndexRecord> chunk_indexes;
  uint64_t message_count = 0, start_time = 0, end_time = 0;
  // The chunk being filled.
  ByteWriter chunk;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_index;  // channel → (log time, offset)
  uint64_t chunk_start = 0, chunk_end = 0;
  bool chunk_has_messages = false;

  Impl(const std::string& p, const McapWriterOptions& o) : path(p), options(o), file(p) {
    PIXOOD_CHECK(known_compression(o.compression), "MCAP writer: compression '{}' (none, zstd or lz4)",
                 o.compression);
  }

  void emit(std::span<const std::byte> b) {
    file.write(b);
    data_crc = crc32_of(b, data_crc);
    offset += b.size();
  }

  void flush_chunk() {
    if (chunk.size() == 0) return;
    const std::vector<std::byte> packed = compress_chunk(options.compression, chunk.bytes(), options.level);
    ByteWriter w;
    const size_t at = w.begin_record(Op::Chunk);
    w.u64(chunk_has_messages ? chunk_start : 0);
    w.u64(chunk_has_messages ? chunk_end : 0);
    w.u64(chunk.size());
    w.u32(crc32_of(chunk.bytes()));
    w.string(options.compression);
    w.u64(packed.size());
    w.raw(packed);
    w.end_record(at);
    ChunkIndexRecord ci;
    ci.message_start_time = chunk_has_messages ? chunk_start : 0;
    ci.message_end_time = chunk_has_messages ? chunk_end : 0;
    ci.chunk_start_offset = offset;
    ci.chunk_length = w.size();
    ci.compression = options.compression;
    ci.compressed_size = packed.size();
    ci.uncompressed_size = chunk.size();
    const uint64_t index_start = offset + w.size();
    for (const auto& [channel, entries] : chunk_index) {
      ci.message_index_offsets[channel] = offset + w.size();
      const size_t m = w.begin_record(Op::MessageIndex);
      w.u16(channel);
      w.u32(static_cast<uint32_t>(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        w.u64(t);
        w.u64(off);
      }
      w.end_record(m);
    }
    ci.message_index_length = offset + w.size() - index_start;
    emit(w.bytes());
    chunk_indexes.push_back(std::move(ci));
    chunk = ByteWriter();
    chunk_index.clear();
    chunk_has_messages = false;
  }

  void finish() {
    flush_chunk();
    ByteWriter end;
    const size_t e = end.begin_record(Op::DataEnd);
    end.u32(data_crc);
    end.end_record(e);
    emit(end.bytes());
    // The summary: one group per record kind, then their Summary Offset records, then the footer.
    const uint64_t summary_start = offset;
    ByteWriter s;
    std::vector<std::pair<Op, std::pair<uint64_t, uint64_t>>> groups;
    auto group = [&](Op op, const auto& write_all) {
      const uint64_t begin = s.size();
      write_all();
      if (s.size() > begin) groups.push_back({op, {summary_start + begin, s.size() - begin}});
    };
    group(Op::Schema, [&] { for (const SchemaRecord& r : schemas) write_schema(s, r); });
    group(Op::Channel, [&] { for (const ChannelRecord& r : channels) write_channel(s, r); });
    group(Op::Statistics, [&] {
      StatisticsRecord st;
      st.message_count = message_count;
      st.schema_count = static_cast<uint16_t>(schemas.size());
      st.channel_count = static_cast<uint32_t>(channels.size());
      st.chunk_count = static_cast<uint32_t>(chunk_indexes.size());
      st.message_start_time = message_count > 0 ? start_time : 0;
      st.message_end_time = message_count > 0 ? end_time : 0;
      st.channel_message_counts = counts;
      write_statistics(s, st);
    });
    group(Op::ChunkIndex, [&] { for (const ChunkIndexRecord& c : chunk_indexes) write_chunk_index(s, c); });
    const uint64_t offsets_start = summary_start + s.size();
    for (const auto& [op, range] : groups) {
      const size_t at = s.begin_record(Op::SummaryOffset);
      s.u8(static_cast<uint8_t>(op));
      s.u64(range.first);
      s.u64(range.second);
      s.end_record(at);
    }
    ByteWriter f;
    f.u8(static_cast<uint8_t>(Op::Footer));
    f.u64(20);
    f.u64(summary_start);
    f.u64(offsets_start);
    const uint32_t crc = crc32_of(f.bytes(), crc32_of(s.bytes()));
    f.u32(crc);
    f.raw(std::as_bytes(std::span(kMcapMagic)));
    emit(s.bytes());
    emit(f.bytes());
    file.commit();
    finished = true;
  }
};

McapWriter::McapWriter(const std::string& path, const McapWriterOptions& options)
    : impl_(std::make_unique<Impl>(path, options)) {
  ByteWriter w;
  w.raw(std::as_bytes(std::span(kMcapMagic)));
  const size_t at = w.begin_record(Op::Header);
  w.string(options.profile);
  w.string(std::string("pixood ") + pixood::version());
  w.end_record(at);
  impl_->emit(w.bytes());
}

McapWriter::~McapWriter() = default;

uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                std::span<const std::byte> data) {
  for (const SchemaRecord& s : impl_->schemas)
    if (s.name == name && s.encoding == encoding && std::equal(s.data.begin(), s.data.end(), data.begin(), data.end()))
      return s.id;
  PIXOOD_CHECK(impl_->schemas.size() < UINT16_MAX, "{}: more than {} schemas", impl_->path, UINT16_MAX - 1);
  SchemaRecord s{static_cast<uint16_t>(impl_->schemas.size() + 1), name, encoding, {data.begin(), data.end()}};
  write_schema(impl_->chunk, s);
  impl_->schemas.push_back(std::move(s));
  return impl_->schemas.back().id;
}

uint16_t McapWriter::add_channel(const std::string& topic, uint16_t schema_id, const std::string& message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  for (const ChannelRecord& c : impl_->channels)
    if (c.topic == topic && c.schema_id == schema_id && c.message_encoding == message_encoding) return c.id;
  PIXOOD_CHECK(impl_->channels.size() < UINT16_MAX, "{}: more than {} channels", impl_->path, UINT16_MAX - 1);
  PIXOOD_CHECK(schema_id == 0 || schema_id <= impl_->schemas.size(), "{}: channel {}: no schema {}", impl_->path,
               topic, schema_id);
  ChannelRecord c{static_cast<uint16_t>(impl_->channels.size() + 1), schema_id, topic, message_encoding, metadata};
  write_channel(impl_->chunk, c);
  impl_->channels.push_back(std::move(c));
  impl_->counts[impl_->channels.back().id] = 0;
  return impl_->channels.back().id;
}

void McapWriter::write(uint16_t channel, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
                       std::span<const std::byte> data) {
  Impl& m = *impl_;
  PIXOOD_CHECK(!m.finished, "{}: written after finish()", m.path);
  PIXOOD_CHECK(channel >= 1 && channel <= m.channels.size(), "{}: no channel {}", m.path, channel);
  m.chunk_index[channel].emplace_back(log_time, m.chunk.size());
  write_message(m.chunk, {channel, sequence, log_time, publish_time, data});
  m.chunk_start = m.chunk_has_messages ? std::min(m.chunk_start, log_time) : log_time;
  m.chunk_end = m.chunk_has_messages ? std::max(m.chunk_end, log_time) : log_time;
  m.chunk_has_messages = true;
  m.start_time = m.message_count > 0 ? std::min(m.start_time, log_time) : log_time;
  m.end_time = m.message_count > 0 ? std::max(m.end_time, log_time) : log_time;
  ++m.message_count;
  ++m.counts[channel];
  if (m.chunk.size() >= m.options.chunk_bytes) m.flush_chunk();
}

void McapWriter::finish() {
  PIXOOD_CHECK(!impl_->finished, "{}: finished twice", impl_->path);
  impl_->finish();
}

uint64_t McapWriter::messages() const { return impl_->message_count; }
const std::string& McapWriter::path() const { return impl_->path; }

}  // namespace pixood::robotlog
