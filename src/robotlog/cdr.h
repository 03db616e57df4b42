// ROS 2 message bytes: OMG CDR as XCDR1 with its 4-byte encapsulation header (docs/robot-logs.md, "CDR").
// Header: 0x00 0x00 = CDR big-endian, 0x00 0x01 = CDR little-endian, then two option bytes. Each primitive is
// aligned to its size (at most 8) counted from the end of the header; a string is a u32 length that counts its
// NUL terminator, the bytes and the NUL; a sequence is a u32 element count and the elements.
#pragma once
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace pixood::robotlog {

class CdrReader {
 public:
  // `what` names the message in errors ("drive.mcap: /camera/image_raw message 3"). Throws for a header other
  // than CDR_BE / CDR_LE (parameter lists and XCDR2 are refused by name).
  CdrReader(std::span<const std::byte> data, std::string what);
  bool little_endian() const { return little_; }
  uint8_t u8(const char* field);
  uint32_t u32(const char* field);
  int32_t i32(const char* field) { return static_cast<int32_t>(u32(field)); }
  std::string string(const char* field);
  std::span<const std::byte> byte_sequence(const char* field);  // uint8[]: u32 count + bytes
  size_t remaining() const { return data_.size() - pos_; }

 private:
  void align(size_t n, const char* field);
  std::span<const std::byte> take(size_t n, const char* field);
  std::span<const std::byte> data_;
  std::string what_;
  size_t pos_ = 4;
  bool little_ = true;
};

class CdrWriter {
 public:
  explicit CdrWriter(bool little_endian = true);
  void u8(uint8_t v);
  void u32(uint32_t v);
  void i32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  void string(const std::string& s);
  void byte_sequence(std::span<const std::byte> b);
  // Reserves a uint8[] of n bytes and returns where its bytes go (valid until the next write).
  std::byte* reserve_byte_sequence(size_t n);
  std::vector<std::byte> take() { return std::move(bytes_); }

 private:
  void align(size_t n);
  std::vector<std::byte> bytes_;
  bool little_;
};

}  // namespace pixood::robotlog
