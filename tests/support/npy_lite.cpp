// Minimal .npy parsing: magic, v1/v2 header dict (descr, fortran_order, shape), raw little-endian data.
#include "support/npy_lite.h"

#include <cstring>
#include <stdexcept>

#include "support/test_support.h"

namespace pixood::test {
namespace {

std::string dict_value(const std::string& header, const std::string& key, const std::filesystem::path& path) {
  const size_t k = header.find("'" + key + "'");
  if (k == std::string::npos) throw std::runtime_error(path.string() + ": npy header lacks " + key);
  size_t v = header.find(':', k) + 1;
  while (v < header.size() && header[v] == ' ') ++v;
  const char open = header[v];
  const size_t end = open == '(' ? header.find(')', v) + 1 : open == '\'' ? header.find('\'', v + 1) + 1
                                                                           : header.find_first_of(",}", v);
  return header.substr(v, end - v);
}

}  // namespace

NpyArray read_npy(const std::filesystem::path& path) {
  const std::vector<unsigned char> bytes = read_file(path);
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0)
    throw std::runtime_error(path.string() + ": not an .npy file");
  const int major = bytes[6];
  const size_t len_size = major == 1 ? 2 : 4;
  size_t header_len = 0;
  for (size_t i = 0; i < len_size; ++i) header_len |= static_cast<size_t>(bytes[8 + i]) << (8 * i);
  const size_t data_at = 8 + len_size + header_len;
  if (data_at > bytes.size()) throw std::runtime_error(path.string() + ": truncated npy header");
  const std::string header(bytes.begin() + static_cast<long>(8 + len_size), bytes.begin() + static_cast<long>(data_at));
  NpyArray a;
  const std::string descr = dict_value(header, "descr", path);
  a.descr = descr.substr(1, descr.size() - 2);
  if (dict_value(header, "fortran_order", path) != "False")
    throw std::runtime_error(path.string() + ": Fortran order unsupported");
  const std::string shape = dict_value(header, "shape", path);
  int64_t numel = 1;
  for (size_t i = 1; i < shape.size();) {
    const size_t end = shape.find_first_of(",)", i);
    const std::string dim = shape.substr(i, end - i);
    if (dim.find_first_not_of(' ') != std::string::npos) {
      a.shape.push_back(std::stoll(dim));
      numel *= a.shape.back();
    }
    i = end + 1;
  }
  size_t item = 0;
  if (a.descr == "<f4") item = 4;
  else if (a.descr == "<f8") item = 8;
  else if (a.descr == "|u1") item = 1;
  else if (a.descr == "<u2") item = 2;
  else throw std::runtime_error(path.string() + ": unsupported dtype " + a.descr);
  if (bytes.size() - data_at != static_cast<size_t>(numel) * item)
    throw std::runtime_error(path.string() + ": data size does not match the shape");
  a.values.resize(static_cast<size_t>(numel));
  const unsigned char* p = bytes.data() + data_at;
  for (size_t i = 0; i < a.values.size(); ++i, p += item) {
    if (item == 4) {
      float f;
      std::memcpy(&f, p, 4);
      a.values[i] = f;
    } else if (item == 8) {
      std::memcpy(&a.values[i], p, 8);
    } else if (item == 1) {
      a.values[i] = p[0];
    } else {
      a.values[i] = p[0] | (p[1] << 8);
    }
  }
  return a;
}

}  // namespace pixood::test
