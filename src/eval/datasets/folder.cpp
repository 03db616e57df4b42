// Dataset `folder`: any images/ + masks/ folder pair (masks/<rel><suffix>.png), mask values mapped by the mask map
// (default 0:0,1:1,*:255).
#include <fmt/format.h>

#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace {

class FolderDataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "folder"; }
  std::vector<std::string> protocols() const override { return {"labels"}; }
  Track default_track() const override { return Track::Anomaly; }
  DatasetInputs inputs() const override { return {.mask_map = true, .mask_suffix = true}; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override {
    return list_mask_folders(root, name(), "images/ + masks/", o, "0:0,1:1,*:255", o.mask_suffix);
  }
  std::string describe_protocol(std::string_view, const EvalDataset& d) const override {
    return fmt::format("masks: mask values mapped by {}", d.mask_map() ? d.mask_map()->text() : "?");
  }
};

}  // namespace

const DatasetProtocol& folder_dataset() { return dataset_instance<FolderDataset>(); }

}  // namespace pixood::eval
