// .npy: the header is a Python dict literal, parsed here by a small strict tokenizer (never evaluated).
#include "io/npy.h"

#include <cstring>
#include <limits>
#include <optional>
#include <set>

#include "core/check.h"
#include "core/limits.h"
#include "io/atomic_file.h"
#include "io/mapped_file.h"
#include "io/text_util.h"

namespace pixood {

namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicLen = 6;
// np.save leaves room for the first axis to grow to this many digits (numpy/lib/format.py GROWTH_AXIS_MAX_DIGITS).
constexpr size_t kGrowthDigits = 21;

struct Descr {
  const char* name;
  DType dtype;
};
constexpr Descr kDescrs[] = {{"<f8", DType::F64}, {"<f4", DType::F32}, {"<f2", DType::F16}, {"<i8", DType::I64},
                             {"<i4", DType::I32}, {"<i2", DType::I16}, {"|i1", DType::I8},  {"|u1", DType::U8},
                             {"<u2", DType::U16}, {"|b1", DType::Bool}};

struct Header {
  std::optional<std::string> descr;
  std::optional<bool> fortran_order;
  std::optional<Shape> shape;
};

// Tokenizer for the one dict literal np.save writes: {'descr': str, 'fortran_order': bool, 'shape': tuple}.
class HeaderParser {
 public:
  HeaderParser(std::string_view text, const std::string& name) : s_(text), name_(name) {}

  Header parse() {
    Header h;
    std::set<std::string> seen;
    expect('{');
    while (true) {
      skip_ws();
      if (peek() == '}') break;
      const std::string key = string();
      PIXOOD_CHECK(seen.insert(key).second, "npy file '{}': header repeats the key '{}'", name_, printable(key));
      expect(':');
      skip_ws();
      if (key == "descr") {
        PIXOOD_CHECK(peek() != '[', "npy file '{}': structured dtypes are not supported", name_);
        h.descr = string();
      } else if (key == "fortran_order") {
        h.fortran_order = boolean();
      } else if (key == "shape") {
        h.shape = tuple();
      } else {
        bad("unexpected key '{}'", printable(key));
      }
      skip_ws();
      if (peek() == ',') {
        ++i_;
        continue;
      }
      PIXOOD_CHECK(peek() == '}', "npy file '{}': malformed header: expected ',' or '}}' at character {}", name_, i_);
    }
    ++i_;
    skip_ws();
    PIXOOD_CHECK(i_ == s_.size(), "npy file '{}': malformed header: text after the closing '}}'", name_);
    PIXOOD_CHECK(h.descr && h.fortran_order && h.shape,
                 "npy file '{}': header lacks one of 'descr', 'fortran_order', 'shape'", name_);
    return h;
  }

 private:
  template <class... A>
  [[noreturn]] void bad(fmt::format_string<A...> f, A&&... args) const {
    fail("npy file '{}': malformed header: {} (header: \"{}\")", name_, fmt::format(f, std::forward<A>(args)...),
         printable(s_, 200));
  }
  char peek() const { return i_ < s_.size() ? s_[i_] : '\0'; }
  void skip_ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  void expect(char c) {
    skip_ws();
    if (peek() != c) bad("expected '{}' at character {}", c, i_);
    ++i_;
  }
  std::string string() {
    skip_ws();
    const char q = peek();
    if (q != '\'' && q != '"') bad("expected a quoted string at character {}", i_);
    const size_t end = s_.find(q, i_ + 1);
    if (end == std::string_view::npos) bad("unterminated string");
    std::string out(s_.substr(i_ + 1, end - i_ - 1));
    if (out.find('\\') != std::string::npos) bad("escapes in strings are not supported");
    i_ = end + 1;
    return out;
  }
  bool boolean() {
    if (s_.substr(i_, 4) == "True") {
      i_ += 4;
      return true;
    }
    if (s_.substr(i_, 5) == "False") {
      i_ += 5;
      return false;
    }
    bad("expected True or False at character {}", i_);
  }
  Shape tuple() {
    expect('(');
    Shape shape;
    while (true) {
      skip_ws();
      if (peek() == ')') break;
      if (peek() < '0' || peek() > '9') bad("expected a non-negative integer in the shape at character {}", i_);
      int64_t v = 0;
      while (peek() >= '0' && peek() <= '9') {
        const int digit = peek() - '0';
        if (v > (std::numeric_limits<int64_t>::max() - digit) / 10) bad("shape dimension too large");
        v = v * 10 + digit;
        ++i_;
      }
      if (peek() == 'L') ++i_;  // Python 2 long suffix
      shape.push_back(v);
      skip_ws();
      if (peek() == ',') {
        ++i_;
        continue;
      }
      if (peek() != ')') bad("expected ',' or ')' in the shape at character {}", i_);
    }
    ++i_;
    return shape;
  }

  std::string_view s_;
  const std::string& name_;
  size_t i_ = 0;
};

DType dtype_from_descr(const std::string& d, const std::string& name) {
  std::string norm = d;
  // One-byte types have no byte order; '=' is native, which is little-endian on every platform pixood builds for.
  if (norm.size() == 3 && norm[2] == '1' && (norm[0] == '<' || norm[0] == '>' || norm[0] == '=')) norm[0] = '|';
  if (norm.size() >= 2 && norm[0] == '=') norm[0] = '<';
  for (const Descr& x : kDescrs) {
    if (norm == x.name) return x.dtype;
  }
  PIXOOD_CHECK(!(d.size() >= 2 && d[1] == 'O'), "npy file '{}': object arrays (dtype '{}') hold pickled Python objects "
               "and cannot be read", name, printable(d));
  PIXOOD_CHECK(d.empty() || d[0] != '>', "npy file '{}': big-endian data (dtype '{}') is not supported", name,
               printable(d));
  fail("npy file '{}': unsupported dtype '{}' (supported: <f8 <f4 <f2 <i8 <i4 <i2 |i1 |u1 <u2 |b1)", name,
       printable(d));
}

std::string shape_repr(const Shape& shape) {
  if (shape.size() == 1) return fmt::format("({},)", shape[0]);
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + ")";
}

}  // namespace

Tensor parse_npy(std::span<const std::byte> bytes, std::shared_ptr<const void> keep_alive, const std::string& name) {
  PIXOOD_CHECK(bytes.size() >= kMagicLen + 2 && std::memcmp(bytes.data(), kMagic, kMagicLen) == 0,
               "'{}' is not an .npy file (no \\x93NUMPY magic)", name);
  const auto u8 = [&](size_t i) { return static_cast<uint8_t>(bytes[i]); };
  const int major = u8(6), minor = u8(7);
  PIXOOD_CHECK((major == 1 || major == 2 || major == 3) && minor == 0,
               "npy file '{}': format version {}.{} is not supported (1.0, 2.0, 3.0 are)", name, major, minor);
  const size_t len_bytes = major == 1 ? 2 : 4;
  PIXOOD_CHECK(bytes.size() >= 8 + len_bytes, "npy file '{}': truncated before the header length", name);
  uint64_t hlen = 0;
  for (size_t i = len_bytes; i-- > 0;) hlen = (hlen << 8) | u8(8 + i);
  const size_t start = 8 + len_bytes;
  PIXOOD_CHECK(within_limit(Limit::HeaderBytes, hlen), "npy file '{}': header length {} is too large ({})", name, hlen,
               limit_note(Limit::HeaderBytes));
  PIXOOD_CHECK(hlen <= bytes.size() - start, "npy file '{}': header length {} runs past the end of the {}-byte file",
               name, hlen, bytes.size());
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()) + start, static_cast<size_t>(hlen));
  PIXOOD_CHECK(!text.empty() && text.back() == '\n', "npy file '{}': malformed header: it does not end with a newline",
               name);
  if (major < 3) {
    for (char c : text) {
      PIXOOD_CHECK(static_cast<unsigned char>(c) < 0x80, "npy file '{}': malformed header: non-ASCII byte in a "
                   "version {}.0 header", name, major);
    }
  } else {
    PIXOOD_CHECK(valid_utf8(text), "npy file '{}': malformed header: not valid UTF-8", name);
  }
  const Header h = HeaderParser(text, name).parse();
  PIXOOD_CHECK(!*h.fortran_order, "npy file '{}': fortran_order is True; only C-order arrays are supported", name);
  const DType dtype = dtype_from_descr(*h.descr, name);

  PIXOOD_CHECK(within_limit(Limit::Rank, h.shape->size()), "npy file '{}': the array has {} dimensions ({})", name,
               h.shape->size(), limit_note(Limit::Rank));
  uint64_t numel = 1;
  for (int64_t d : *h.shape) {
    PIXOOD_CHECK(!__builtin_mul_overflow(numel, static_cast<uint64_t>(d), &numel),
                 "npy file '{}': shape {} overflows", name, shape_str(*h.shape));
  }
  uint64_t nbytes = 0;
  PIXOOD_CHECK(!__builtin_mul_overflow(numel, dtype_size(dtype), &nbytes) &&
                   numel <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max()),
               "npy file '{}': shape {} overflows", name, shape_str(*h.shape));
  PIXOOD_CHECK(within_limit(Limit::TensorBytes, nbytes), "npy file '{}': {} {} is {} bytes ({})", name, *h.descr,
               shape_str(*h.shape), nbytes, limit_note(Limit::TensorBytes));
  const uint64_t data_at = start + hlen;
  const uint64_t have = bytes.size() - data_at;
  PIXOOD_CHECK(have >= nbytes, "npy file '{}': truncated data: {} {} needs {} bytes, the file holds {}", name,
               *h.descr, shape_str(*h.shape), nbytes, have);
  PIXOOD_CHECK(have == nbytes, "npy file '{}': {} bytes after the array data", name, have - nbytes);

  const std::byte* p = bytes.data() + data_at;
  if (reinterpret_cast<uintptr_t>(p) % dtype_size(dtype) == 0) return Tensor::borrow(dtype, *h.shape, p, keep_alive);
  Tensor t = Tensor::zeros(dtype, *h.shape);
  std::memcpy(t.mutable_data(), p, static_cast<size_t>(nbytes));
  return t;
}

Tensor read_npy(const std::string& path) {
  auto file = MappedFile::open(path);
  const auto bytes = file->bytes();
  return parse_npy(bytes, std::move(file), path);
}

void write_npy(const std::string& path, const Tensor& tensor) {
  PIXOOD_CHECK(tensor.data() != nullptr, "cannot write '{}': the tensor holds no data", path);
  const char* descr = nullptr;
  for (const Descr& x : kDescrs) {
    if (x.dtype == tensor.dtype()) descr = x.name;
  }
  PIXOOD_CHECK(descr != nullptr, "cannot write '{}': NumPy has no dtype for {}; convert the tensor first", path,
               dtype_name(tensor.dtype()));
  std::string header =
      fmt::format("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", descr, shape_repr(tensor.shape()));
  if (!tensor.shape().empty()) header.append(kGrowthDigits - std::to_string(tensor.shape()[0]).size(), ' ');
  // Pad so that magic + version + length + header + '\n' is a multiple of 64, as np.save does.
  size_t preamble = kMagicLen + 2 + 2;
  size_t total = preamble + header.size() + 1;
  size_t padded = header.size() + (64 - total % 64) % 64 + 1;
  int major = 1;
  if (padded > 0xffff) {
    major = 2;
    preamble = kMagicLen + 2 + 4;
    total = preamble + header.size() + 1;
    padded = header.size() + (64 - total % 64) % 64 + 1;
  }
  header.append(padded - header.size() - 1, ' ');
  header.push_back('\n');

  std::string pre(kMagic, kMagicLen);
  pre.push_back(static_cast<char>(major));
  pre.push_back(0);
  for (size_t i = 0; i < preamble - kMagicLen - 2; ++i) pre.push_back(static_cast<char>((header.size() >> (8 * i)) & 0xff));
  AtomicFile out(path);
  out.write(pre.data(), pre.size());
  out.write(header.data(), header.size());
  out.write(tensor.data(), tensor.nbytes());
  out.commit();
}

}  // namespace pixood
