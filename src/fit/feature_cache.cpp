// Feature extraction into the on-disk cache, and reading it back.
#include "fit/feature_cache.h"

#include <fmt/format.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <limits>
#include <system_error>

#include "core/check.h"
#include "core/finite.h"
#include "data/patch_labels.h"
#include "io/atomic_file.h"
#include "io/fingerprint.h"
#include "io/mapped_file.h"
#include "io/safetensors.h"

namespace pixood {

namespace fs = std::filesystem;

namespace {

std::string rounding_text(Rounding r) { return std::string(name(r)); }

}  // namespace

std::string FeatureSpec::describe() const {
  std::string taps_text;
  for (int t : taps) taps_text += fmt::format("{}{}", taps_text.empty() ? "" : ",", t);
  return fmt::format(
      "pixood feature cache v1\nbackbone {:016x}\ntaps {}\nlabel {}\nrounding {}\nmean {} {} {}\nstd {} {} {}\n"
      "backend {} fp32\n",
      backbone_fingerprint, taps_text, label, rounding_text(rounding), mean[0], mean[1], mean[2], std[0], std[1],
      std[2], backend);
}

FeatureCache::FeatureCache(const std::string& root, const FeatureSpec& spec, const std::string& role) {
  const std::string text = spec.describe();
  key_ = fmt::format("{:016x}", fnv1a(text.data(), text.size()));
  const fs::path base = fs::path(root) / key_;
  folder_ = (base / role).string();
  std::error_code ec;
  fs::create_directories(folder_, ec);
  PIXOOD_CHECK(!ec && fs::is_directory(folder_), "cannot create the feature cache folder '{}': {}", folder_,
               ec ? ec.message() : "not a folder");
  // Written every time: a human-readable record of the key, and the check that the folder is writable.
  AtomicFile f((base / "spec.txt").string());
  f.write(text.data(), text.size());
  f.commit();
}

std::string FeatureCache::entry_path(size_t index) const {
  return (fs::path(folder_) / fmt::format("f{:06}.safetensors", index)).string();
}

std::optional<TrainFrame> FeatureCache::load(size_t index, const LabeledFrame& frame) const {
  const std::string path = entry_path(index);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  try {
    SafetensorsFile f = read_safetensors(path);
    const auto meta = [&](const char* k) {
      auto it = f.metadata.find(k);
      return it == f.metadata.end() ? std::string() : it->second;
    };
    if (meta("key") != key_ || meta("frame") != frame.name || meta("image") != frame.image_path ||
        meta("label") != frame.label_path)
      return std::nullopt;
    auto fi = f.tensors.find("features"), li = f.tensors.find("labels");
    if (fi == f.tensors.end() || li == f.tensors.end()) return std::nullopt;
    TrainFrame t{fi->second, li->second};
    if (t.features.dtype() != DType::F32 || t.features.rank() != 3 || t.labels.dtype() != DType::U8 ||
        t.labels.rank() != 2)
      return std::nullopt;
    // Every dimension positive and an int (a 0 would divide by zero below, 2^40 wrap where the fit takes ints).
    for (const Tensor* x : {&t.features, &t.labels})
      for (int64_t d : x->shape())
        if (d <= 0 || d > std::numeric_limits<int32_t>::max()) return std::nullopt;
    if (t.labels.dim(0) % t.features.dim(0) != 0 || t.labels.dim(1) % t.features.dim(1) != 0 ||
        first_non_finite(t.features).has_value())
      return std::nullopt;
    return t;
  } catch (const Error&) {
    return std::nullopt;  // unreadable or truncated: extracted again
  }
}

void FeatureCache::store(size_t index, const LabeledFrame& frame, const TrainFrame& data) const {
  const TensorMap tensors = {{"features", data.features}, {"labels", data.labels}};
  write_safetensors(entry_path(index), tensors,
                    {{"key", key_}, {"frame", frame.name}, {"image", frame.image_path}, {"label", frame.label_path}});
}

ExtractionStats extract_features(const TrainingDataset& dataset, const FeatureCache& cache, BackboneStage& backbone,
                                 const FeatureSpec& spec, const FitProgress& progress) {
  const auto start = std::chrono::steady_clock::now();
  ExtractionStats stats;
  const ArchConfig& a = backbone.arch();
  const int64_t L = static_cast<int64_t>(spec.taps.size()), D = a.embed_dim;
  for (size_t i = 0; i < dataset.size(); ++i) {
    const LabeledFrame& frame = dataset.frame(i);
    if (cache.load(i, frame)) {
      ++stats.reused;
    } else {
      const LabeledSample s = dataset.load(i);
      const Image& img = s.image;
      PIXOOD_CHECK(s.labels.size() == static_cast<size_t>(img.width) * static_cast<size_t>(img.height),
                   "frame '{}': the label map has {} pixels, the {}x{} image {}", frame.name, s.labels.size(),
                   img.width, img.height, static_cast<size_t>(img.width) * static_cast<size_t>(img.height));
      InputSize size;
      try {
        size = target_size(img.height, img.width, spec.label, a.patch, spec.rounding);
      } catch (const Error& e) {
        fail("frame '{}' ({}x{}): {}", frame.name, img.width, img.height, e.what());
      }
      const Tensor x = preprocess(img, size, spec.mean, spec.std);
      const PatchGrid grid = backbone.grid_for(size.height, size.width);
      TrainFrame t;
      t.features = Tensor::zeros(DType::F32, {grid.height, grid.width, L * D});
      backbone.forward(x.data_as<float>(), size.height, size.width, spec.taps, t.features.mutable_data_as<float>(),
                       TapLayout::Interleaved);
      const std::vector<uint8_t> labels =
          resize_labels_nearest(s.labels, img.height, img.width, size.height, size.width);
      t.labels = Tensor::zeros(DType::U8, {size.height, size.width});
      std::memcpy(t.labels.mutable_data(), labels.data(), labels.size());
      cache.store(i, frame, t);
      ++stats.computed;
    }
    if (progress) progress(static_cast<int64_t>(i + 1), static_cast<int64_t>(dataset.size()), frame.name);
  }
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

TrainFrame load_cached(const TrainingDataset& dataset, const FeatureCache& cache, size_t index) {
  std::optional<TrainFrame> t = cache.load(index, dataset.frame(index));
  PIXOOD_CHECK(t.has_value(), "feature cache entry '{}' of frame '{}' is missing or stale", cache.entry_path(index),
               dataset.frame(index).name);
  return std::move(*t);
}

}  // namespace pixood
