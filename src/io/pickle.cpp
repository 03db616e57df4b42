// Restricted unpickler: a pickle stack machine over an arena of inert objects, converted to PickleValues at STOP.
#include "io/pickle.h"

#include <bit>
#include <cstring>
#include <unordered_map>

#include "core/check.h"
#include "core/limits.h"
#include "io/text_util.h"

namespace pixood {

namespace {

// Nesting of the result; a checkpoint needs about 4. Bounds the recursion when converting and destroying values.
constexpr int kMaxDepth = 64;
// Every opcode adds at most one object, stack slot or memo entry, so those grow linearly with the input. Values an
// opcode copies out of a memoized object are bounded too, so that re-fetching one object cannot make work quadratic:
constexpr size_t kMaxCallArgs = 7;      // _rebuild_tensor_v2 takes the most
constexpr size_t kMaxShortText = 256;   // storage keys ("0", "17"), locations ("cuda:0"), device names

enum class K : uint8_t { None, Bool, Int, Float, Str, Bytes, Tuple, List, Dict, Tensor, Storage, Global };
enum class G : uint8_t { OrderedDict, RebuildTensorV2, RebuildParameter, RebuildParameterWithState, Storage, Device };

struct Global {
  const char* module;
  const char* name;
  G kind;
  DType dtype;  // for the storage types
};

constexpr Global kGlobals[] = {
    {"collections", "OrderedDict", G::OrderedDict, DType::F32},
    {"torch._utils", "_rebuild_tensor_v2", G::RebuildTensorV2, DType::F32},
    {"torch._utils", "_rebuild_parameter", G::RebuildParameter, DType::F32},
    {"torch._utils", "_rebuild_parameter_with_state", G::RebuildParameterWithState, DType::F32},
    {"torch", "device", G::Device, DType::F32},
    {"torch", "DoubleStorage", G::Storage, DType::F64},
    {"torch", "FloatStorage", G::Storage, DType::F32},
    {"torch", "HalfStorage", G::Storage, DType::F16},
    {"torch", "BFloat16Storage", G::Storage, DType::BF16},
    {"torch", "LongStorage", G::Storage, DType::I64},
    {"torch", "IntStorage", G::Storage, DType::I32},
    {"torch", "ShortStorage", G::Storage, DType::I16},
    {"torch", "CharStorage", G::Storage, DType::I8},
    {"torch", "ByteStorage", G::Storage, DType::U8},
    {"torch", "BoolStorage", G::Storage, DType::Bool},
};

struct OpName {
  uint8_t code;
  const char* name;
};

// Every opcode of protocols 0-5, so that refusals can name what they refuse.
constexpr OpName kOpNames[] = {
    {'(', "MARK"},          {'.', "STOP"},         {'0', "POP"},          {'1', "POP_MARK"},
    {'2', "DUP"},           {'F', "FLOAT"},        {'I', "INT"},          {'J', "BININT"},
    {'K', "BININT1"},       {'L', "LONG"},         {'M', "BININT2"},      {'N', "NONE"},
    {'P', "PERSID"},        {'Q', "BINPERSID"},    {'R', "REDUCE"},       {'S', "STRING"},
    {'T', "BINSTRING"},     {'U', "SHORT_BINSTRING"}, {'V', "UNICODE"},   {'X', "BINUNICODE"},
    {'a', "APPEND"},        {'b', "BUILD"},        {'c', "GLOBAL"},       {'d', "DICT"},
    {'}', "EMPTY_DICT"},    {'e', "APPENDS"},      {'g', "GET"},          {'h', "BINGET"},
    {'i', "INST"},          {'j', "LONG_BINGET"},  {'l', "LIST"},         {']', "EMPTY_LIST"},
    {'o', "OBJ"},           {'p', "PUT"},          {'q', "BINPUT"},       {'r', "LONG_BINPUT"},
    {'s', "SETITEM"},       {'t', "TUPLE"},        {')', "EMPTY_TUPLE"},  {'u', "SETITEMS"},
    {'G', "BINFLOAT"},      {'B', "BINBYTES"},     {'C', "SHORT_BINBYTES"}, {0x80, "PROTO"},
    {0x81, "NEWOBJ"},       {0x82, "EXT1"},        {0x83, "EXT2"},        {0x84, "EXT4"},
    {0x85, "TUPLE1"},       {0x86, "TUPLE2"},      {0x87, "TUPLE3"},      {0x88, "NEWTRUE"},
    {0x89, "NEWFALSE"},     {0x8a, "LONG1"},       {0x8b, "LONG4"},       {0x8c, "SHORT_BINUNICODE"},
    {0x8d, "BINUNICODE8"},  {0x8e, "BINBYTES8"},   {0x8f, "EMPTY_SET"},   {0x90, "ADDITEMS"},
    {0x91, "FROZENSET"},    {0x92, "NEWOBJ_EX"},   {0x93, "STACK_GLOBAL"}, {0x94, "MEMOIZE"},
    {0x95, "FRAME"},        {0x96, "BYTEARRAY8"},  {0x97, "NEXT_BUFFER"}, {0x98, "READONLY_BUFFER"},
};

std::string op_name(uint8_t code) {
  for (const OpName& o : kOpNames) {
    if (o.code == code) return fmt::format("0x{:02x} {}", code, o.name);
  }
  return fmt::format("0x{:02x} (not a pickle opcode)", code);
}

// A stack slot: scalars inline, everything else an index into the arena.
struct Val {
  K kind = K::None;
  int64_t i = 0;     // Bool (0/1), Int
  double f = 0;      // Float
  uint32_t obj = 0;  // the other kinds
};

struct DictData {
  std::vector<std::pair<Val, Val>> entries;
  std::unordered_map<uint32_t, size_t> str_pos;  // interned string id -> entry
  std::unordered_map<int64_t, size_t> int_pos;
  bool ordered = false;  // built by collections.OrderedDict, so BUILD may give it (ignored) attributes
};

struct Obj {
  K kind = K::None;
  uint32_t str = 0;  // Str: interned id
  std::string bytes;
  std::vector<Val> items;  // Tuple, List
  std::unique_ptr<DictData> dict;
  std::unique_ptr<TensorRef> tensor;  // Tensor; for Storage only key, dtype, location and numel are set
  const Global* global = nullptr;
};

class Unpickler {
 public:
  Unpickler(std::span<const std::byte> data, const std::string& name) : data_(data), name_(name) {}
  PickleValue::Ptr run();

 private:
  template <class... A>
  [[noreturn]] void bad(fmt::format_string<A...> f, A&&... args) const {
    fail("pickle in '{}': {} (opcode {} at byte {})", name_, fmt::format(f, std::forward<A>(args)...), op_name(op_),
         op_pos_);
  }

  const std::byte* take(uint64_t n) {
    if (n > data_.size() - pos_) bad("truncated: {} more bytes needed, {} left", n, data_.size() - pos_);
    const std::byte* p = data_.data() + pos_;
    pos_ += static_cast<size_t>(n);
    return p;
  }
  uint64_t le(int n) {
    const std::byte* p = take(static_cast<uint64_t>(n));
    uint64_t v = 0;
    for (int k = n - 1; k >= 0; --k) v = (v << 8) | static_cast<uint8_t>(p[k]);
    return v;
  }
  std::string_view text(uint64_t n) { return {reinterpret_cast<const char*>(take(n)), static_cast<size_t>(n)}; }
  std::string_view line() {
    const auto* begin = reinterpret_cast<const char*>(data_.data()) + pos_;
    const void* nl = std::memchr(begin, '\n', data_.size() - pos_);
    if (nl == nullptr) bad("truncated: GLOBAL name without a newline");
    const size_t n = static_cast<size_t>(static_cast<const char*>(nl) - begin);
    pos_ += n + 1;
    return {begin, n};
  }

  size_t fence() const { return marks_.empty() ? 0 : marks_.back(); }
  Val pop() {
    if (stack_.size() <= fence()) bad("stack underflow");
    Val v = stack_.back();
    stack_.pop_back();
    return v;
  }
  const Val& top() {
    if (stack_.size() <= fence()) bad("stack underflow");
    return stack_.back();
  }
  std::vector<Val> pop_mark() {
    if (marks_.empty()) bad("no MARK to pop to");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<Val> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }

  Val new_obj(K kind) {
    if (objects_.size() >= 0xffffffffu) bad("too many objects");
    objects_.emplace_back();
    objects_.back().kind = kind;
    return Val{kind, 0, 0, static_cast<uint32_t>(objects_.size() - 1)};
  }
  Val new_str(std::string_view s) {
    if (!valid_utf8(s)) bad("string is not valid UTF-8: '{}'", printable(s));
    auto [it, inserted] = intern_.try_emplace(std::string(s), static_cast<uint32_t>(strings_.size()));
    if (inserted) strings_.push_back(&it->first);
    Val v = new_obj(K::Str);
    objects_[v.obj].str = it->second;
    return v;
  }
  Val new_dict(bool ordered) {
    Val v = new_obj(K::Dict);
    objects_[v.obj].dict = std::make_unique<DictData>();
    objects_[v.obj].dict->ordered = ordered;
    return v;
  }
  Val new_tuple(std::vector<Val> items) {
    Val v = new_obj(K::Tuple);
    objects_[v.obj].items = std::move(items);
    return v;
  }
  const std::string& str_of(const Val& v) const { return *strings_[objects_[v.obj].str]; }

  std::string_view describe(const Val& v) const;
  void dict_set(const Val& dict, const Val& key, const Val& value);
  Val resolve_global(std::string_view module, std::string_view name);
  Val reduce(const Val& callable, const Val& args);
  Val rebuild_tensor(const std::vector<Val>& args);
  std::vector<int64_t> int_tuple(const Val& v, const char* what);
  Val persistent_load(const Val& pid);
  void build(const Val& state);
  PickleValue::Ptr convert(const Val& v, int depth);

  std::span<const std::byte> data_;
  const std::string& name_;
  size_t pos_ = 0;
  size_t op_pos_ = 0;
  uint8_t op_ = 0;
  std::vector<Obj> objects_;
  std::unordered_map<std::string, uint32_t> intern_;
  std::vector<const std::string*> strings_;  // id -> interned text (map nodes do not move)
  std::vector<Val> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint64_t, Val> memo_;
  std::vector<PickleValue::Ptr> converted_;
  std::vector<uint8_t> converting_;
};

std::string_view Unpickler::describe(const Val& v) const {
  switch (v.kind) {
    case K::None: return "None";
    case K::Bool: return "a bool";
    case K::Int: return "an int";
    case K::Float: return "a float";
    case K::Str: return "a str";
    case K::Bytes: return "a bytes";
    case K::Tuple: return "a tuple";
    case K::List: return "a list";
    case K::Dict: return "a dict";
    case K::Tensor: return "a tensor";
    case K::Storage: return "a storage";
    case K::Global: return "a global";
  }
  return "?";
}

void Unpickler::dict_set(const Val& dict, const Val& key, const Val& value) {
  if (dict.kind != K::Dict) bad("SETITEM on {}, not a dict", describe(dict));
  DictData& d = *objects_[dict.obj].dict;
  size_t pos;
  bool inserted;
  if (key.kind == K::Str) {
    std::tie(std::ignore, inserted) = d.str_pos.try_emplace(objects_[key.obj].str, d.entries.size());
    pos = d.str_pos[objects_[key.obj].str];
  } else if (key.kind == K::Int) {
    std::tie(std::ignore, inserted) = d.int_pos.try_emplace(key.i, d.entries.size());
    pos = d.int_pos[key.i];
  } else {
    bad("dict key is {}; only str and int keys are supported", describe(key));
  }
  // Like Python: a repeated key keeps its first position and takes the new value.
  if (inserted) d.entries.emplace_back(key, value);
  else d.entries[pos].second = value;
}

Val Unpickler::resolve_global(std::string_view module, std::string_view name) {
  for (const Global& g : kGlobals) {
    if (module == g.module && name == g.name) {
      Val v = new_obj(K::Global);
      objects_[v.obj].global = &g;
      return v;
    }
  }
  bad("refusing global '{}.{}': only the globals of a PyTorch state_dict are allowed", printable(module),
      printable(name));
}

std::vector<int64_t> Unpickler::int_tuple(const Val& v, const char* what) {
  if (v.kind != K::Tuple) bad("tensor {} is {}, not a tuple", what, describe(v));
  if (!within_limit(Limit::Rank, objects_[v.obj].items.size()))
    bad("tensor {} has {} dims ({})", what, objects_[v.obj].items.size(), limit_note(Limit::Rank));
  std::vector<int64_t> out;
  for (const Val& x : objects_[v.obj].items) {
    if (x.kind != K::Int || x.i < 0) bad("tensor {} holds {} that is not a non-negative int", what, describe(x));
    out.push_back(x.i);
  }
  return out;
}

Val Unpickler::rebuild_tensor(const std::vector<Val>& args) {
  // (storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
  if (args.size() != 6 && args.size() != 7) bad("_rebuild_tensor_v2 takes 6 or 7 arguments, not {}", args.size());
  if (args[0].kind != K::Storage) bad("_rebuild_tensor_v2 wants a storage, not {}", describe(args[0]));
  if (args[1].kind != K::Int || args[1].i < 0) bad("tensor storage offset is not a non-negative int");
  auto size = int_tuple(args[2], "size");
  auto stride = int_tuple(args[3], "stride");
  if (size.size() != stride.size()) bad("tensor size has {} dims but stride {}", size.size(), stride.size());
  if (args[4].kind != K::Bool) bad("tensor requires_grad is {}, not a bool", describe(args[4]));
  if (args[5].kind != K::Dict || !objects_[args[5].obj].dict->entries.empty()) bad("tensor has backward hooks");
  if (args.size() == 7 && args[6].kind != K::None && args[6].kind != K::Dict) bad("tensor metadata is not a dict");
  auto ref = std::make_unique<TensorRef>(*objects_[args[0].obj].tensor);
  ref->storage_offset = args[1].i;
  ref->size = std::move(size);
  ref->stride = std::move(stride);
  Val v = new_obj(K::Tensor);
  objects_[v.obj].tensor = std::move(ref);
  return v;
}

Val Unpickler::reduce(const Val& callable, const Val& args_val) {
  if (callable.kind != K::Global) bad("REDUCE calls {}, not an allowed global", describe(callable));
  if (args_val.kind != K::Tuple) bad("REDUCE arguments are {}, not a tuple", describe(args_val));
  const Global& g = *objects_[callable.obj].global;
  if (objects_[args_val.obj].items.size() > kMaxCallArgs) {
    bad("{}.{} called with {} arguments", g.module, g.name, objects_[args_val.obj].items.size());
  }
  const std::vector<Val> args = objects_[args_val.obj].items;  // a copy: new objects may move the arena
  const auto is_empty_dict = [&](const Val& v) { return v.kind == K::Dict && objects_[v.obj].dict->entries.empty(); };
  switch (g.kind) {
    case G::OrderedDict:
      if (!args.empty()) bad("collections.OrderedDict called with {} arguments", args.size());
      return new_dict(true);
    case G::RebuildTensorV2: return rebuild_tensor(args);
    case G::RebuildParameter:
      // (data, requires_grad, backward_hooks): a Parameter is its tensor here.
      if (args.size() != 3 || args[0].kind != K::Tensor || args[1].kind != K::Bool || !is_empty_dict(args[2])) {
        bad("_rebuild_parameter wants (tensor, bool, empty hooks)");
      }
      return args[0];
    case G::RebuildParameterWithState:
      if (args.size() != 4 || args[0].kind != K::Tensor || args[1].kind != K::Bool || !is_empty_dict(args[2]) ||
          (args[3].kind != K::None && args[3].kind != K::Dict)) {
        bad("_rebuild_parameter_with_state wants (tensor, bool, empty hooks, None or dict state)");
      }
      return args[0];
    case G::Device: {
      if (args.empty() || args.size() > 2 || args[0].kind != K::Str || (args.size() == 2 && args[1].kind != K::Int)) {
        bad("torch.device wants (str) or (str, int)");
      }
      if (str_of(args[0]).size() > kMaxShortText) bad("torch.device name longer than {} bytes", kMaxShortText);
      std::string s = str_of(args[0]);
      if (args.size() == 2) s += fmt::format(":{}", args[1].i);
      return new_str(s);
    }
    case G::Storage: bad("torch.{} cannot be called", g.name);
  }
  bad("unknown global");
}

Val Unpickler::persistent_load(const Val& pid) {
  // torch.save: ('storage', torch.<Type>Storage, key, location, numel)
  if (pid.kind != K::Tuple) bad("persistent id is {}, not a tuple", describe(pid));
  const std::vector<Val>& t = objects_[pid.obj].items;  // read only: no object is created before the last use
  if (t.size() != 5 || t[0].kind != K::Str || str_of(t[0]) != "storage") {
    bad("unknown persistent id form (expected ('storage', type, key, location, numel))");
  }
  if (t[1].kind != K::Global || objects_[t[1].obj].global->kind != G::Storage) {
    bad("persistent id names {}, not a torch storage type", describe(t[1]));
  }
  if (t[2].kind != K::Str || t[3].kind != K::Str || t[4].kind != K::Int || t[4].i < 0) {
    bad("persistent id wants a str key, a str location and a non-negative numel");
  }
  if (str_of(t[2]).size() > kMaxShortText || str_of(t[3]).size() > kMaxShortText) {
    bad("storage key or location longer than {} bytes", kMaxShortText);
  }
  auto ref = std::make_unique<TensorRef>();
  ref->dtype = objects_[t[1].obj].global->dtype;
  ref->storage_key = str_of(t[2]);
  ref->location = str_of(t[3]);
  ref->storage_numel = t[4].i;
  Val v = new_obj(K::Storage);  // `t` may dangle from here on
  objects_[v.obj].tensor = std::move(ref);
  return v;
}

void Unpickler::build(const Val& state) {
  const Val& target = top();
  // Only OrderedDict.__setstate__-free BUILD: attributes such as a state_dict's `_metadata`, which are dropped.
  if (target.kind != K::Dict || !objects_[target.obj].dict->ordered) {
    bad("BUILD on {}; only an OrderedDict may be built", describe(target));
  }
  if (state.kind == K::None) return;
  if (state.kind != K::Dict) bad("BUILD state is {}, not a dict of attributes", describe(state));
}

PickleValue::Ptr Unpickler::convert(const Val& v, int depth) {
  auto out = std::make_shared<PickleValue>();
  switch (v.kind) {
    case K::None: return out;
    case K::Bool:
      out->kind = PickleValue::Kind::Bool;
      out->b = v.i != 0;
      return out;
    case K::Int:
      out->kind = PickleValue::Kind::Int;
      out->i = v.i;
      return out;
    case K::Float:
      out->kind = PickleValue::Kind::Float;
      out->f = v.f;
      return out;
    default: break;
  }
  if (converted_[v.obj]) return converted_[v.obj];
  if (converting_[v.obj]) bad("the result contains itself (a recursive structure)");
  if (depth > kMaxDepth) bad("the result nests deeper than {} levels", kMaxDepth);
  converting_[v.obj] = 1;
  const Obj& o = objects_[v.obj];
  switch (v.kind) {
    case K::Str:
      out->kind = PickleValue::Kind::Str;
      out->s = *strings_[o.str];
      break;
    case K::Bytes:
      out->kind = PickleValue::Kind::Bytes;
      out->s = o.bytes;
      break;
    case K::Tuple:
    case K::List:
      out->kind = v.kind == K::Tuple ? PickleValue::Kind::Tuple : PickleValue::Kind::List;
      for (const Val& x : o.items) out->items.push_back(convert(x, depth + 1));
      break;
    case K::Dict:
      out->kind = PickleValue::Kind::Dict;
      for (const auto& [k, x] : o.dict->entries) out->entries.emplace_back(convert(k, depth + 1), convert(x, depth + 1));
      break;
    case K::Tensor:
      out->kind = PickleValue::Kind::Tensor;
      out->tensor = *o.tensor;
      break;
    case K::Storage: bad("the result holds a bare storage, not a tensor");
    case K::Global: bad("the result holds the global '{}.{}' itself", o.global->module, o.global->name);
    default: break;
  }
  converting_[v.obj] = 0;
  converted_[v.obj] = out;
  return out;
}

PickleValue::Ptr Unpickler::run() {
  if (data_.empty()) fail("pickle in '{}': empty", name_);
  if (static_cast<uint8_t>(data_[0]) != 0x80) {
    fail("pickle in '{}': does not start with PROTO; only protocols 2-5 (as torch.save writes) are supported", name_);
  }
  for (;;) {
    op_pos_ = pos_;
    if (pos_ >= data_.size()) bad("truncated: no STOP");
    op_ = static_cast<uint8_t>(data_[pos_++]);
    switch (op_) {
      case 0x80: {  // PROTO
        const uint64_t version = le(1);
        if (version < 2 || version > 5) bad("protocol {} is not supported (2-5 are)", version);
        break;
      }
      case 0x95: {  // FRAME: only a read-ahead hint
        const uint64_t n = le(8);
        if (n > data_.size() - pos_) bad("frame of {} bytes runs past the end", n);
        break;
      }
      case '(': marks_.push_back(stack_.size()); break;
      case '}': stack_.push_back(new_dict(false)); break;
      case ']': stack_.push_back(new_obj(K::List)); break;
      case ')': stack_.push_back(new_tuple({})); break;
      case 'X': stack_.push_back(new_str(text(le(4)))); break;
      case 0x8d: stack_.push_back(new_str(text(le(8)))); break;
      case 0x8c: stack_.push_back(new_str(text(le(1)))); break;
      case 'B':
      case 'C':
      case 0x8e: {
        const std::string_view b = text(le(op_ == 'C' ? 1 : op_ == 'B' ? 4 : 8));
        Val v = new_obj(K::Bytes);
        objects_[v.obj].bytes = std::string(b);
        stack_.push_back(v);
        break;
      }
      case 'J': stack_.push_back({K::Int, static_cast<int32_t>(static_cast<uint32_t>(le(4)))}); break;
      case 'K': stack_.push_back({K::Int, static_cast<int64_t>(le(1))}); break;
      case 'M': stack_.push_back({K::Int, static_cast<int64_t>(le(2))}); break;
      case 0x8a: {  // LONG1: little-endian two's complement of n bytes
        const int n = static_cast<int>(le(1));
        if (n > 8) bad("integer of {} bytes does not fit in 64 bits", n);
        uint64_t u = n == 0 ? 0 : le(n);
        if (n > 0 && n < 8 && (u >> (8 * n - 1)) & 1) u |= ~uint64_t{0} << (8 * n);
        stack_.push_back({K::Int, static_cast<int64_t>(u)});
        break;
      }
      case 'G': {  // BINFLOAT: big-endian IEEE double
        const std::byte* p = take(8);
        uint64_t u = 0;
        for (int k = 0; k < 8; ++k) u = (u << 8) | static_cast<uint8_t>(p[k]);
        stack_.push_back({K::Float, 0, std::bit_cast<double>(u)});
        break;
      }
      case 'N': stack_.push_back({K::None}); break;
      case 0x88: stack_.push_back({K::Bool, 1}); break;
      case 0x89: stack_.push_back({K::Bool, 0}); break;
      case 'q': memo_[le(1)] = top(); break;
      case 'r': memo_[le(4)] = top(); break;
      case 0x94: memo_[memo_.size()] = top(); break;
      case 'h':
      case 'j': {
        const uint64_t key = le(op_ == 'h' ? 1 : 4);
        auto it = memo_.find(key);
        if (it == memo_.end()) bad("memo entry {} was never stored", key);
        stack_.push_back(it->second);
        break;
      }
      case 't': stack_.push_back(new_tuple(pop_mark())); break;
      case 0x85:
      case 0x86:
      case 0x87: {
        std::vector<Val> items(static_cast<size_t>(op_ - 0x84));
        for (size_t k = items.size(); k-- > 0;) items[k] = pop();
        stack_.push_back(new_tuple(std::move(items)));
        break;
      }
      case 'a':
      case 'e': {
        std::vector<Val> items = op_ == 'a' ? std::vector<Val>{pop()} : pop_mark();
        const Val& list = top();
        if (list.kind != K::List) bad("APPEND to {}, not a list", describe(list));
        auto& dst = objects_[list.obj].items;
        dst.insert(dst.end(), items.begin(), items.end());
        break;
      }
      case 's': {
        const Val value = pop();
        const Val key = pop();
        dict_set(top(), key, value);
        break;
      }
      case 'u': {
        const std::vector<Val> items = pop_mark();
        if (items.size() % 2 != 0) bad("SETITEMS with an odd number ({}) of keys and values", items.size());
        const Val dict = top();
        for (size_t k = 0; k < items.size(); k += 2) dict_set(dict, items[k], items[k + 1]);
        break;
      }
      case 'c': {
        const std::string_view module = line();
        const std::string_view name = line();
        stack_.push_back(resolve_global(module, name));
        break;
      }
      case 0x93: {  // STACK_GLOBAL
        const Val name = pop();
        const Val module = pop();
        if (module.kind != K::Str || name.kind != K::Str) bad("STACK_GLOBAL wants two strings");
        stack_.push_back(resolve_global(str_of(module), str_of(name)));
        break;
      }
      case 'R': {
        const Val args = pop();
        const Val callable = pop();
        stack_.push_back(reduce(callable, args));
        break;
      }
      case 'b': build(pop()); break;
      case 'Q': stack_.push_back(persistent_load(pop())); break;
      case '.': {
        if (!marks_.empty()) bad("MARK left open at STOP");
        if (stack_.size() != 1) bad("{} values on the stack at STOP, not 1", stack_.size());
        if (pos_ != data_.size()) bad("{} bytes after STOP", data_.size() - pos_);
        converted_.resize(objects_.size());
        converting_.assign(objects_.size(), 0);
        return convert(stack_[0], 0);
      }
      default: bad("opcode not allowed: a PyTorch state_dict never needs it");
    }
  }
}

}  // namespace

const PickleValue* PickleValue::find(std::string_view key) const {
  for (const auto& [k, v] : entries) {
    if (k->kind == Kind::Str && k->s == key) return v.get();
  }
  return nullptr;
}

std::string_view kind_name(PickleValue::Kind kind) {
  switch (kind) {
    case PickleValue::Kind::None: return "None";
    case PickleValue::Kind::Bool: return "bool";
    case PickleValue::Kind::Int: return "int";
    case PickleValue::Kind::Float: return "float";
    case PickleValue::Kind::Str: return "str";
    case PickleValue::Kind::Bytes: return "bytes";
    case PickleValue::Kind::Tuple: return "tuple";
    case PickleValue::Kind::List: return "list";
    case PickleValue::Kind::Dict: return "dict";
    case PickleValue::Kind::Tensor: return "tensor";
  }
  return "?";
}

PickleValue::Ptr unpickle(std::span<const std::byte> bytes, const std::string& name_for_errors) {
  return Unpickler(bytes, name_for_errors).run();
}

}  // namespace pixood
