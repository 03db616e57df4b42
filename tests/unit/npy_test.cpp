// .npy files from NumPy: every dtype, format versions, byte-identical writing, and malformed headers.
#include "io/npy.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using test::io_expected;
using test::io_fixture;
using ::testing::HasSubstr;

const char* const kNumpyWritten[] = {"f8", "f4", "f2", "i8", "i4", "i2", "i1", "u1", "u2", "b1", "scalar", "empty",
                                     "rank4"};

// magic + version + header length + header text (padded by the caller or not) + data bytes.
std::vector<std::byte> make_npy(const std::string& header, size_t data_bytes, int major = 1) {
  std::string s = std::string("\x93NUMPY", 6) + static_cast<char>(major) + '\0';
  const size_t n = header.size();
  for (int i = 0; i < (major == 1 ? 2 : 4); ++i) s += static_cast<char>((n >> (8 * i)) & 0xff);
  s += header;
  s.append(data_bytes, '\x01');
  return test::to_bytes(s);
}

std::string npy_error(const std::string& header, size_t data_bytes, int major = 1) {
  const auto bytes = make_npy(header, data_bytes, major);
  return error_of([&] { parse_npy(bytes, nullptr, "mem.npy"); });
}

TEST(Npy, ReadsEveryDtypeNumpyWrote) {
  for (const char* name : kNumpyWritten) {
    const std::string file = std::string(name) + ".npy";
    test::expect_tensor(read_npy(io_fixture(file)), io_expected().at(file), file);
  }
}

TEST(Npy, ReadsFormatVersions2And3) {
  for (const char* file : {"v2.npy", "v3.npy"}) test::expect_tensor(read_npy(io_fixture(file)), io_expected().at(file), file);
}

TEST(Npy, BorrowsTheMappedFile) {
  const Tensor t = read_npy(io_fixture("f8.npy"));
  EXPECT_THROW(const_cast<Tensor&>(t).mutable_data(), Error);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(t.data()) % 8, 0u);
}

TEST(Npy, WriterMatchesNumpyByteForByte) {
  test::TempDir dir;
  for (const char* name : kNumpyWritten) {
    const std::string file = std::string(name) + ".npy";
    const std::string out = (dir / file).string();
    write_npy(out, test::tensor_from_spec(io_expected().at(file)));
    EXPECT_EQ(test::file_bytes(out), test::file_bytes(io_fixture(file))) << file;
  }
}

TEST(Npy, WritesVersion2WhenTheHeaderNeedsIt) {
  test::TempDir dir;
  const std::string path = (dir / "wide.npy").string();
  const Tensor t = Tensor::zeros(DType::U16, Shape(30000, 1));
  write_npy(path, t);
  const auto raw = test::file_bytes(path);
  EXPECT_EQ(static_cast<int>(raw[6]), 2);
  EXPECT_EQ((raw.size() - t.nbytes()) % 64, 0u);
  // 30000 dimensions is over the rank limit (NumPy itself allows 64); raised, it reads back.
  EXPECT_THROW(read_npy(path), Error);
  ::setenv("PIXOOD_MAX_RANK", "30000", 1);
  const Tensor back = read_npy(path);
  ::unsetenv("PIXOOD_MAX_RANK");
  EXPECT_EQ(back.shape().size(), 30000u);
  EXPECT_EQ(back.dtype(), DType::U16);
}

TEST(Npy, RoundTripsUnalignedOffsetsByCopying) {
  // A 16-byte-aligned header (old NumPy) puts f8 data at offset 24 within a buffer that starts 4 bytes off.
  std::string h = "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }";
  while ((10 + h.size() + 1) % 16 != 0) h += ' ';
  h += '\n';
  auto bytes = make_npy(h, 0);
  const double vals[2] = {0.25, -8.0};
  std::vector<std::byte> buf(4);
  buf.insert(buf.end(), bytes.begin(), bytes.end());
  buf.resize(buf.size() + 16);
  std::memcpy(buf.data() + 4 + bytes.size(), vals, 16);
  const Tensor t = parse_npy(std::span(buf).subspan(4), nullptr, "mem");
  EXPECT_EQ(reinterpret_cast<uintptr_t>(t.data()) % 8, 0u);
  EXPECT_EQ(t.data_as<double>()[1], -8.0);
}

TEST(Npy, RefusesUnsupportedLayouts) {
  EXPECT_THAT(error_of([] { read_npy(io_fixture("fortran.npy")); }), HasSubstr("fortran_order is True"));
  EXPECT_THAT(error_of([] { read_npy(io_fixture("big_endian.npy")); }), HasSubstr("big-endian data (dtype '>f4')"));
  EXPECT_THAT(error_of([] { read_npy(io_fixture("object.npy")); }), HasSubstr("object arrays"));
  EXPECT_THAT(error_of([] { read_npy(io_fixture("object.npy")); }), HasSubstr("object.npy"));
}

TEST(Npy, RejectsMalformedFiles) {
  const std::string ok = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }   \n";
  EXPECT_EQ(parse_npy(make_npy(ok, 8), nullptr, "m").numel(), 2);
  EXPECT_THAT(error_of([] { parse_npy(test::to_bytes("\x93NUMPX\x01\0"), nullptr, "m.npy"); }), HasSubstr("no \\x93NUMPY"));
  EXPECT_THAT(npy_error(ok, 8, 4), HasSubstr("format version 4.0"));
  auto past = make_npy(ok, 8);
  past[8] = std::byte{0xff};
  EXPECT_THAT(error_of([&] { parse_npy(past, nullptr, "m.npy"); }), HasSubstr("runs past the end"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", 8), HasSubstr("newline"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'x\xc3\xa9': 1}\n", 8),
              HasSubstr("non-ASCII"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'x\xff': 1}\n", 8, 3),
              HasSubstr("not valid UTF-8"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'shape': (2,), }\n", 8), HasSubstr("lacks one of"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'extra': 1}\n", 8),
              HasSubstr("unexpected key 'extra'"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'descr': '<f4', 'fortran_order': False, 'shape': (2,)}\n", 8),
              HasSubstr("repeats the key 'descr'"));
  EXPECT_THAT(npy_error("{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2,)}\n", 8),
              HasSubstr("structured dtypes"));
  EXPECT_THAT(npy_error("{'descr': '<u4', 'fortran_order': False, 'shape': (2,)}\n", 8),
              HasSubstr("unsupported dtype '<u4'"));
  EXPECT_THAT(npy_error("{'descr': '<c8', 'fortran_order': False, 'shape': (1,)}\n", 8),
              HasSubstr("unsupported dtype '<c8'"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2, -1)}\n", 8),
              HasSubstr("non-negative integer in the shape"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': false, 'shape': (2,)}\n", 8),
              HasSubstr("expected True or False"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2 3)}\n", 8),
              HasSubstr("expected ',' or ')'"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999999999,)}\n", 8),
              HasSubstr("too large"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296)}\n", 8),
              HasSubstr("overflows"));
  EXPECT_THAT(npy_error("{'descr': '<f\\x34', 'fortran_order': False, 'shape': (2,)}\n", 8), HasSubstr("escapes"));
  EXPECT_THAT(npy_error("{'descr': '<f4, 'fortran_order': False, 'shape': (2,)}\n", 8), HasSubstr("malformed"));
  EXPECT_THAT(npy_error("{'descr': '<f4', 'fortran_order': False, 'shape': (2,)} x\n", 8),
              HasSubstr("text after the closing"));
  EXPECT_THAT(npy_error(ok, 7), HasSubstr("truncated data: <f4 [2] needs 8 bytes, the file holds 7"));
  EXPECT_THAT(npy_error(ok, 9), HasSubstr("1 bytes after the array data"));
}

TEST(Npy, AcceptsPython2LongsAndOneByteOrders) {
  const Tensor t = parse_npy(make_npy("{'descr': '<u1', 'fortran_order': False, 'shape': (2L, 3L), }\n", 6), nullptr, "m");
  EXPECT_EQ(t.shape(), (Shape{2, 3}));
  EXPECT_EQ(t.dtype(), DType::U8);
  EXPECT_EQ(parse_npy(make_npy("{\"descr\": \"=f4\", \"fortran_order\": False, \"shape\": ()}\n", 4), nullptr, "m").dtype(),
            DType::F32);
}

TEST(Npy, WriterRefusesBf16AndEmptyTensors) {
  test::TempDir dir;
  EXPECT_THAT(error_of([&] { write_npy((dir / "b.npy").string(), Tensor::zeros(DType::BF16, {2})); }),
              HasSubstr("NumPy has no dtype for BF16"));
  EXPECT_THAT(error_of([&] { write_npy((dir / "e.npy").string(), Tensor()); }), HasSubstr("holds no data"));
}

}  // namespace
}  // namespace pixood
