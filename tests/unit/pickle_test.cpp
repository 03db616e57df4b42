// The restricted unpickler on hand-assembled pickles: what it builds, and everything it refuses.
#include "io/pickle.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using ::testing::HasSubstr;
using Kind = PickleValue::Kind;
using namespace std::string_literals;

// Assembles pickle bytes opcode by opcode.
struct P {
  std::string b;
  P& raw(std::string_view s) {
    b += s;
    return *this;
  }
  P& op(unsigned char c) {
    b += static_cast<char>(c);
    return *this;
  }
  P& le(uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b += static_cast<char>((v >> (8 * i)) & 0xff);
    return *this;
  }
  P& proto(int v = 2) { return op(0x80).op(static_cast<unsigned char>(v)); }
  P& str(std::string_view s) { return op('X').le(s.size(), 4).raw(s); }
  P& sstr(std::string_view s) { return op(0x8c).le(s.size(), 1).raw(s); }
  P& k(int v) { return op('K').le(static_cast<uint64_t>(v), 1); }
  P& global(std::string_view module, std::string_view name) {
    return op('c').raw(module).raw("\n").raw(name).raw("\n");
  }
  P& ordered_dict() { return global("collections", "OrderedDict").op(')').op('R'); }
  // _rebuild_tensor_v2(storage, offset, size, stride, False, OrderedDict())
  P& tensor(std::string_view key, std::string_view storage_type, int numel, int offset, std::vector<int> size,
            std::vector<int> stride) {
    global("torch._utils", "_rebuild_tensor_v2").op('(');
    op('(').str("storage").global("torch", storage_type).str(key).str("cpu").k(numel).op('t').op('Q');
    k(offset).op('(');
    for (int s : size) k(s);
    op('t').op('(');
    for (int s : stride) k(s);
    return op('t').op(0x89).ordered_dict().op('t').op('R');
  }
  P& stop() { return op('.'); }
  std::vector<std::byte> bytes() const { return test::to_bytes(b); }
};

PickleValue::Ptr load(const P& p) { return unpickle(p.bytes(), "test.pkl"); }
std::string err(const P& p) {
  return error_of([&] { load(p); });
}

TEST(Pickle, ScalarsAndContainers) {
  P p;
  p.proto().op('}').op('(');
  p.str("none").op('N').str("true").op(0x88).str("false").op(0x89);
  p.str("i1").k(200).str("i2").op('M').le(0xffff, 2).str("i4").op('J').le(static_cast<uint32_t>(-5), 4);
  p.str("long0").op(0x8a).le(0, 1).str("long_neg").op(0x8a).le(1, 1).le(0xff, 1);
  p.str("long_min").op(0x8a).le(8, 1).le(uint64_t{1} << 63, 8).str("long5").op(0x8a).le(5, 1).le(0x7f00000001, 5);
  p.str("float").op('G').raw(std::string("\x3f\xf8\0\0\0\0\0\0", 8));
  p.str("text").str("h\xc3\xa9llo").str("bytes").op('C').le(3, 1).raw(std::string("a\0b", 3));
  p.str("tuple").op('(').k(1).k(2).k(3).op('t').str("tuple1").k(9).op(0x85).str("empty").op(')');
  p.str("list").op(']').op('(').k(4).k(5).op('e').k(6).op('a');
  p.k(7).str("int key");
  p.op('u').stop();
  const auto v = load(p);
  ASSERT_EQ(v->kind, Kind::Dict);
  EXPECT_EQ(v->find("none")->kind, Kind::None);
  EXPECT_TRUE(v->find("true")->b);
  EXPECT_EQ(v->find("false")->kind, Kind::Bool);
  EXPECT_FALSE(v->find("false")->b);
  EXPECT_EQ(v->find("i1")->i, 200);
  EXPECT_EQ(v->find("i2")->i, 65535);
  EXPECT_EQ(v->find("i4")->i, -5);
  EXPECT_EQ(v->find("long0")->i, 0);
  EXPECT_EQ(v->find("long_neg")->i, -1);
  EXPECT_EQ(v->find("long_min")->i, std::numeric_limits<int64_t>::min());
  EXPECT_EQ(v->find("long5")->i, 0x7f00000001);
  EXPECT_EQ(v->find("float")->f, 1.5);
  EXPECT_EQ(v->find("text")->s, "h\xc3\xa9llo");
  EXPECT_EQ(v->find("bytes")->kind, Kind::Bytes);
  EXPECT_EQ(v->find("bytes")->s, std::string("a\0b", 3));
  const auto* t = v->find("tuple");
  ASSERT_EQ(t->kind, Kind::Tuple);
  ASSERT_EQ(t->items.size(), 3u);
  EXPECT_EQ(t->items[2]->i, 3);
  EXPECT_EQ(v->find("tuple1")->items.at(0)->i, 9);
  EXPECT_TRUE(v->find("empty")->items.empty());
  const auto* l = v->find("list");
  ASSERT_EQ(l->kind, Kind::List);
  ASSERT_EQ(l->items.size(), 3u);
  EXPECT_EQ(l->items[2]->i, 6);
  // Insertion order is kept, int keys included.
  ASSERT_EQ(v->entries.size(), 18u);
  EXPECT_EQ(v->entries.front().first->s, "none");
  EXPECT_EQ(v->entries.back().first->kind, Kind::Int);
  EXPECT_EQ(v->entries.back().first->i, 7);
  EXPECT_EQ(v->entries.back().second->s, "int key");
  EXPECT_EQ(v->find("absent"), nullptr);
}

TEST(Pickle, RepeatedKeyKeepsFirstPositionAndLastValue) {
  const auto v = load(P().proto().op('}').op('(').str("a").k(1).str("b").k(2).str("a").k(3).op('u').stop());
  ASSERT_EQ(v->entries.size(), 2u);
  EXPECT_EQ(v->entries[0].first->s, "a");
  EXPECT_EQ(v->entries[0].second->i, 3);
}

TEST(Pickle, MemoSharesObjectsAndSeesLaterMutation) {
  P p;
  p.proto().op('}').op('q').le(0, 1);              // d = {}, memoized while still empty
  p.op('h').le(0, 1).str("k").k(5).op('s');        // d["k"] = 5 through the memo's reference
  p.op(0x86);                                      // (d, d)
  p.op(']').op('r').le(70000, 4);                  // a list under a 4-byte memo key
  p.op('j').le(70000, 4).k(1).op('a');             // appended to through the memo
  p.op(0x87).stop();                               // ((d, d), list, list)
  const auto v = load(p);
  ASSERT_EQ(v->kind, Kind::Tuple);
  ASSERT_EQ(v->items.size(), 3u);
  const auto& pair = v->items[0];
  ASSERT_EQ(pair->items.size(), 2u);
  EXPECT_EQ(pair->items[0]->find("k")->i, 5);
  EXPECT_EQ(pair->items[0].get(), pair->items[1].get());  // one shared value, not copies
  ASSERT_EQ(v->items[1]->items.size(), 1u);
  EXPECT_EQ(v->items[1].get(), v->items[2].get());
}

TEST(Pickle, Protocol4FramesMemoizeAndStackGlobal) {
  P body;
  body.op(0x8c).le(11, 1).raw("collections").op(0x94).sstr("OrderedDict").op(0x94).op(0x93).op(0x94);
  body.op(')').op('R').op(0x94).sstr("x").op(0x94).op('h').le(1, 1).op('s').stop();
  P p;
  p.proto(4).op(0x95).le(body.b.size(), 8).raw(body.b);
  const auto v = load(p);
  ASSERT_EQ(v->kind, Kind::Dict);
  EXPECT_EQ(v->find("x")->s, "OrderedDict");  // memo 1: the second string MEMOIZE stored
}

TEST(Pickle, TensorReferences) {
  P p;
  p.proto().op('}').op('(');
  p.str("plain").tensor("0", "HalfStorage", 12, 2, {2, 3}, {1, 2});
  p.str("param").global("torch._utils", "_rebuild_parameter").op('(').tensor("1", "LongStorage", 4, 0, {4}, {1});
  p.op(0x88).ordered_dict().op('t').op('R');
  p.str("with_state").global("torch._utils", "_rebuild_parameter_with_state").op('(');
  p.tensor("2", "BoolStorage", 1, 0, {}, {}).op(0x89).ordered_dict().op('N').op('t').op('R');
  p.str("device").global("torch", "device").str("cuda").k(1).op(0x86).op('R');
  p.op('u').stop();
  const auto v = load(p);
  const TensorRef& t = v->find("plain")->tensor;
  EXPECT_EQ(v->find("plain")->kind, Kind::Tensor);
  EXPECT_EQ(t.storage_key, "0");
  EXPECT_EQ(t.dtype, DType::F16);
  EXPECT_EQ(t.location, "cpu");
  EXPECT_EQ(t.storage_numel, 12);
  EXPECT_EQ(t.storage_offset, 2);
  EXPECT_EQ(t.size, (Shape{2, 3}));
  EXPECT_EQ(t.stride, (std::vector<int64_t>{1, 2}));
  EXPECT_EQ(v->find("param")->kind, Kind::Tensor);
  EXPECT_EQ(v->find("param")->tensor.dtype, DType::I64);
  EXPECT_EQ(v->find("with_state")->tensor.dtype, DType::Bool);
  EXPECT_TRUE(v->find("with_state")->tensor.size.empty());
  EXPECT_EQ(v->find("device")->s, "cuda:1");
}

TEST(Pickle, StorageTypesMapToDtypes) {
  const std::pair<const char*, DType> types[] = {
      {"DoubleStorage", DType::F64}, {"FloatStorage", DType::F32}, {"HalfStorage", DType::F16},
      {"BFloat16Storage", DType::BF16}, {"LongStorage", DType::I64}, {"IntStorage", DType::I32},
      {"ShortStorage", DType::I16}, {"CharStorage", DType::I8}, {"ByteStorage", DType::U8},
      {"BoolStorage", DType::Bool}};
  for (const auto& [name, dtype] : types) {
    EXPECT_EQ(load(P().proto().tensor("k", name, 1, 0, {1}, {1}).stop())->tensor.dtype, dtype) << name;
  }
}

TEST(Pickle, BuildOnlyOnOrderedDict) {
  // A state_dict's `_metadata` arrives as BUILD state; it is accepted and dropped.
  P ok;
  ok.proto().ordered_dict().str("w").k(1).op('s').op('}').str("_metadata").ordered_dict().op('s').op('b').stop();
  EXPECT_EQ(load(ok)->find("w")->i, 1);
  EXPECT_EQ(load(P().proto().ordered_dict().op('N').op('b').stop())->kind, Kind::Dict);
  EXPECT_THAT(err(P().proto().op('}').op('N').op('b').stop()), HasSubstr("BUILD on a dict; only an OrderedDict"));
  EXPECT_THAT(err(P().proto().op(']').op('N').op('b').stop()), HasSubstr("BUILD on a list"));
  EXPECT_THAT(err(P().proto().ordered_dict().op(']').op('b').stop()), HasSubstr("BUILD state is a list"));
}

TEST(Pickle, RefusesForeignGlobalsByName) {
  const auto call = [](P p) { return p.str("echo pwned").op(0x85).op('R').stop(); };
  std::string msg = err(call(P().proto().global("os", "system")));
  EXPECT_THAT(msg, HasSubstr("refusing global 'os.system'"));
  EXPECT_THAT(msg, HasSubstr("test.pkl"));
  EXPECT_THAT(msg, HasSubstr("GLOBAL at byte 2"));
  EXPECT_THAT(err(call(P().proto(4).sstr("builtins").sstr("eval").op(0x93))), HasSubstr("'builtins.eval'"));
  EXPECT_THAT(err(call(P().proto().global("posix", "system"))), HasSubstr("'posix.system'"));
  EXPECT_THAT(err(call(P().proto().global("torch._utils", "_rebuild_tensor"))),
              HasSubstr("'torch._utils._rebuild_tensor'"));
  EXPECT_THAT(err(call(P().proto().global("numpy.core.multiarray", "scalar"))),
              HasSubstr("'numpy.core.multiarray.scalar'"));
  EXPECT_THAT(err(call(P().proto().global("torch", "UntypedStorage"))), HasSubstr("'torch.UntypedStorage'"));
  EXPECT_THAT(err(call(P().proto().global("__builtin__\x01", "getattr"))), HasSubstr("'__builtin__\\x01.getattr'"));
}

TEST(Pickle, RefusesOpcodesOutsideTheSet) {
  const std::pair<std::string, const char*> cases[] = {
      {"(X\x04\0\0\0echoios\nsystem\n."s, "INST"}, {"(cos\nsystem\no."s, "GLOBAL"}, {"(o."s, "OBJ"},
      {"K\x01\x81."s, "NEWOBJ"},  {"K\x01K\x02\x92."s, "NEWOBJ_EX"}, {"\x82\x01."s, "EXT1"}, {"\x83\x01\x00."s, "EXT2"},
      {"P0\n."s, "PERSID"},       {"S'x'\n."s, "STRING"},   {"T\x01\0\0\0x."s, "BINSTRING"}, {"U\x01x."s, "SHORT_BINSTRING"},
      {"Vx\n."s, "UNICODE"},      {"I1\n."s, "INT"},        {"L1L\n."s, "LONG"},        {"F1.0\n."s, "FLOAT"},
      {"N0."s, "POP"},            {"(1."s, "POP_MARK"},     {"N2."s, "DUP"},            {"\x8f."s, "EMPTY_SET"},
      {"(\x91."s, "FROZENSET"},   {"\x8b\x01\0\0\0\x01."s, "LONG4"}, {"(d."s, "DICT"},   {"(l."s, "LIST"},
      {"g0\n."s, "GET"},          {"Np0\n."s, "PUT"},       {"\x96\0\0\0\0\0\0\0\0."s, "BYTEARRAY8"},
      {"\x97."s, "NEXT_BUFFER"},  {"N\x98."s, "READONLY_BUFFER"}, {"\xff."s, "not a pickle opcode"}};
  for (const auto& [body, name] : cases) {
    const std::string msg = err(P().proto().raw(body));
    EXPECT_THAT(msg, HasSubstr(name)) << body;
    if (std::string_view(name) != "GLOBAL") {
      EXPECT_THAT(msg, HasSubstr("opcode not allowed")) << body;
    }
  }
}

TEST(Pickle, RejectsMalformedPickles) {
  const std::pair<P, const char*> cases[] = {
      {P(), "empty"},
      {P().op('N').stop(), "does not start with PROTO"},
      {P().proto(1).op('N').stop(), "protocol 1 is not supported"},
      {P().proto(6).op('N').stop(), "protocol 6 is not supported"},
      {P().proto().op('N'), "no STOP"},
      {P().proto().op('X').le(0xffffffff, 4).raw("abc"), "truncated: 4294967295 more bytes needed"},
      {P().proto().op(0x8d).le(uint64_t{1} << 63, 8), "truncated"},
      {P().proto().op('J').le(1, 2), "truncated"},
      {P().proto().op(0x95).le(1000, 8).op('N').stop(), "frame of 1000 bytes"},
      {P().proto().op('c').raw("os"), "GLOBAL name without a newline"},
      {P().proto().stop(), "0 values on the stack at STOP"},
      {P().proto().op('N').op('N').stop(), "2 values on the stack at STOP"},
      {P().proto().op('N').stop().op('N'), "1 bytes after STOP"},
      {P().proto().op('(').op('N').stop(), "MARK left open"},
      {P().proto().op('a').stop(), "stack underflow"},
      {P().proto().op(']').op('(').op('a').stop(), "stack underflow"},
      {P().proto().op('t').stop(), "no MARK"},
      {P().proto().op('h').le(3, 1).stop(), "memo entry 3 was never stored"},
      {P().proto().op('q').le(0, 1).stop(), "stack underflow"},
      {P().proto().op('}').op('(').k(1).op('u').stop(), "odd number (1)"},
      {P().proto().op('}').k(1).op('a').stop(), "APPEND to a dict"},
      {P().proto().op(']').k(1).k(2).op('s').stop(), "SETITEM on a list"},
      {P().proto().op('}').op('G').raw(std::string(8, '\0')).k(1).op('s').stop(), "dict key is a float"},
      {P().proto().op('}').op(')').k(1).op('s').stop(), "dict key is a tuple"},
      {P().proto().op('}').op(0x88).k(1).op('s').stop(), "dict key is a bool"},
      {P().proto().str("\xc3\x28").stop(), "not valid UTF-8"},
      {P().proto().str("\xed\xa0\x80").stop(), "not valid UTF-8"},
      {P().proto().op(0x8a).le(9, 1).raw(std::string(9, '\x01')).stop(), "9 bytes does not fit"},
      {P().proto().k(1).op(')').op('R').stop(), "REDUCE calls an int"},
      {P().proto().global("collections", "OrderedDict").k(1).op('R').stop(), "REDUCE arguments are an int"},
      {P().proto().global("collections", "OrderedDict").k(1).op(0x85).op('R').stop(), "called with 1 arguments"},
      {P().proto().global("torch", "FloatStorage").op(')').op('R').stop(), "torch.FloatStorage cannot be called"},
      {P().proto().global("torch", "device").op(')').op('R').stop(), "torch.device wants"},
      {P().proto().k(1).op('Q').stop(), "persistent id is an int"},
      {P().proto().str("storage").op(0x85).op('Q').stop(), "unknown persistent id form"},
      {P().proto().op('(').str("module").global("torch", "FloatStorage").str("0").str("cpu").k(1).op('t').op('Q').stop(),
       "unknown persistent id form"},
      {P().proto().op('(').str("storage").k(1).str("0").str("cpu").k(1).op('t').op('Q').stop(),
       "not a torch storage type"},
      {P().proto().op('(').str("storage").global("torch", "FloatStorage").k(0).str("cpu").k(1).op('t').op('Q').stop(),
       "str key"},
      {P().proto().op('(').str("storage").global("torch", "FloatStorage").str("0").str("cpu").k(1).op('t').op('Q').stop(),
       "bare storage"},
      {P().proto().global("collections", "OrderedDict").stop(), "the global 'collections.OrderedDict' itself"},
      {P().proto().global("torch._utils", "_rebuild_tensor_v2").k(1).op(0x85).op('R').stop(), "6 or 7 arguments"},
      {P().proto().global("torch._utils", "_rebuild_tensor_v2").op('(').k(1).k(0).op(')').op(')').op(0x89).op('}').op('t').op('R').stop(),
       "wants a storage"},
      {P().proto().global("torch._utils", "_rebuild_parameter").op('(').k(1).op(0x89).op('}').op('t').op('R').stop(),
       "_rebuild_parameter wants"},
  };
  for (const auto& [p, expected] : cases) {
    const std::string msg = err(p);
    EXPECT_THAT(msg, HasSubstr(expected)) << p.b;
    EXPECT_THAT(msg, HasSubstr("test.pkl")) << p.b;
  }
}

// A tensor whose size/stride/hooks are replaced by `tail` (what follows the storage in the argument tuple).
P tensor_with(const std::string& tail) {
  P p;
  p.proto().global("torch._utils", "_rebuild_tensor_v2").op('(');
  p.op('(').str("storage").global("torch", "FloatStorage").str("0").str("cpu").k(4).op('t').op('Q');
  return p.raw(tail).op('t').op('R').stop();
}

TEST(Pickle, ValidatesTensorArguments) {
  const std::string hooks = P().global("collections", "OrderedDict").op(')').op('R').b;
  EXPECT_EQ(load(tensor_with("K\x01(K\x02t(K\x01t\x89"s + hooks + "N"s))->tensor.storage_offset, 1);
  EXPECT_EQ(load(tensor_with("K\x01(K\x02t(K\x01t\x89"s + hooks + "}"s))->tensor.size, (Shape{2}));
  EXPECT_THAT(err(tensor_with("J\xff\xff\xff\xff(K\x02t(K\x01t\x89"s + hooks)), HasSubstr("storage offset"));
  EXPECT_THAT(err(tensor_with("K\x00(J\xff\xff\xff\xfft(K\x01t\x89"s + hooks)),
              HasSubstr("tensor size holds an int that is not a non-negative int"));
  EXPECT_THAT(err(tensor_with("K\x00(K\x02t(K\x01K\x01t\x89"s + hooks)), HasSubstr("size has 1 dims but stride 2"));
  EXPECT_THAT(err(tensor_with("K\x00(K\x02t]\x89"s + hooks)), HasSubstr("tensor stride is a list, not a tuple"));
  EXPECT_THAT(err(tensor_with("K\x00(K\x02t(K\x01tK\x00"s + hooks)), HasSubstr("requires_grad"));
  EXPECT_THAT(err(tensor_with("K\x00(K\x02t(K\x01t\x89}X\x01\0\0\0hK\x01s"s)), HasSubstr("backward hooks"));
  EXPECT_THAT(err(tensor_with("K\x00(K\x02t(K\x01t\x89"s + hooks + "K\x01"s)), HasSubstr("metadata is not a dict"));
}

TEST(Pickle, BoundsWhatAnOpcodeMayCopy) {
  P args;
  args.proto().global("collections", "OrderedDict").op('(');
  for (int i = 0; i < 8; ++i) args.op('N');
  EXPECT_THAT(err(args.op('t').op('R').stop()), HasSubstr("collections.OrderedDict called with 8 arguments"));
  std::string dims = "(";
  for (int i = 0; i < 65; ++i) dims += "K\x01";
  EXPECT_THAT(err(tensor_with("K\x00"s + dims + "t" + dims + "t\x89" + P().ordered_dict().b)),
              HasSubstr("tensor size has 65 dims (the limit is 64 dimensions; set PIXOOD_MAX_RANK to raise it)"));
  P key;
  key.proto().op('(').str("storage").global("torch", "FloatStorage").str(std::string(300, '7')).str("cpu").k(1);
  EXPECT_THAT(err(key.op('t').op('Q').stop()), HasSubstr("storage key or location longer than 256 bytes"));
}

TEST(Pickle, RefusesCyclesAndDeepNesting) {
  EXPECT_THAT(err(P().proto().op(']').op('q').le(0, 1).op('h').le(0, 1).op('a').stop()), HasSubstr("recursive"));
  EXPECT_THAT(err(P().proto().op('}').op('q').le(0, 1).str("me").op('h').le(0, 1).op('s').stop()),
              HasSubstr("recursive"));
  P deep;
  deep.proto();
  for (int i = 0; i < 70; ++i) deep.op(']');
  for (int i = 0; i < 69; ++i) deep.op('a');
  EXPECT_THAT(err(deep.stop()), HasSubstr("deeper than 64"));
  P ok;
  ok.proto();
  for (int i = 0; i < 60; ++i) ok.op(']');
  for (int i = 0; i < 59; ++i) ok.op('a');
  EXPECT_EQ(load(ok.stop())->kind, Kind::List);
}

}  // namespace
}  // namespace pixood
