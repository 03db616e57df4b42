#include "robotlog/mcap_records.h"

#include <fmt/format.h>
#include <zlib.h>

#include <cstring>

#include "core/check.h"

namespace pixood::robotlog {

std::string op_name(uint8_t op) {
  static constexpr std::array<const char*, 16> kNames = {
      "", "Header", "Footer", "Schema", "Channel", "Message", "Chunk", "Message Index", "Chunk Index", "Attachment",
      "Attachment Index", "Statistics", "Metadata", "Metadata Index", "Summary Offset", "Data End"};
  if (op >= 1 && op < kNames.size()) return kNames[op];
  return fmt::format("unknown record 0x{:02x}", op);
}

namespace {

template <class T>
T load_le(const std::byte* p) {
  T v = 0;
  for (size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(static_cast<T>(p[i]) << (8 * i));
  return v;
}

}  // namespace

void ByteReader::fail(const std::string& what) const { ::pixood::fail("{}: {}", where_(), what); }

void ByteReader::need(size_t n, const char* field) const {
  if (n > remaining())
    fail(fmt::format("field '{}' needs {} byte(s) at byte {} of the record, but only {} remain", field, n, pos_,
                     remaining()));
}

uint8_t ByteReader::u8(const char* field) {
  need(1, field);
  return static_cast<uint8_t>(data_[pos_++]);
}
uint16_t ByteReader::u16(const char* field) {
  need(2, field);
  pos_ += 2;
  return load_le<uint16_t>(data_.data() + pos_ - 2);
}
uint32_t ByteReader::u32(const char* field) {
  need(4, field);
  pos_ += 4;
  return load_le<uint32_t>(data_.data() + pos_ - 4);
}
uint64_t ByteReader::u64(const char* field) {
  need(8, field);
  pos_ += 8;
  return load_le<uint64_t>(data_.data() + pos_ - 8);
}

std::span<const std::byte> ByteReader::take(size_t n, const char* field) {
  need(n, field);
  pos_ += n;
  return data_.subspan(pos_ - n, n);
}

std::span<const std::byte> ByteReader::bytes32(const char* field) {
  const uint32_t n = u32(field);
  if (n > remaining())
    fail(fmt::format("field '{}' declares {} byte(s) at byte {} of the record, but only {} remain", field, n, pos_,
                     remaining()));
  return take(n, field);
}

std::span<const std::byte> ByteReader::bytes64(const char* field) {
  const uint64_t n = u64(field);
  if (n > remaining())
    fail(fmt::format("field '{}' declares {} byte(s) at byte {} of the record, but only {} remain", field, n, pos_,
                     remaining()));
  return take(static_cast<size_t>(n), field);
}

std::string ByteReader::string(const char* field) {
  const std::span<const std::byte> b = bytes32(field);
  return {reinterpret_cast<const char*>(b.data()), b.size()};
}

std::map<std::string, std::string> ByteReader::string_map(const char* field) {
  ByteReader m(bytes32(field), where_);
  std::map<std::string, std::string> out;
  while (m.remaining() > 0) {
    std::string k = m.string(field);
    out[k] = m.string(field);
  }
  return out;
}

std::map<uint16_t, uint64_t> ByteReader::id_map(const char* field) {
  ByteReader m(bytes32(field), where_);
  std::map<uint16_t, uint64_t> out;
  while (m.remaining() > 0) {
    const uint16_t k = m.u16(field);
    out[k] = m.u64(field);
  }
  return out;
}

namespace {

template <class T>
void store_le(std::vector<std::byte>& out, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) out.push_back(static_cast<std::byte>((v >> (8 * i)) & 0xff));
}

}  // namespace

void ByteWriter::raw(std::span<const std::byte> b) {
  const size_t at = bytes_.size();
  bytes_.resize(at + b.size());
  if (!b.empty()) std::memcpy(bytes_.data() + at, b.data(), b.size());
}

void ByteWriter::u16(uint16_t v) { store_le(bytes_, v); }
void ByteWriter::u32(uint32_t v) { store_le(bytes_, v); }
void ByteWriter::u64(uint64_t v) { store_le(bytes_, v); }

void ByteWriter::string(const std::string& s) {
  bytes32({reinterpret_cast<const std::byte*>(s.data()), s.size()});
}

void ByteWriter::bytes32(std::span<const std::byte> b) {
  PIXOOD_CHECK(b.size() <= UINT32_MAX, "MCAP writer: a field of {} bytes exceeds the u32 length prefix", b.size());
  u32(static_cast<uint32_t>(b.size()));
  raw(b);
}

void ByteWriter::string_map(const std::map<std::string, std::string>& m) {
  ByteWriter inner;
  for (const auto& [k, v] : m) {
    inner.string(k);
    inner.string(v);
  }
  bytes32(inner.bytes());
}

void ByteWriter::id_map(const std::map<uint16_t, uint64_t>& m) {
  ByteWriter inner;
  for (const auto& [k, v] : m) {
    inner.u16(k);
    inner.u64(v);
  }
  bytes32(inner.bytes());
}

size_t ByteWriter::begin_record(Op op) {
  const size_t start = bytes_.size();
  u8(static_cast<uint8_t>(op));
  u64(0);
  return start;
}

void ByteWriter::end_record(size_t start) {
  const uint64_t len = bytes_.size() - start - kRecordPrefix;
  for (size_t i = 0; i < 8; ++i) bytes_[start + 1 + i] = static_cast<std::byte>((len >> (8 * i)) & 0xff);
}

SchemaRecord parse_schema(ByteReader& r) {
  SchemaRecord s;
  s.id = r.u16("id");
  s.name = r.string("name");
  s.encoding = r.string("encoding");
  const std::span<const std::byte> d = r.bytes32("data");
  s.data.assign(d.begin(), d.end());
  return s;
}

ChannelRecord parse_channel(ByteReader& r) {
  ChannelRecord c;
  c.id = r.u16("id");
  c.schema_id = r.u16("schema_id");
  c.topic = r.string("topic");
  c.message_encoding = r.string("message_encoding");
  c.metadata = r.string_map("metadata");
  return c;
}

MessageRecord parse_message(ByteReader& r) {
  MessageRecord m;
  m.channel_id = r.u16("channel_id");
  m.sequence = r.u32("sequence");
  m.log_time = r.u64("log_time");
  m.publish_time = r.u64("publish_time");
  m.data = r.rest();
  return m;
}

ChunkRecord parse_chunk(ByteReader& r) {
  ChunkRecord c;
  c.message_start_time = r.u64("message_start_time");
  c.message_end_time = r.u64("message_end_time");
  c.uncompressed_size = r.u64("uncompressed_size");
  c.uncompressed_crc = r.u32("uncompressed_crc");
  c.compression = r.string("compression");
  c.records = r.bytes64("records");
  return c;
}

ChunkIndexRecord parse_chunk_index(ByteReader& r) {
  ChunkIndexRecord c;
  c.message_start_time = r.u64("message_start_time");
  c.message_end_time = r.u64("message_end_time");
  c.chunk_start_offset = r.u64("chunk_start_offset");
  c.chunk_length = r.u64("chunk_length");
  c.message_index_offsets = r.id_map("message_index_offsets");
  c.message_index_length = r.u64("message_index_length");
  c.compression = r.string("compression");
  c.compressed_size = r.u64("compressed_size");
  c.uncompressed_size = r.u64("uncompressed_size");
  return c;
}

StatisticsRecord parse_statistics(ByteReader& r) {
  StatisticsRecord s;
  s.message_count = r.u64("message_count");
  s.schema_count = r.u16("schema_count");
  s.channel_count = r.u32("channel_count");
  s.attachment_count = r.u32("attachment_count");
  s.metadata_count = r.u32("metadata_count");
  s.chunk_count = r.u32("chunk_count");
  s.message_start_time = r.u64("message_start_time");
  s.message_end_time = r.u64("message_end_time");
  s.channel_message_counts = r.id_map("channel_message_counts");
  return s;
}

FooterRecord parse_footer(ByteReader& r) {
  FooterRecord f;
  f.summary_start = r.u64("summary_start");
  f.summary_offset_start = r.u64("summary_offset_start");
  f.summary_crc = r.u32("summary_crc");
  return f;
}

void write_schema(ByteWriter& w, const SchemaRecord& s) {
  const size_t at = w.begin_record(Op::Schema);
  w.u16(s.id);
  w.string(s.name);
  w.string(s.encoding);
  w.bytes32(s.data);
  w.end_record(at);
}

void write_channel(ByteWriter& w, const ChannelRecord& c) {
  const size_t at = w.begin_record(Op::Channel);
  w.u16(c.id);
  w.u16(c.schema_id);
  w.string(c.topic);
  w.string(c.message_encoding);
  w.string_map(c.metadata);
  w.end_record(at);
}

void write_message(ByteWriter& w, const MessageRecord& m) {
  const size_t at = w.begin_record(Op::Message);
  w.u16(m.channel_id);
  w.u32(m.sequence);
  w.u64(m.log_time);
  w.u64(m.publish_time);
  w.raw(m.data);
  w.end_record(at);
}

void write_chunk_index(ByteWriter& w, const ChunkIndexRecord& c) {
  const size_t at = w.begin_record(Op::ChunkIndex);
  w.u64(c.message_start_time);
  w.u64(c.message_end_time);
  w.u64(c.chunk_start_offset);
  w.u64(c.chunk_length);
  w.id_map(c.message_index_offsets);
  w.u64(c.message_index_length);
  w.string(c.compression);
  w.u64(c.compressed_size);
  w.u64(c.uncompressed_size);
  w.end_record(at);
}

void write_statistics(ByteWriter& w, const StatisticsRecord& s) {
  const size_t at = w.begin_record(Op::Statistics);
  w.u64(s.message_count);
  w.u16(s.schema_count);
  w.u32(s.channel_count);
  w.u32(s.attachment_count);
  w.u32(s.metadata_count);
  w.u32(s.chunk_count);
  w.u64(s.message_start_time);
  w.u64(s.message_end_time);
  w.id_map(s.channel_message_counts);
  w.end_record(at);
}

uint32_t crc32_of(std::span<const std::byte> bytes, uint32_t crc) {
  // zlib takes uInt lengths: feed large spans in pieces.
  const auto* p = reinterpret_cast<const Bytef*>(bytes.data());
  size_t left = bytes.size();
  uLong c = crc;
  while (left > 0) {
    const auto n = static_cast<uInt>(std::min<size_t>(left, size_t{1} << 30));
    c = ::crc32(c, p, n);
    p += n;
    left -= n;
  }
  return static_cast<uint32_t>(c);
}

}  // namespace pixood::robotlog
