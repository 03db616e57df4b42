// safetensors: round trips, files from and for the Python package, and every validation rule.
#include "io/safetensors.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using test::io_expected;
using test::io_fixture;
using ::testing::HasSubstr;

// A file with the given header text (unpadded unless the caller pads) followed by `data_bytes` bytes 0, 1, 2, ...
std::vector<std::byte> make_file(const std::string& header, size_t data_bytes) {
  std::vector<std::byte> out(8 + header.size() + data_bytes);
  const uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) out[static_cast<size_t>(i)] = static_cast<std::byte>(n >> (8 * i));
  std::memcpy(out.data() + 8, header.data(), header.size());
  for (size_t i = 0; i < data_bytes; ++i) out[8 + header.size() + i] = static_cast<std::byte>(i);
  return out;
}

std::string parse_error(const std::string& header, size_t data_bytes) {
  const auto bytes = make_file(header, data_bytes);
  return error_of([&] { parse_safetensors(bytes, nullptr, "mem.safetensors"); });
}

TensorMap every_dtype() {
  TensorMap m;
  int k = 0;
  for (DType d : {DType::F64, DType::F32, DType::F16, DType::BF16, DType::I64, DType::I32, DType::I16, DType::U16,
                  DType::I8, DType::U8, DType::Bool}) {
    Tensor t = Tensor::zeros(d, {2, 3});
    auto* p = static_cast<unsigned char*>(t.mutable_data());
    for (size_t i = 0; i < t.nbytes(); ++i) p[i] = static_cast<unsigned char>(i * 31 + static_cast<size_t>(k) * 7);
    if (d == DType::Bool) {
      for (size_t i = 0; i < t.nbytes(); ++i) p[i] &= 1;
    }
    m.emplace("t." + std::string(dtype_name(d)), std::move(t));
    ++k;
  }
  m.emplace("z.empty", Tensor::zeros(DType::F32, {0, 5}));
  m.emplace("z.scalar", Tensor::from_f32({}, std::vector<float>{2.5f}));
  return m;
}

TEST(Safetensors, RoundTripEveryDtype) {
  test::TempDir dir;
  const std::string path = (dir / "all.safetensors").string();
  const TensorMap in = every_dtype();
  const std::map<std::string, std::string> meta = {{"format", "pt"}, {"note", "caf\xc3\xa9 \"quoted\""}};
  write_safetensors(path, in, meta);

  const auto raw = test::file_bytes(path);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<uint8_t>(raw[static_cast<size_t>(i)]);
  EXPECT_EQ(n % 8, 0u);

  const SafetensorsFile out = read_safetensors(path);
  EXPECT_EQ(out.metadata, meta);
  ASSERT_EQ(out.tensors.size(), in.size());
  for (const auto& [key, t] : in) {
    SCOPED_TRACE(key);
    const Tensor& r = out.tensors.at(key);
    EXPECT_EQ(r.dtype(), t.dtype());
    EXPECT_EQ(r.shape(), t.shape());
    ASSERT_EQ(r.nbytes(), t.nbytes());
    EXPECT_EQ(std::memcmp(r.data(), t.data(), t.nbytes()), 0);
    EXPECT_EQ(reinterpret_cast<uintptr_t>(r.data()) % dtype_size(r.dtype()), 0u);
    EXPECT_THROW(const_cast<Tensor&>(r).mutable_data(), Error);  // borrowed from the mapping
  }
}

TEST(Safetensors, ReadsFileWrittenByPythonPackage) {
  const auto& exp = io_expected().at("python_written.safetensors");
  const SafetensorsFile f = read_safetensors(io_fixture("python_written.safetensors"));
  EXPECT_EQ(f.metadata, (exp.at("metadata").get<std::map<std::string, std::string>>()));
  ASSERT_EQ(f.tensors.size(), exp.at("tensors").size());
  for (const auto& [key, spec] : exp.at("tensors").items()) test::expect_tensor(f.tensors.at(key), spec, key);
}

// Byte-identical to what the Python package wrote for the same tensors, so Python reads what pixood writes.
TEST(Safetensors, WriterMatchesPythonPackageByteForByte) {
  const auto& exp = io_expected().at("python_written.safetensors");
  TensorMap m;
  for (const auto& [key, spec] : exp.at("tensors").items()) m.emplace(key, test::tensor_from_spec(spec));
  test::TempDir dir;
  const std::string path = (dir / "mine.safetensors").string();
  write_safetensors(path, m, exp.at("metadata").get<std::map<std::string, std::string>>());
  EXPECT_EQ(test::file_bytes(path), test::file_bytes(io_fixture("python_written.safetensors")));
}

TEST(Safetensors, TensorsOutliveTheFileObjectAndAReplacedFile) {
  test::TempDir dir;
  const std::string path = (dir / "a.safetensors").string();
  write_safetensors(path, {{"x", Tensor::from_f32({3}, std::vector<float>{1, 2, 3})}});
  Tensor x = read_safetensors(path).tensors.at("x");
  write_safetensors(path, {{"x", Tensor::from_f32({3}, std::vector<float>{7, 8, 9})}});
  EXPECT_EQ(x.to_f32_vector(), (std::vector<float>{1, 2, 3}));
  EXPECT_EQ(read_safetensors(path).tensors.at("x").to_f32_vector(), (std::vector<float>{7, 8, 9}));
}

TEST(Safetensors, EmptyMapAndNoMetadata) {
  test::TempDir dir;
  const std::string path = (dir / "e.safetensors").string();
  write_safetensors(path, {});
  EXPECT_EQ(test::file_bytes(path), test::to_bytes(std::string("\x08\0\0\0\0\0\0\0{}      ", 16)));
  const SafetensorsFile f = read_safetensors(path);
  EXPECT_TRUE(f.tensors.empty());
  EXPECT_TRUE(f.metadata.empty());
}

TEST(Safetensors, UnalignedHeaderIsCopiedNotMisread) {
  // 4-byte-aligned header length: the F64 data starts at an offset that is not a multiple of 8.
  std::string h = R"({"a":{"dtype":"F64","shape":[2],"data_offsets":[0,16]}})";
  while ((8 + h.size()) % 8 != 4) h += ' ';
  auto bytes = make_file(h, 16);
  const double vals[2] = {1.5, -2.25};
  std::memcpy(bytes.data() + 8 + h.size(), vals, 16);
  auto holder = std::make_shared<std::vector<std::byte>>(bytes);
  const SafetensorsFile f = parse_safetensors(*holder, holder, "mem");
  const Tensor& a = f.tensors.at("a");
  EXPECT_EQ(reinterpret_cast<uintptr_t>(a.data()) % 8, 0u);
  EXPECT_EQ(a.data_as<double>()[0], 1.5);
  EXPECT_EQ(a.data_as<double>()[1], -2.25);
}

TEST(Safetensors, ZeroSizedTensorsMayShareAnOffset) {
  const auto bytes = make_file(
      R"({"a":{"dtype":"F32","shape":[0],"data_offsets":[0,0]},"b":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
      R"("c":{"dtype":"U8","shape":[0,3],"data_offsets":[4,4]}})",
      4);
  const SafetensorsFile f = parse_safetensors(bytes, nullptr, "mem");
  EXPECT_EQ(f.tensors.size(), 3u);
  EXPECT_EQ(f.tensors.at("c").shape(), (Shape{0, 3}));
}

TEST(Safetensors, RejectsBadLengthsAndJson) {
  std::vector<std::byte> tiny(5);
  EXPECT_THAT(error_of([&] { parse_safetensors(tiny, nullptr, "t.st"); }), HasSubstr("too short"));
  auto huge = make_file("{}", 0);
  huge[0] = std::byte{0xff};
  huge[4] = std::byte{0x01};
  EXPECT_THAT(error_of([&] { parse_safetensors(huge, nullptr, "h.st"); }), HasSubstr("is too large (the limit is 100000000 bytes; set PIXOOD_MAX_HEADER_BYTES to raise it)"));
  auto past = make_file("{}", 0);
  past[0] = std::byte{200};
  EXPECT_THAT(error_of([&] { parse_safetensors(past, nullptr, "p.st"); }), HasSubstr("larger than the 2 bytes"));
  EXPECT_THAT(parse_error("[1, 2]  ", 0), HasSubstr("does not start with '{'"));
  EXPECT_THAT(parse_error("{\"a\": ", 0), HasSubstr("not valid JSON"));
  EXPECT_THAT(parse_error("{\"a\": 1} x", 0), HasSubstr("not valid JSON"));
  EXPECT_THAT(parse_error("{\"\xff\": 1}", 0), HasSubstr("not valid JSON"));
  EXPECT_THAT(parse_error(R"({"a":{"b":{"c":{"d":{"e":{"f":{"g":{"h":{"i":{}}}}}}}}}})", 0), HasSubstr("deeper"));
}

TEST(Safetensors, ErrorsNameTheFileAndTheTensor) {
  const std::string msg = parse_error(R"({"w.q":{"dtype":"F8_E4M3","shape":[2],"data_offsets":[0,2]}})", 2);
  EXPECT_THAT(msg, HasSubstr("mem.safetensors"));
  EXPECT_THAT(msg, HasSubstr("'w.q'"));
  EXPECT_THAT(msg, HasSubstr("unknown or unsupported dtype 'F8_E4M3'"));
}

TEST(Safetensors, RejectsBadEntries) {
  EXPECT_THAT(parse_error(R"({"a":[1]})", 0), HasSubstr("'a': header entry is not an object"));
  EXPECT_THAT(parse_error(R"({"a":{"shape":[1],"data_offsets":[0,4]}})", 4), HasSubstr("no string \"dtype\""));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":3,"data_offsets":[0,4]}})", 4),
              HasSubstr("\"shape\" is not a list"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", 4),
              HasSubstr("shape holds the negative value -1"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", 4),
              HasSubstr("shape holds 1.5, not an integer"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":["1"],"data_offsets":[0,4]}})", 4),
              HasSubstr("not an integer"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[4611686018427387904,4611686018427387904],)"
                          R"("data_offsets":[0,4]}})",
                          4),
              HasSubstr("overflows"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0]}})", 4),
              HasSubstr("\"data_offsets\" is not a list of 2 integers"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4,8]}})", 8),
              HasSubstr("\"data_offsets\" is not a list of 2 integers"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,"4"]}})", 4),
              HasSubstr("data_offsets holds \"4\", not an integer"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[8,4]}})", 8),
              HasSubstr("end before they begin"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 4),
              HasSubstr("run past the end of the 4-byte data section"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,4]}})", 4),
              HasSubstr("span 4 bytes but F32 [2] needs 8"));
}

TEST(Safetensors, RejectsOverlapsHolesAndTrailingBytes) {
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                          R"("b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
                          12),
              HasSubstr("tensor 'b' (bytes 4..12) overlaps tensor 'a'"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                          R"("b":{"dtype":"F32","shape":[1],"data_offsets":[8,12]}})",
                          12),
              HasSubstr("hole of 4 bytes before tensor 'b'"));
  EXPECT_THAT(parse_error(R"({"b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", 8),
              HasSubstr("hole of 4 bytes before tensor 'b'"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", 6),
              HasSubstr("2 bytes after the last tensor"));
}

TEST(Safetensors, RejectsBadMetadataAndDuplicateKeys) {
  EXPECT_THAT(parse_error(R"({"__metadata__":{"epoch":3}})", 0),
              HasSubstr("metadata value for key 'epoch' is not a string: 3"));
  EXPECT_THAT(parse_error(R"({"__metadata__":["x"]})", 0), HasSubstr("\"__metadata__\" is not an object"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"U8","shape":[1],"data_offsets":[0,1]},)"
                          R"("a":{"dtype":"U8","shape":[1],"data_offsets":[1,2]}})",
                          2),
              HasSubstr("duplicate key 'a'"));
  EXPECT_THAT(parse_error(R"({"a":{"dtype":"U8","dtype":"I8","shape":[1],"data_offsets":[0,1]}})", 1),
              HasSubstr("duplicate key 'dtype'"));
}

TEST(Safetensors, FileErrorsNameThePath) {
  test::TempDir dir;
  EXPECT_THAT(error_of([&] { read_safetensors((dir / "none.safetensors").string()); }),
              HasSubstr("none.safetensors': no such file"));
  EXPECT_THAT(error_of([&] { read_safetensors(dir.path().string()); }), HasSubstr("is a directory"));
  test::write_file(dir / "empty.safetensors", {});
  EXPECT_THAT(error_of([&] { read_safetensors((dir / "empty.safetensors").string()); }), HasSubstr("is empty"));
}

TEST(Safetensors, WriterRejectsWhatItCannotWrite) {
  test::TempDir dir;
  const std::string path = (dir / "w.safetensors").string();
  EXPECT_THAT(error_of([&] { write_safetensors(path, {{"__metadata__", Tensor::zeros(DType::F32, {1})}}); }),
              HasSubstr("reserved"));
  EXPECT_THAT(error_of([&] { write_safetensors(path, {{"x", Tensor()}}); }), HasSubstr("tensor 'x' holds no data"));
  EXPECT_THAT(error_of([&] { write_safetensors(path, {{"bad\xff", Tensor::zeros(DType::F32, {1})}}); }),
              HasSubstr("not valid UTF-8"));
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_THAT(error_of([&] { write_safetensors((dir / "no/such/dir.st").string(), {}); }),
              HasSubstr("cannot write"));
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 0);  // no temp files left
}

}  // namespace
}  // namespace pixood
