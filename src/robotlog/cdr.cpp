#include "robotlog/cdr.h"

#include <fmt/format.h>

#include <cstring>

#include "core/check.h"

namespace pixood::robotlog {

namespace {

std::string kind_name(unsigned kind) {
  switch (kind) {
    case 2: case 3: return "PL_CDR (parameter list)";
    case 6: case 7: return "CDR2 (XCDR2)";
    case 8: case 9: return "D_CDR2 (XCDR2 delimited)";
    case 10: case 11: return "PL_CDR2 (XCDR2 parameter list)";
    default: return "unknown";
  }
}

}  // namespace

CdrReader::CdrReader(std::span<const std::byte> data, std::string what) : data_(data), what_(std::move(what)) {
  PIXOOD_CHECK(data.size() >= 4, "{}: {} byte(s) are no CDR message (the 4-byte encapsulation header is missing)",
               what_, data.size());
  const unsigned kind = (static_cast<unsigned>(data[0]) << 8) | static_cast<unsigned>(data[1]);
  PIXOOD_CHECK(kind <= 1, "{}: CDR encapsulation 0x{:04x} ({}) is not read; ROS 2 messages are XCDR1 CDR_LE (0x0001) "
               "or CDR_BE (0x0000)", what_, kind, kind_name(kind));
  little_ = kind == 1;
}

void CdrReader::align(size_t n, const char* field) {
  const size_t pad = (n - (pos_ - 4) % n) % n;
  take(pad, field);
}

std::span<const std::byte> CdrReader::take(size_t n, const char* field) {
  if (n > remaining())
    fail("{}: the message ends inside field '{}' (needs {} byte(s) at byte {}, {} remain)", what_, field, n, pos_,
         remaining());
  pos_ += n;
  return data_.subspan(pos_ - n, n);
}

uint8_t CdrReader::u8(const char* field) { return static_cast<uint8_t>(take(1, field)[0]); }

uint32_t CdrReader::u32(const char* field) {
  align(4, field);
  const std::span<const std::byte> b = take(4, field);
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i) v |= static_cast<uint32_t>(b[little_ ? i : 3 - i]) << (8 * i);
  return v;
}

std::string CdrReader::string(const char* field) {
  const uint32_t n = u32(field);
  if (n > remaining())
    fail("{}: field '{}' declares a string of {} byte(s) at byte {}, but only {} remain", what_, field, n, pos_,
         remaining());
  const std::span<const std::byte> b = take(n, field);
  // The length counts the terminating NUL; some writers send 0 for an empty string.
  size_t len = b.size();
  if (len > 0 && b[len - 1] == std::byte{0}) --len;
  return {reinterpret_cast<const char*>(b.data()), len};
}

std::span<const std::byte> CdrReader::byte_sequence(const char* field) {
  const uint32_t n = u32(field);
  if (n > remaining())
    fail("{}: field '{}' declares {} byte(s) at byte {}, but only {} remain in the message", what_, field, n, pos_,
         remaining());
  return take(n, field);
}

CdrWriter::CdrWriter(bool little_endian) : little_(little_endian) {
  bytes_ = {std::byte{0}, std::byte{little_endian ? uint8_t{1} : uint8_t{0}}, std::byte{0}, std::byte{0}};
}

void CdrWriter::align(size_t n) {
  while ((bytes_.size() - 4) % n != 0) bytes_.push_back(std::byte{0});
}

void CdrWriter::u8(uint8_t v) { bytes_.push_back(std::byte{v}); }

void CdrWriter::u32(uint32_t v) {
  align(4);
  for (size_t i = 0; i < 4; ++i) {
    const size_t shift = 8 * (little_ ? i : 3 - i);
    bytes_.push_back(static_cast<std::byte>((v >> shift) & 0xff));
  }
}

void CdrWriter::string(const std::string& s) {
  PIXOOD_CHECK(s.size() < UINT32_MAX, "CDR: a string of {} bytes", s.size());
  u32(static_cast<uint32_t>(s.size() + 1));
  const auto* p = reinterpret_cast<const std::byte*>(s.data());
  bytes_.insert(bytes_.end(), p, p + s.size());
  bytes_.push_back(std::byte{0});
}

std::byte* CdrWriter::reserve_byte_sequence(size_t n) {
  PIXOOD_CHECK(n <= UINT32_MAX, "CDR: a sequence of {} bytes exceeds the u32 count", n);
  u32(static_cast<uint32_t>(n));
  const size_t at = bytes_.size();
  bytes_.resize(at + n);
  return bytes_.data() + at;
}

void CdrWriter::byte_sequence(std::span<const std::byte> b) {
  std::byte* p = reserve_byte_sequence(b.size());
  if (!b.empty()) std::memcpy(p, b.data(), b.size());
}

}  // namespace pixood::robotlog
