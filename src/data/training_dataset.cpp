// Training dataset readers: Cityscapes (labelIds → train ids), RailSem19 (ids as stored) and image/label folders.
#include "data/training_dataset.h"

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "core/check.h"
#include "core/limits.h"
#include "io/json_file.h"
#include "io/regular_file.h"
#include "pixood/numbers.h"
#include "io/text_util.h"

namespace pixood {
namespace fs = std::filesystem;

namespace {

// Raw value → train id; kInvalid marks a value that is neither a class nor ignored.
constexpr int16_t kInvalid = -1;
using LabelLut = std::vector<int16_t>;  // [65536]

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void require_folder(const fs::path& path, const char* kind, const char* what) {
  std::error_code ec;
  PIXOOD_CHECK(fs::is_directory(path, ec), "{}: missing {} '{}'", kind, what, path.string());
}

// Regular files directly inside `dir`, sorted by name.
std::vector<fs::path> list_files(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_regular_file(ec)) files.push_back(it->path());
  }
  PIXOOD_CHECK(!ec, "cannot list '{}': {}", dir.string(), ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<fs::path> list_dirs(const fs::path& dir) {
  std::vector<fs::path> dirs;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_directory(ec)) dirs.push_back(it->path());
  }
  PIXOOD_CHECK(!ec, "cannot list '{}': {}", dir.string(), ec.message());
  std::sort(dirs.begin(), dirs.end());
  return dirs;
}

// A regular file (a FIFO would block the read), at most Limit::HeaderBytes bytes.
std::string read_text(const std::string& path, const char* what) {
  const std::vector<uint8_t> bytes = read_regular_file(path, what, limit_value(Limit::HeaderBytes));
  return std::string(bytes.begin(), bytes.end());
}

// A split-file entry cut to its frame name: "a/b/aachen_000000_000019_leftImg8bit.png" → "aachen_000000_000019".
std::string frame_name_of(std::string entry) {
  const size_t slash = entry.find_last_of("/\\");
  if (slash != std::string::npos) entry = entry.substr(slash + 1);
  for (const char* ext : {".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG"}) {
    if (ends_with(entry, ext)) {
      entry.resize(entry.size() - std::string(ext).size());
      break;
    }
  }
  if (ends_with(entry, "_leftImg8bit")) entry.resize(entry.size() - std::string("_leftImg8bit").size());
  return entry;
}

// Keeps the frames named in `split_file`, in its order.
std::vector<LabeledFrame> select_frames(std::vector<LabeledFrame> frames, const std::string& split_file) {
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < frames.size(); ++i) index.emplace(frames[i].name, i);
  std::istringstream lines(read_text(split_file, "split file"));
  std::vector<LabeledFrame> kept;
  std::set<std::string> seen;
  std::string line;
  for (int number = 1; std::getline(lines, line); ++number) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    const size_t b = line.find_first_not_of(" \t\r\n");
    if (b == std::string::npos) continue;
    const size_t e = line.find_last_not_of(" \t\r\n");
    const std::string name = frame_name_of(line.substr(b, e - b + 1));
    const auto it = index.find(name);
    PIXOOD_CHECK(it != index.end(), "split file '{}' line {}: unknown frame '{}'", split_file, number, printable(name));
    PIXOOD_CHECK(seen.insert(name).second, "split file '{}' line {}: frame '{}' is listed twice", split_file, number,
                 printable(name));
    kept.push_back(frames[it->second]);
  }
  return kept;
}

class MappedDataset final : public TrainingDataset {
 public:
  MappedDataset(std::vector<LabeledFrame> frames, std::vector<std::string> names, LabelLut lut, std::string kind)
      : names_(std::move(names)), lut_(std::move(lut)), kind_(std::move(kind)) {
    frames_ = std::move(frames);
  }

  const std::vector<std::string>& class_names() const override { return names_; }

  LabeledSample load(size_t i) const override {
    const LabeledFrame& f = frame(i);
    LabeledSample s;
    s.image = load_rgb(f.image_path);
    int w = 0, h = 0;
    s.labels = load_labels(i, &w, &h);
    PIXOOD_CHECK(w == s.image.width && h == s.image.height, "{}: label '{}' is {}x{} but its image '{}' is {}x{}",
                 kind_, f.label_path, w, h, f.image_path, s.image.width, s.image.height);
    return s;
  }

  std::vector<uint8_t> load_labels(size_t i, int* width, int* height) const override {
    const LabeledFrame& f = frame(i);
    const RawImage raw = read_image(f.label_path);
    PIXOOD_CHECK(raw.channels == 1, "{}: label '{}' has {} channels (expected a single-channel id map)", kind_,
                 f.label_path, raw.channels);
    std::vector<uint8_t> labels(raw.samples.size());
    for (size_t p = 0; p < labels.size(); ++p) {
      const uint16_t v = raw.samples[p];
      const int16_t id = lut_[v];
      if (id == kInvalid) {
        const int x = static_cast<int>(p % static_cast<size_t>(raw.width));
        const int y = static_cast<int>(p / static_cast<size_t>(raw.width));
        fail("{}: label '{}' holds raw id {} at x={} y={}, which is neither a class (0..{}) nor mapped nor ignored",
             kind_, f.label_path, v, x, y, names_.size() - 1);
      }
      labels[p] = static_cast<uint8_t>(id);
    }
    if (width) *width = raw.width;
    if (height) *height = raw.height;
    return labels;
  }

 private:
  std::vector<std::string> names_;
  LabelLut lut_;
  std::string kind_;
};

LabelLut identity_lut(size_t classes, const std::vector<int>& ignore) {
  LabelLut lut(65536, kInvalid);
  for (size_t v = 0; v < classes; ++v) lut[v] = static_cast<int16_t>(v);
  for (int v : ignore) lut[static_cast<size_t>(v)] = kIgnoreLabel;
  return lut;
}

std::vector<LabeledFrame> finish_frames(std::vector<LabeledFrame> frames, const TrainingDatasetOptions& options,
                                        const char* kind, const std::string& where) {
  if (!options.split_file.empty()) frames = select_frames(std::move(frames), options.split_file);
  PIXOOD_CHECK(!frames.empty(), "{}: no frames in '{}'{}", kind, where,
               options.split_file.empty() ? "" : fmt::format(" (split file '{}')", options.split_file));
  return frames;
}

std::unique_ptr<TrainingDataset> open_cityscapes(const fs::path& root, const TrainingDatasetOptions& options) {
  const fs::path images = root / "leftImg8bit" / options.split;
  const fs::path labels = root / "gtFine" / options.split;
  require_folder(images, "cityscapes", "split folder");
  require_folder(labels, "cityscapes", "split folder");
  const std::string suffix = "_leftImg8bit.png";
  std::vector<LabeledFrame> frames;
  for (const fs::path& city : list_dirs(images)) {
    for (const fs::path& file : list_files(city)) {
      const std::string fname = file.filename().string();
      if (!ends_with(fname, suffix)) continue;
      LabeledFrame f;
      f.name = fname.substr(0, fname.size() - suffix.size());
      f.image_path = file.string();
      f.label_path = (labels / city.filename() / (f.name + "_gtFine_labelIds.png")).string();
      std::error_code ec;
      PIXOOD_CHECK(fs::is_regular_file(f.label_path, ec), "cityscapes: image '{}' has no label (expected '{}')",
                   f.image_path, f.label_path);
      frames.push_back(std::move(f));
    }
  }
  std::sort(frames.begin(), frames.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  frames = finish_frames(std::move(frames), options, "cityscapes", images.string());
  LabelLut lut(65536, kIgnoreLabel);
  for (int v = 0; v < 256; ++v) lut[static_cast<size_t>(v)] = cityscapes_train_id(v);
  return std::make_unique<MappedDataset>(std::move(frames), cityscapes_class_names(), std::move(lut), "cityscapes");
}

std::vector<std::string> railsem19_names_from_config(const fs::path& config) {
  const std::string path = config.string();
  const nlohmann::json j = parse_json(read_text(path, "RailSem19 config"), fmt::format("railsem19: config '{}'", path));
  PIXOOD_CHECK(j.is_object() && j.contains("labels") && j["labels"].is_array() && !j["labels"].empty(),
               "railsem19: config '{}' has no \"labels\" array", path);
  PIXOOD_CHECK(j["labels"].size() < 256, "railsem19: config '{}' lists {} labels (at most 255)", path,
               j["labels"].size());
  std::vector<std::string> names;
  for (const auto& label : j["labels"]) {
    PIXOOD_CHECK(label.is_object() && label.contains("name") && label["name"].is_string(),
                 "railsem19: config '{}': label {} has no \"name\" string", path, names.size());
    names.push_back(label["name"].get<std::string>());
  }
  return names;
}

std::unique_ptr<TrainingDataset> open_railsem19(const fs::path& root, const TrainingDatasetOptions& options) {
  const fs::path images = root / "jpgs" / "rs19_val";
  const fs::path labels = root / "uint8" / "rs19_val";
  require_folder(images, "railsem19", "image folder");
  require_folder(labels, "railsem19", "label folder");
  std::vector<LabeledFrame> frames;
  for (const fs::path& file : list_files(images)) {
    if (lower(file.extension().string()) != ".jpg") continue;
    LabeledFrame f;
    f.name = file.stem().string();
    f.image_path = file.string();
    f.label_path = (labels / (f.name + ".png")).string();
    std::error_code ec;
    PIXOOD_CHECK(fs::is_regular_file(f.label_path, ec), "railsem19: image '{}' has no label (expected '{}')",
                 f.image_path, f.label_path);
    frames.push_back(std::move(f));
  }
  TrainingDatasetOptions opts = options;
  std::error_code ec;
  if (opts.split_file.empty() && fs::is_directory(root / "splits", ec)) {
    opts.split_file = (root / "splits" / (options.split + ".txt")).string();
    PIXOOD_CHECK(fs::is_regular_file(opts.split_file, ec), "railsem19: missing split file '{}'", opts.split_file);
  }
  // Without splits/ every frame is the training set: another split would be the same frames.
  PIXOOD_CHECK(!opts.split_file.empty() || options.split == "train",
               "railsem19: no split '{}': '{}' has no splits/ folder (RailSem19 has no official split), so every "
               "frame is the training set. Write {}/splits/{}.txt and train.txt (frame names, one per line), or use "
               "option split_file and option val_split_file",
               options.split, root.string(), root.string(), options.split);
  frames = finish_frames(std::move(frames), opts, "railsem19", images.string());
  const fs::path config = root / "rs19-config.json";
  std::vector<std::string> names =
      fs::exists(config, ec) ? railsem19_names_from_config(config) : railsem19_class_names();
  LabelLut lut = identity_lut(names.size(), {kIgnoreLabel});
  return std::make_unique<MappedDataset>(std::move(frames), std::move(names), std::move(lut), "railsem19");
}

int json_raw_value(const nlohmann::json& v, const std::string& path, const char* what) {
  PIXOOD_CHECK(v.is_number_integer(), "folder: classes file '{}': {} {} is not an integer", path, what, v.dump());
  const int64_t x = v.get<int64_t>();
  PIXOOD_CHECK(x >= 0 && x <= 65535, "folder: classes file '{}': {} {} is outside 0..65535", path, what, x);
  return static_cast<int>(x);
}

struct ClassesFile {
  std::vector<std::string> names;
  LabelLut lut;
};

ClassesFile read_classes_file(const std::string& path) {
  PIXOOD_CHECK(!path.empty(), "folder: a classes file is required (JSON {{\"classes\": [...]}})");
  const nlohmann::json j = parse_json(read_text(path, "classes file"), fmt::format("folder: classes file '{}'", path));
  PIXOOD_CHECK(j.is_object(), "folder: classes file '{}' is not a JSON object", path);
  for (const auto& [key, value] : j.items()) {
    PIXOOD_CHECK(key == "classes" || key == "ignore" || key == "map", "folder: classes file '{}': unknown key '{}'",
                 path, printable(key));
  }
  PIXOOD_CHECK(j.contains("classes") && j["classes"].is_array() && !j["classes"].empty(),
               "folder: classes file '{}' needs a non-empty \"classes\" array", path);
  ClassesFile out;
  for (const auto& name : j["classes"]) {
    PIXOOD_CHECK(name.is_string(), "folder: classes file '{}': class {} is not a string", path, out.names.size());
    out.names.push_back(name.get<std::string>());
  }
  PIXOOD_CHECK(out.names.size() <= 255, "folder: classes file '{}' lists {} classes (at most 255)", path,
               out.names.size());
  std::vector<int> ignore = {kIgnoreLabel};
  if (j.contains("ignore")) {
    PIXOOD_CHECK(j["ignore"].is_array(), "folder: classes file '{}': \"ignore\" is not an array", path);
    ignore.clear();
    for (const auto& v : j["ignore"]) ignore.push_back(json_raw_value(v, path, "ignore value"));
  }
  if (!j.contains("map")) {
    for (int v : ignore) {
      PIXOOD_CHECK(static_cast<size_t>(v) >= out.names.size(),
                   "folder: classes file '{}': ignore value {} is also class {} ('{}')", path, v, v,
                   out.names[static_cast<size_t>(v)]);
    }
    out.lut = identity_lut(out.names.size(), ignore);
    return out;
  }
  PIXOOD_CHECK(j["map"].is_object(), "folder: classes file '{}': \"map\" is not an object", path);
  out.lut = identity_lut(0, ignore);
  std::set<int> mapped;
  for (const auto& [key, value] : j["map"].items()) {
    const int raw = parse_number<int>(key, fmt::format("folder: classes file '{}': map key", path), 0, 65535);
    PIXOOD_CHECK(value.is_number_integer(), "folder: classes file '{}': map[\"{}\"] is not an integer", path, key);
    const int64_t id = value.get<int64_t>();
    PIXOOD_CHECK((id >= 0 && static_cast<size_t>(id) < out.names.size()) || id == kIgnoreLabel,
                 "folder: classes file '{}': map[\"{}\"] = {} is neither a class (0..{}) nor 255", path, key, id,
                 out.names.size() - 1);
    PIXOOD_CHECK(mapped.insert(raw).second, "folder: classes file '{}': raw value {} is mapped twice", path, raw);
    PIXOOD_CHECK(out.lut[static_cast<size_t>(raw)] == kInvalid || id == kIgnoreLabel,
                 "folder: classes file '{}': raw value {} is both mapped and ignored", path, raw);
    out.lut[static_cast<size_t>(raw)] = static_cast<int16_t>(id);
  }
  return out;
}

// The label folder of a folder dataset: masks/ (as pixood eval's folder dataset), or labels/ (the older name).
fs::path folder_labels(const fs::path& root) {
  std::error_code ec;
  const bool masks = fs::is_directory(root / "masks", ec), labels = fs::is_directory(root / "labels", ec);
  PIXOOD_CHECK(!(masks && labels), "folder: '{}' has both masks/ and labels/; keep one (masks/ is the name, labels/ "
               "the older one)", root.string());
  return root / (labels ? "labels" : "masks");
}

std::unique_ptr<TrainingDataset> open_folder(const fs::path& root, const TrainingDatasetOptions& options) {
  fs::path images = root / "images";
  fs::path labels = folder_labels(root);
  require_folder(images, "folder", "image folder");
  require_folder(labels, "folder", "label folder (masks/, or labels/)");
  std::error_code ec;
  if (fs::is_directory(images / options.split, ec)) {  // ROOT/images/<split>/ + ROOT/labels/<split>/
    images /= options.split;
    labels /= options.split;
    require_folder(labels, "folder", "label folder");
  } else {
    // A flat ROOT/images/ is one set of frames: another split of it would be the same frames.
    PIXOOD_CHECK(options.split == "train" || !options.split_file.empty(),
                 "folder: no split '{}' ('{}' does not exist): a flat '{}' holds one set of frames, so a "
                 "validation split of it would be the training frames. Put the splits in {}/<split>/ and "
                 "{}/<split>/, or name the frames with option split_file and option val_split_file",
                 options.split, (images / options.split).string(), images.string(), images.string(),
                 labels.string());
  }
  ClassesFile classes = read_classes_file(options.classes_file);
  std::vector<LabeledFrame> frames;
  std::set<std::string> names;
  for (const fs::path& file : list_files(images)) {
    const std::string ext = lower(file.extension().string());
    if (ext != ".png" && ext != ".jpg" && ext != ".jpeg") continue;
    LabeledFrame f;
    f.name = file.stem().string();
    PIXOOD_CHECK(names.insert(f.name).second, "folder: two images named '{}' in '{}'", f.name, images.string());
    f.image_path = file.string();
    f.label_path = (labels / (f.name + ".png")).string();
    std::error_code ec;
    PIXOOD_CHECK(fs::is_regular_file(f.label_path, ec), "folder: image '{}' has no label (expected '{}')",
                 f.image_path, f.label_path);
    frames.push_back(std::move(f));
  }
  frames = finish_frames(std::move(frames), options, "folder", images.string());
  return std::make_unique<MappedDataset>(std::move(frames), std::move(classes.names), std::move(classes.lut),
                                         "folder");
}

}  // namespace

DatasetKind parse_dataset_kind(const std::string& name) {
  if (name == "cityscapes") return DatasetKind::Cityscapes;
  if (name == "railsem19") return DatasetKind::RailSem19;
  if (name == "folder") return DatasetKind::Folder;
  fail("unknown dataset kind '{}' (expected cityscapes, railsem19 or folder)", printable(name));
}

const char* dataset_kind_name(DatasetKind kind) {
  switch (kind) {
    case DatasetKind::Cityscapes: return "cityscapes";
    case DatasetKind::RailSem19: return "railsem19";
    case DatasetKind::Folder: return "folder";
  }
  return "?";
}

const std::vector<std::string>& cityscapes_class_names() {
  static const std::vector<std::string> names = {
      "road",   "sidewalk",   "building", "wall",   "fence", "pole",  "traffic light",
      "traffic sign", "vegetation", "terrain", "sky", "person", "rider", "car",
      "truck",  "bus",        "train",    "motorcycle", "bicycle"};
  return names;
}

const std::vector<std::string>& railsem19_class_names() {
  static const std::vector<std::string> names = {
      "road",    "sidewalk", "construction", "tram-track", "fence",    "pole",      "traffic-light",
      "traffic-sign", "vegetation", "terrain", "sky",     "human",    "rail-track", "car",
      "truck",   "trackbed", "on-rails",     "rail-raised", "rail-embedded"};
  return names;
}

uint8_t cityscapes_train_id(int label_id) {
  // labelIds 0..33 (docs/ground-truth.md#cityscapes).
  static constexpr std::array<uint8_t, 34> table = {
      255, 255, 255, 255, 255, 255, 255, 0,   1,   255, 255, 2,   3,   4,   255, 255, 255,
      5,   255, 6,   7,   8,   9,   10,  11,  12,  13,  14,  15,  255, 255, 16,  17,  18};
  return label_id >= 0 && label_id < static_cast<int>(table.size()) ? table[static_cast<size_t>(label_id)]
                                                                      : kIgnoreLabel;
}

std::unique_ptr<TrainingDataset> TrainingDataset::open(DatasetKind kind, const std::string& root,
                                                       const TrainingDatasetOptions& options) {
  std::error_code ec;
  PIXOOD_CHECK(fs::is_directory(root, ec), "{}: missing dataset root '{}'", dataset_kind_name(kind), root);
  switch (kind) {
    case DatasetKind::Cityscapes: return open_cityscapes(root, options);
    case DatasetKind::RailSem19: return open_railsem19(root, options);
    case DatasetKind::Folder: return open_folder(root, options);
  }
  fail("unknown dataset kind");
}

}  // namespace pixood
