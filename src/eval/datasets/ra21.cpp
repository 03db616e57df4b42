// Dataset `ra21`, SMIYC RoadAnomaly21 (`dataset_AnomalyTrack`): images/<fid>.jpg + labels_masks/; no subsets.
#include "core/check.h"
#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace {

class Ra21Dataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "ra21"; }
  std::vector<std::string> protocols() const override { return {"labels"}; }
  Track default_track() const override { return Track::Anomaly; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override {
    const std::string subset = o.subset.empty() ? "all" : o.subset;
    PIXOOD_CHECK(subset == "all", "ra21: unknown subset '{}' (all)", subset);
    return list_smiyc_track(root, name(), {".jpg", ".jpeg", ".png", ".webp"}, subset,
                            [](std::string_view) { return true; });
  }
  std::string describe_protocol(std::string_view, const EvalDataset&) const override {
    return "SMIYC labels_semantic: 0 = usual, 1 = anomaly, anything else void";
  }
};

}  // namespace

const DatasetProtocol& ra21_dataset() { return dataset_instance<Ra21Dataset>(); }

}  // namespace pixood::eval
