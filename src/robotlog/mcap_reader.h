// Reading MCAP files (docs/robot-logs.md): chunked or not, chunks uncompressed, zstd or lz4.
//
// Contract. Where the file ends in a valid footer and its summary holds chunk indexes, the summary is read (its
// CRC checked) and messages are found through the chunk and message indexes; otherwise — no summary, no chunk
// index, a summary whose CRC or records are wrong (a warning says so), an index that misses messages the
// statistics count — the file is scanned from the start, every chunk's CRC and the data section's CRC checked.
// Messages come in log time order (equal times: in file order), whatever order the file holds them in.
//
// Damage: every record length, field, offset and declared size is checked against the file (and chunk sizes
// against core/limits.h's tensor-byte limit) before it is used; a problem is a pixood::Error naming the file, the
// record and its byte offset. next() delivers every message before the damage, then throws. With keep_going a
// damaged chunk (CRC mismatch, corrupt compressed data, a record inside it that does not parse) is skipped and
// listed in damage() instead; a file cut short still ends in an error once its messages are delivered.
//
// Memory: the selected messages' places (40 bytes each), all messages' when the file is scanned, and the last few
// decompressed chunks.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "robotlog/mcap_records.h"

namespace pixood::robotlog {

struct McapChannel {
  uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
  const SchemaRecord* schema = nullptr;  // nullptr: schema id 0 (none) or one the file does not define
  uint64_t messages = 0;                 // in the whole file
};

struct McapMessage {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time = 0, publish_time = 0;
  std::span<const std::byte> data;
  std::shared_ptr<const void> keep;  // holds `data` alive
  int64_t index = 0;                 // among the selected messages of its channel: 0, 1, ...
};

struct McapDamage {
  uint64_t offset = 0;  // of the damaged record in the file
  std::string message;
};

struct McapReadOptions {
  bool keep_going = false;  // skip damaged chunks (listed in damage()) instead of failing at the first
};

struct McapSelection {
  std::set<uint16_t> channels;
  uint64_t start = 0, end = UINT64_MAX;  // log times, both included
  int every = 1;                         // every N-th message of each channel within [start, end]
};

class McapReader {
 public:
  explicit McapReader(const std::string& path, const McapReadOptions& options = {});
  // A log in memory (`keep_alive` holds `bytes`; may be null when they outlive the reader), named `name` in errors.
  McapReader(std::span<const std::byte> bytes, std::shared_ptr<const void> keep_alive, const std::string& name,
             const McapReadOptions& options = {});
  ~McapReader();
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;

  const std::string& path() const;
  const std::string& profile() const;
  bool indexed() const;  // read through the summary's index (else a linear scan)
  const std::map<uint16_t, McapChannel>& channels() const;
  const std::map<uint16_t, SchemaRecord>& schemas() const;
  uint64_t message_start_time() const;  // the earliest log time in the file (0 when it has no messages)
  uint64_t message_end_time() const;

  // Plans reading the selection; next() then delivers its messages in log time order.
  void select(const McapSelection& selection);
  size_t selected() const;  // messages the selection holds (damage found later may cut it short)
  bool next(McapMessage& out);
  const std::vector<McapDamage>& damage() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood::robotlog
