// MCAP records (docs/robot-logs.md, "The MCAP format"): opcodes, the little-endian field readers and writers,
// and the records pixood reads and writes. A record is <opcode u8><content length u64><content>; integers are
// little-endian, strings and byte fields carry a u32 (records of chunks: u64) length prefix, maps and arrays a
// u32 byte length. Every read is bounded by its record: a field that would run past it is an Error naming the
// file, the record and its offset (ByteReader's `where`).
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <vector>

namespace pixood::robotlog {

inline constexpr std::array<uint8_t, 8> kMcapMagic = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr size_t kRecordPrefix = 9;  // opcode + u64 content length

enum class Op : uint8_t {
  Header = 0x01,
  Footer = 0x02,
  Schema = 0x03,
  Channel = 0x04,
  Message = 0x05,
  Chunk = 0x06,
  MessageIndex = 0x07,
  ChunkIndex = 0x08,
  Attachment = 0x09,
  AttachmentIndex = 0x0A,
  Statistics = 0x0B,
  Metadata = 0x0C,
  MetadataIndex = 0x0D,
  SummaryOffset = 0x0E,
  DataEnd = 0x0F,
};
// "Chunk", "Message Index", ... or "unknown record 0x42".
std::string op_name(uint8_t op);

// Reads the fields of one record. `where` describes the record for errors ("drive.mcap: Chunk record at offset
// 1234"); it is called only when something is wrong.
class ByteReader {
 public:
  ByteReader(std::span<const std::byte> data, std::function<std::string()> where)
      : data_(data), where_(std::move(where)) {}
  uint8_t u8(const char* field);
  uint16_t u16(const char* field);
  uint32_t u32(const char* field);
  uint64_t u64(const char* field);
  std::string string(const char* field);
  std::span<const std::byte> bytes32(const char* field);  // u32 length + bytes
  std::span<const std::byte> bytes64(const char* field);  // u64 length + bytes
  std::span<const std::byte> take(size_t n, const char* field);
  std::span<const std::byte> rest() { return take(remaining(), "data"); }
  std::map<std::string, std::string> string_map(const char* field);
  std::map<uint16_t, uint64_t> id_map(const char* field);  // Map<uint16, uint64>
  size_t remaining() const { return data_.size() - pos_; }
  size_t pos() const { return pos_; }
  [[noreturn]] void fail(const std::string& what) const;

 private:
  void need(size_t n, const char* field) const;
  std::span<const std::byte> data_;
  size_t pos_ = 0;
  std::function<std::string()> where_;
};

// Appends little-endian fields; record() frames what was written since begin().
class ByteWriter {
 public:
  void u8(uint8_t v) { bytes_.push_back(std::byte{v}); }
  void u16(uint16_t v);
  void u32(uint32_t v);
  void u64(uint64_t v);
  void string(const std::string& s);
  void bytes32(std::span<const std::byte> b);
  void raw(std::span<const std::byte> b);
  void string_map(const std::map<std::string, std::string>& m);
  void id_map(const std::map<uint16_t, uint64_t>& m);
  // Starts a record: the opcode and a length patched by end_record().
  size_t begin_record(Op op);
  void end_record(size_t start);
  std::vector<std::byte>& bytes() { return bytes_; }
  size_t size() const { return bytes_.size(); }

 private:
  std::vector<std::byte> bytes_;
};

struct SchemaRecord {
  uint16_t id = 0;
  std::string name, encoding;
  std::vector<std::byte> data;
};

struct ChannelRecord {
  uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct MessageRecord {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time = 0, publish_time = 0;
  std::span<const std::byte> data;
};

struct ChunkRecord {
  uint64_t message_start_time = 0, message_end_time = 0, uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;
  std::string compression;
  std::span<const std::byte> records;  // compressed
};

struct ChunkIndexRecord {
  uint64_t message_start_time = 0, message_end_time = 0, chunk_start_offset = 0, chunk_length = 0;
  std::map<uint16_t, uint64_t> message_index_offsets;
  uint64_t message_index_length = 0;
  std::string compression;
  uint64_t compressed_size = 0, uncompressed_size = 0;
};

struct StatisticsRecord {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0, attachment_count = 0, metadata_count = 0, chunk_count = 0;
  uint64_t message_start_time = 0, message_end_time = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};

struct FooterRecord {
  uint64_t summary_start = 0, summary_offset_start = 0;
  uint32_t summary_crc = 0;
};

SchemaRecord parse_schema(ByteReader& r);
ChannelRecord parse_channel(ByteReader& r);
MessageRecord parse_message(ByteReader& r);
ChunkRecord parse_chunk(ByteReader& r);
ChunkIndexRecord parse_chunk_index(ByteReader& r);
StatisticsRecord parse_statistics(ByteReader& r);
FooterRecord parse_footer(ByteReader& r);

void write_schema(ByteWriter& w, const SchemaRecord& s);
void write_channel(ByteWriter& w, const ChannelRecord& c);
void write_message(ByteWriter& w, const MessageRecord& m);
void write_chunk_index(ByteWriter& w, const ChunkIndexRecord& c);
void write_statistics(ByteWriter& w, const StatisticsRecord& s);

// CRC-32 (zlib's, the one MCAP uses), continued from `crc`.
uint32_t crc32_of(std::span<const std::byte> bytes, uint32_t crc = 0);

}  // namespace pixood::robotlog
