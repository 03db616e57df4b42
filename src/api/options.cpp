// Names and parsing of the public option types, and class selections.
#include "pixood/options.h"

#include <algorithm>
#include <array>
#include <mutex>
#include <set>

#include "backend/backend.h"
#include "core/check.h"
#include "pixood/numbers.h"

namespace pixood {

namespace {

template <class E, size_t N>
E parse_enum(std::string_view text, const std::array<E, N>& values, const char* what) {
  std::string valid;
  for (size_t i = 0; i < N; ++i) {
    if (text == name(values[i])) return values[i];
    valid += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(name(values[i]));
  }
  fail("unknown {} '{}' (expected {})", what, text, valid);
}

constexpr std::array<BackendKind, 4> kBackends = {BackendKind::Ref, BackendKind::Cpu, BackendKind::Cuda,
                                                  BackendKind::CudaEmu};
constexpr std::array<PosInterp, 3> kPosInterps = {PosInterp::ScaleOffset, PosInterp::Size, PosInterp::SizeAntialias};
constexpr std::array<Rounding, 2> kRoundings = {Rounding::Paper, Rounding::Original};
constexpr std::array<Family, 2> kFamilies = {Family::DINOv2, Family::DINOv3};
constexpr std::array<Precision, 4> kPrecisions = {Precision::FP32, Precision::BF16, Precision::FP16, Precision::INT8};
constexpr std::array<Scoring, 3> kScorings = {Scoring::Baseline, Scoring::Exact, Scoring::Lut};
constexpr std::array<AttentionKernel, 2> kAttention = {AttentionKernel::Own, AttentionKernel::Cudnn};

}  // namespace

BackendKind BackendKind::named(std::string_view name) {
  for (BackendKind k : kBackends)
    if (k.name() == name) return k;
  // Interned once per distinct name (a handful: the registered backends), so that copies stay plain views.
  static std::mutex mutex;
  static std::set<std::string, std::less<>> names;
  std::lock_guard<std::mutex> lock(mutex);
  return BackendKind(*names.emplace(name).first);
}

std::string_view name(BackendKind kind) { return kind.name(); }

std::string_view name(PosInterp interp) {
  switch (interp) {
    case PosInterp::ScaleOffset: return "scale_offset";
    case PosInterp::Size: return "size";
    case PosInterp::SizeAntialias: return "size_antialias";
  }
  return "?";
}

std::string_view name(Rounding rounding) { return rounding == Rounding::Paper ? "paper" : "original"; }

std::string_view name(Family family) { return family == Family::DINOv2 ? "dinov2" : "dinov3"; }

std::string_view name(Precision precision) {
  switch (precision) {
    case Precision::FP32: return "fp32";
    case Precision::BF16: return "bf16";
    case Precision::FP16: return "fp16";
    case Precision::INT8: return "int8";
  }
  return "?";
}

std::string_view name(Scoring scoring) {
  switch (scoring) {
    case Scoring::Lut: return "lut";
    case Scoring::Exact: return "exact";
    case Scoring::Baseline: return "baseline";
  }
  return "?";
}

std::string_view name(AttentionKernel kernel) {
  switch (kernel) {
    case AttentionKernel::Own: return "own";
    case AttentionKernel::Cudnn: return "cudnn";
  }
  return "?";
}

BackendKind parse_backend(std::string_view text) {
  for (BackendKind k : kBackends)
    if (text == k.name()) return k;
  const std::vector<std::string> registered = known_backends();
  std::string valid;
  for (size_t i = 0; i < registered.size(); ++i) {
    if (text == registered[i]) return BackendKind::named(text);
    valid += (i == 0 ? "" : i + 1 == registered.size() ? " or " : ", ") + registered[i];
  }
  fail("unknown backend '{}' (expected {}: the registered backends)", text, valid);
}
PosInterp parse_pos_interp(std::string_view text) { return parse_enum(text, kPosInterps, "pos_interp"); }
Rounding parse_rounding(std::string_view text) { return parse_enum(text, kRoundings, "rounding"); }
Family parse_family(std::string_view text) { return parse_enum(text, kFamilies, "backbone family"); }
std::vector<PosInterp> all_pos_interps() { return {kPosInterps.begin(), kPosInterps.end()}; }
std::vector<Rounding> all_roundings() { return {kRoundings.begin(), kRoundings.end()}; }
Precision parse_precision(std::string_view text) { return parse_enum(text, kPrecisions, "precision"); }
Scoring parse_scoring(std::string_view text) { return parse_enum(text, kScorings, "scoring variant"); }
std::vector<BackendKind> all_backend_kinds() { return {kBackends.begin(), kBackends.end()}; }
std::vector<Precision> all_precisions() { return {kPrecisions.begin(), kPrecisions.end()}; }
std::vector<Scoring> all_scorings() { return {kScorings.begin(), kScorings.end()}; }
AttentionKernel parse_attention(std::string_view text) { return parse_enum(text, kAttention, "attention kernel"); }
std::vector<AttentionKernel> all_attention_kernels() { return {kAttention.begin(), kAttention.end()}; }

ClassSelection ClassSelection::all() {
  ClassSelection s;
  s.kind_ = Kind::All;
  return s;
}

ClassSelection ClassSelection::road() {
  ClassSelection s;
  s.kind_ = Kind::Road;
  return s;
}

ClassSelection ClassSelection::list(std::vector<std::string> items) {
  PIXOOD_CHECK(!items.empty(), "classes: an empty list selects nothing");
  for (const std::string& i : items) PIXOOD_CHECK(!i.empty(), "classes: an empty item in the list");
  ClassSelection s;
  s.kind_ = Kind::List;
  s.items_ = std::move(items);
  return s;
}

ClassSelection ClassSelection::parse(std::string_view text) {
  if (text.empty()) return model_default();
  if (text == "all") return all();
  if (text == "road") return road();
  return list(split_list(text, "classes"));
}

std::string ClassSelection::text() const {
  switch (kind_) {
    case Kind::ModelDefault: return "";
    case Kind::All: return "all";
    case Kind::Road: return "road";
    case Kind::List: break;
  }
  std::string s;
  for (const std::string& i : items_) s += (s.empty() ? "" : ",") + i;
  return s;
}

std::vector<int> ClassSelection::resolve(const std::vector<std::string>& names, const std::vector<int>& defaults) const {
  const int C = static_cast<int>(names.size());
  std::vector<int> all_ids(static_cast<size_t>(C));
  for (int c = 0; c < C; ++c) all_ids[static_cast<size_t>(c)] = c;
  // "road": the road surface, the classes named road and sidewalk (Cityscapes and RailSem19 train ids 0 and 1);
  // for a model without a class named road, train ids 0 and 1.
  const auto road_ids = [&] {
    std::vector<int> ids;
    for (int c = 0; c < C; ++c)
      if (names[static_cast<size_t>(c)] == "road" || names[static_cast<size_t>(c)] == "sidewalk") ids.push_back(c);
    if (std::find(names.begin(), names.end(), "road") != names.end()) return ids;
    PIXOOD_CHECK(C >= 2, "classes '{}': 'road' needs train ids 0 and 1, but the model has {} class(es)", text(), C);
    return std::vector<int>{0, 1};
  };
  switch (kind_) {
    case Kind::ModelDefault: return defaults.empty() ? all_ids : defaults;
    case Kind::All: return all_ids;
    case Kind::Road: return road_ids();
    case Kind::List: break;
  }
  std::string known;
  for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
  std::vector<int> out;
  const auto add = [&](int id) {
    if (std::find(out.begin(), out.end(), id) == out.end()) out.push_back(id);
  };
  for (const std::string& item : items_) {
    // The aliases mean the same in a list as alone: "road,car" is road + sidewalk + car, "all,..." every class.
    if (item == "road") {
      for (int c : road_ids()) add(c);
      continue;
    }
    if (item == "all") {
      for (int c : all_ids) add(c);
      continue;
    }
    int id = -1;
    for (int c = 0; c < C; ++c)
      if (names[static_cast<size_t>(c)] == item) id = c;
    if (id < 0) {
      int64_t index = -1;
      try {
        index = parse_number<int64_t>(item, "classes");  // decimal only: " 1", "+1", "0x1" are no index
      } catch (const Error&) {
        // Names the item, the model's classes and the aliases.
        fail("classes '{}': '{}' is neither a class name of this model nor an index (classes: {}; or 'road' = road "
             "and sidewalk, 'all' = every class)",
             text(), item, known);
      }
      PIXOOD_CHECK(index >= 0 && index < C, "classes '{}': class {} is out of range 0..{}", text(), index, C - 1);
      id = static_cast<int>(index);
    }
    add(id);
  }
  return out;
}

}  // namespace pixood
