// Writing MCAP files as rosbag2 and Foxglove read them: the Header (profile "ros2"), chunks (zstd by default) each
// followed by its Message Index records, Data End with the data section's CRC, and a summary — schemas,
// channels, statistics, chunk indexes, grouped, with Summary Offset records — and the footer with the summary's
// CRC. Schema and Channel records also go into the chunk where they are first used, so a linear reader finds
// them before their messages. The file is written beside its name and renamed into place by finish()
// (io/atomic_file.h): a run that fails before finish() leaves no half-written log.
#pragma once
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>

namespace pixood::robotlog {

struct McapWriterOptions {
  std::string profile = "ros2";
  std::string compression = "zstd";  // "", "zstd" or "lz4"
  int level = 0;                     // zstd level (0 = 3)
  size_t chunk_bytes = size_t{4} << 20;  // uncompressed records per chunk before it is written
};

class McapWriter {
 public:
  McapWriter(const std::string& path, const McapWriterOptions& options = {});
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  // Ids from 1; the same schema (name, encoding, data) or channel (topic, schema) given twice gets the same id.
  uint16_t add_schema(const std::string& name, const std::string& encoding, std::span<const std::byte> data);
  uint16_t add_channel(const std::string& topic, uint16_t schema_id, const std::string& message_encoding,
                       const std::map<std::string, std::string>& metadata = {});
  void write(uint16_t channel, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
             std::span<const std::byte> data);
  void finish();
  uint64_t messages() const;
  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood::robotlog
