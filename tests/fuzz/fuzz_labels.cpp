// libFuzzer target: the evaluation datasets' label readers. The first byte picks a layout (LostAndFound,
// Fishyscapes LaF, SMIYC RoadAnomaly21, folder with a mask map), the bytes up to the first newline are the mask
// map (folder) and the rest is the label file, written into that layout in a scratch folder; then the dataset is
// listed and the frame's ground truth read under every protocol (LaF: with the ROI derived from it, and the file
// also read as an ROI mask). Only pixood::Error may escape.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "eval/datasets.h"
#include "eval/datasets/laf.h"
#include "pixood/error.h"

namespace {

namespace fs = std::filesystem;

struct Layout {
  std::string dataset;  // a registered dataset name
  fs::path root, label;
};

void touch(const fs::path& p) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << "x";
}

// The scratch folder, removed when the process exits.
struct Scratch {
  fs::path path = (fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path()) /
                  ("pixood-fuzz-labels-" + std::to_string(::getpid()));
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::vector<Layout> make_layouts() {
  static Scratch scratch;
  const fs::path& base = scratch.path;
  const std::string fid = "04_Maurener_Weg_8_000000_000030";
  std::vector<Layout> l = {
      {"laf", base / "laf", base / "laf/gtCoarse/test/04_Maurener_Weg_8" / (fid + "_gtCoarse_labelIds.png")},
      {"fs_laf", base / "fs_laf", base / "fs_laf/fishyscapes_lostandfound" / ("0000_" + fid + "_labels.png")},
      {"ra21", base / "ra21", base / "ra21/labels_masks/frame_labels_semantic.png"},
      {"folder", base / "folder", base / "folder/masks/a.png"},
  };
  touch(base / "laf/leftImg8bit/test/04_Maurener_Weg_8" / (fid + "_leftImg8bit.png"));
  fs::create_directories(base / "fs_laf/laf_images");
  touch(base / "ra21/images/frame.jpg");
  touch(base / "folder/images/a.png");
  for (const Layout& x : l) touch(x.label);
  return l;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<Layout> layouts = make_layouts();
  if (size < 1) return 0;
  const Layout& l = layouts[data[0] % layouts.size()];
  size_t nl = 1;
  while (nl < size && nl < 65 && data[nl] != '\n') ++nl;
  const std::string map_text(reinterpret_cast<const char*>(data + 1), nl - 1);
  const size_t body = nl < size ? nl + 1 : size;
  {
    std::ofstream f(l.label, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data + body), static_cast<std::streamsize>(size - body));
  }
  try {
    pixood::eval::EvalDatasetOptions o;
    if (l.dataset == "folder") o.mask_map = pixood::eval::MaskMap::parse(map_text);
    pixood::eval::EvalDataset d = pixood::eval::EvalDataset::open(l.dataset, l.root.string(), o);
    std::vector<std::string> protocols = d.protocols();
    if (d.needs_derived_roi(protocols)) d.set_roi(d.derive_roi());
    const std::vector<pixood::eval::GroundTruth> gt = d.ground_truth(0, protocols);
    for (const auto& g : gt)
      if (g.labels.size() != static_cast<size_t>(g.width) * static_cast<size_t>(g.height)) __builtin_trap();
  } catch (const pixood::Error&) {
  }
  if (l.dataset == "laf") {
    try {
      (void)pixood::eval::read_roi(l.label.string());
    } catch (const pixood::Error&) {
    }
  }
  return 0;
}
