// PyTorch checkpoints written by real torch.save: values, layouts, wrappers, and refusals of bad or hostile files.
#include "io/pth.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using test::io_expected;
using test::io_fixture;
using ::testing::HasSubstr;

void expect_matches(const TensorMap& got, const nlohmann::json& exp) {
  ASSERT_EQ(got.size(), exp.size());
  for (const auto& [key, spec] : exp.items()) {
    ASSERT_TRUE(got.count(key)) << key;
    test::expect_tensor(got.at(key), spec, key);
  }
}

std::string pth_error(const std::string& name) {
  return error_of([&] { read_pth(io_fixture(name)); });
}

TEST(Pth, StateDictMatchesWhatTorchSaved) {
  const TensorMap m = read_pth(io_fixture("state_dict.pth"));
  expect_matches(m, io_expected().at("state_dict.pth"));
}

TEST(Pth, ContiguousViewsBorrowTheirStorageAndStridedOnesAreCopied) {
  const TensorMap m = read_pth(io_fixture("state_dict.pth"));
  const Tensor& head = m.at("shared.head");
  const Tensor& tail = m.at("shared.tail");
  // Both view one storage: tail starts 4 floats after head.
  EXPECT_EQ(static_cast<const float*>(tail.data()) - static_cast<const float*>(head.data()), 4);
  EXPECT_THROW(const_cast<Tensor&>(head).mutable_data(), Error);
  EXPECT_EQ(m.at("tied").data(), m.at("proj.weight").data());
  EXPECT_NO_THROW(const_cast<Tensor&>(m.at("strided.transposed")).mutable_data());  // an owned copy
  EXPECT_EQ(m.at("strided.columns").shape(), (Shape{4, 3}));
}

TEST(Pth, TensorsOutliveTheMap) {
  Tensor keep;
  {
    TensorMap m = read_pth(io_fixture("state_dict.pth"));
    keep = m.at("shared.tail");
  }
  test::expect_tensor(keep, io_expected().at("state_dict.pth").at("shared.tail"), "shared.tail");
}

TEST(Pth, UnwrapsModelAndTeacherEntries) {
  expect_matches(read_pth(io_fixture("nested_model.pth")), io_expected().at("nested_model.pth"));
  expect_matches(read_pth(io_fixture("teacher_proto4.pth")), io_expected().at("teacher_proto4.pth"));
}

TEST(Pth, ReadsDeflatedArchives) {
  expect_matches(read_pth(io_fixture("deflated.pth")), io_expected().at("small_sd"));
}

TEST(Pth, ParsesFromMemory) {
  const auto bytes = test::file_bytes(io_fixture("state_dict.pth"));
  TensorMap m = parse_pth(bytes, "in-memory");
  expect_matches(m, io_expected().at("state_dict.pth"));
}

TEST(Pth, ExpandedViewsAreMaterialisedWithinABudget) {
  const TensorMap m = read_pth(io_fixture("expanded.pth"));
  expect_matches(m, io_expected().at("expanded.pth"));
  EXPECT_THAT(pth_error("expansion_bomb.pth"), HasSubstr("tensor 'huge' (size [2147483647], stride [0]) would expand "
                                                         "to 8589934588 bytes"));
}

TEST(Pth, NonTensorEntryIsNamed) {
  const std::string msg = pth_error("not_tensor.pth");
  EXPECT_THAT(msg, HasSubstr("not_tensor.pth"));
  EXPECT_THAT(msg, HasSubstr("entry 'step' is an int, not a tensor"));
}

TEST(Pth, LegacyFormatAsksForAResave) {
  const std::string msg = pth_error("legacy.pth");
  EXPECT_THAT(msg, HasSubstr("legacy (pre-1.6)"));
  EXPECT_THAT(msg, HasSubstr("re-save it"));
}

TEST(Pth, RefusesMaliciousPickles) {
  std::string msg = pth_error("evil_os_system.pth");
  EXPECT_THAT(msg, HasSubstr("refusing global 'os.system'"));
  EXPECT_THAT(msg, HasSubstr("evil_os_system.pth"));
  msg = pth_error("evil_eval.pth");
  EXPECT_THAT(msg, HasSubstr("refusing global 'builtins.eval'"));
  EXPECT_THAT(msg, HasSubstr("STACK_GLOBAL"));
  msg = pth_error("evil_opcode.pth");
  EXPECT_THAT(msg, HasSubstr("INST"));
  EXPECT_THAT(msg, HasSubstr("opcode not allowed"));
}

TEST(Pth, RefusesBrokenArchives) {
  EXPECT_THAT(pth_error("missing_storage.pth"), HasSubstr("needs storage '1', but the archive has no 'archive/data/1'"));
  EXPECT_THAT(pth_error("short_storage.pth"),
              HasSubstr("storage '0' should hold 6 F32 elements (24 bytes) but has 20 bytes"));
  EXPECT_THAT(pth_error("view_out_of_bounds.pth"), HasSubstr("reaches element 10 of storage '0', which holds 6"));
  EXPECT_THAT(pth_error("big_endian.pth"), HasSubstr("byte order 'big'"));
  EXPECT_THAT(pth_error("torchscript.pth"), HasSubstr("TorchScript"));
  EXPECT_THAT(pth_error("bad_crc.pth"), HasSubstr("cannot read entry 'archive/data/0'"));
  EXPECT_THAT(pth_error("plain.zip"), HasSubstr("no <archive>/data.pkl entry"));
}

TEST(Pth, RefusesOtherFormats) {
  EXPECT_THAT(pth_error("python_written.safetensors"), HasSubstr("is not a PyTorch zip checkpoint"));
  EXPECT_THAT(pth_error("python_written.safetensors"), HasSubstr("safetensors"));
  EXPECT_THAT(pth_error("f4.npy"), HasSubstr("NumPy"));
  EXPECT_THAT(pth_error("does_not_exist.pth"), HasSubstr("no such file"));
}

TEST(Pth, TruncatedArchivesFailCleanly) {
  const auto bytes = test::file_bytes(io_fixture("state_dict.pth"));
  for (size_t n : {size_t{4}, size_t{100}, bytes.size() / 2, bytes.size() - 30, bytes.size() - 1}) {
    const std::span<const std::byte> cut(bytes.data(), n);
    EXPECT_THAT(error_of([&] { parse_pth(cut, "cut.pth"); }), HasSubstr("cut.pth")) << n;
  }
}

TEST(Pth, CorruptedPickleBytesNeverCrash) {
  // Flip each byte of a small checkpoint in turn: every result is a value or a pixood::Error.
  const auto good = test::file_bytes(io_fixture("deflated.pth"));
  int errors = 0;
  for (size_t i = 0; i < good.size(); ++i) {
    auto bytes = good;
    bytes[i] ^= std::byte{0x5a};
    try {
      parse_pth(bytes, "flip.pth");
    } catch (const Error& e) {
      EXPECT_THAT(std::string(e.what()), HasSubstr("flip.pth")) << i;
      ++errors;
    }
  }
  EXPECT_GT(errors, 0);
}

}  // namespace
}  // namespace pixood
