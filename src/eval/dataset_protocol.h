// An evaluation benchmark as pixood reads it: its layout, subsets, protocols and ground-truth conversion, one
// implementation per file under eval/datasets/, registered by name (datasets.cpp). docs/eval.md "Adding a dataset".
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "eval/datasets.h"
#include "eval/segment_metrics.h"
#include "pixood/image.h"

namespace pixood::eval {

// The options besides root and subset that a dataset reads; the others are refused for it (check_dataset_inputs).
struct DatasetInputs {
  bool roi = false;          // EvalDatasetOptions::roi_path
  bool mask_map = false;     // EvalDatasetOptions::mask_map
  bool mask_suffix = false;  // EvalDatasetOptions::mask_suffix
  bool laf_root = false;     // EvalDatasetOptions::laf_root
};

// What list() found under the root.
struct DatasetListing {
  std::string subset;                   // the subset listed (the default when none was asked for)
  std::string layout;                   // the layout found, for the report
  std::vector<EvalFrame> frames;        // in evaluation order; ids unique (EvalDataset::open checks)
  std::vector<std::string> roi_labels;  // the label files a derived ROI comes from (needs_roi), else empty
  int64_t unlabeled = 0;                // images without a label file (never evaluated, counted in the report)
  std::optional<MaskMap> mask_map;      // set: ground_truth's default maps raw values through it
};

class DatasetProtocol {
 public:
  virtual ~DatasetProtocol() = default;

  // The registry name: `pixood eval --dataset NAME`, EvalOptions::dataset, report.json's "dataset".
  virtual std::string_view name() const = 0;
  // The protocols; the first is the default.
  virtual std::vector<std::string> protocols() const = 0;
  // The segment size filters when none is asked for.
  virtual Track default_track() const = 0;
  virtual DatasetInputs inputs() const { return {}; }

  // Lists the frames of `root` (an existing folder). Errors name the layout expected and the file at fault: a
  // missing layout folder, a label without its image where the layout needs both, an unknown subset.
  virtual DatasetListing list(const std::string& root, const EvalDatasetOptions& options) const = 0;
  // One line per protocol for the report: what is negative, positive and void.
  virtual std::string describe_protocol(std::string_view protocol, const EvalDataset& dataset) const = 0;
  // Whether these protocols need the ROI (EvalDataset::roi: --roi, or derived from listing.roi_labels).
  virtual bool needs_roi(std::span<const std::string> /*protocols*/) const { return false; }
  // The ground truth of one label file under each protocol; out[k] has its width and height set. The default:
  // listing.mask_map's mapping of single-valued masks, or, without a map, 0 / 1 kept and every other value void.
  virtual void ground_truth(const EvalDataset& dataset, const std::string& file, const RawImage& raw,
                            const std::vector<uint16_t>& values, std::span<const std::string> protocols,
                            std::vector<GroundTruth>& out) const;
  // The ROI derived from listing.roi_labels when needs_roi and no roi option was given; the default refuses.
  virtual RoiMask derive_roi(std::span<const std::string> labels,
                             const std::function<void(int64_t, int64_t)>& progress) const;
  // How derive_roi works, in words: the report's and the ROI cache's record of it ("" = no derived ROI).
  virtual std::string roi_derivation() const { return {}; }
  // The dataset's own keys of the report's dataset section (LaF: "roi").
  virtual void describe(const EvalDataset& /*dataset*/, nlohmann::json& /*out*/) const {}
};

// The dataset registered under `name`; an Error naming the registered ones otherwise.
const DatasetProtocol& find_dataset(std::string_view name);
// Every registered name, built-in datasets first in their documented order.
std::vector<std::string> dataset_names();
// Adds a dataset at run time (tests, programs embedding pixood); an Error if the name is taken.
void register_dataset(std::unique_ptr<DatasetProtocol> dataset);

// The names the options have where they are reported: the library's field names, or the CLI's flags.
struct DatasetInputNames {
  std::string_view roi = "roi", mask_map = "mask_map", mask_suffix = "mask_suffix", laf_root = "laf_root";
};
// An option given for a dataset that does not read it: "mask_map applies to osdar_ar and folder only".
void check_dataset_inputs(const DatasetProtocol& dataset, const EvalDatasetOptions& options,
                          const DatasetInputNames& names = {});
// Protocols the dataset lacks: "{what} road: folder has the protocol(s) labels".
void check_protocols(const DatasetProtocol& dataset, std::span<const std::string> protocols,
                     std::string_view what = "protocol");

}  // namespace pixood::eval
