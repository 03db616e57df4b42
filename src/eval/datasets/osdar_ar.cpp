// Dataset `osdar_ar`, OSDaR-AR: images/<seq>/<frame>.png + masks/<seq>/<frame>.png, mask values mapped by the
// mask map (default 0:0,*:1: any non-zero value is an obstacle); evaluated full frame.
#include <fmt/format.h>

#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace {

class OsdarArDataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "osdar_ar"; }
  std::vector<std::string> protocols() const override { return {"full"}; }
  Track default_track() const override { return Track::Obstacle; }
  DatasetInputs inputs() const override { return {.mask_map = true}; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override {
    return list_mask_folders(root, name(), "images/<seq>/<frame> + masks/<seq>/<frame>.png", o, "0:0,*:1", "");
  }
  std::string describe_protocol(std::string_view, const EvalDataset& d) const override {
    return fmt::format("full frame: mask values mapped by {}", d.mask_map() ? d.mask_map()->text() : "?");
  }
};

}  // namespace

const DatasetProtocol& osdar_ar_dataset() { return dataset_instance<OsdarArDataset>(); }

}  // namespace pixood::eval
