// pixood-export.json: everything a runtime needs outside the exported graphs (schema in docs/deploy.md).
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "model/backbone_loader.h"
#include "model/pixood_file.h"
#include "export/export.h"
#include "stages/preprocess.h"

namespace pixood {

inline constexpr int kExportManifestVersion = 1;

struct ManifestIo {
  std::string name;
  std::vector<int64_t> shape;
};
struct ManifestGraph {
  std::string file, role;
  std::vector<ManifestIo> inputs, outputs;
};

struct ExportManifest {
  ExportOptions options;
  int label = 0;
  InputSize net;
  std::vector<int> classes;  // the anomaly map's classes
  uint64_t model_fingerprint = 0;
  uint64_t backbone_fingerprint = 0;  // of a referenced checkpoint file; 0 when embedded
  int grid_h = 0, grid_w = 0, head_h = 0, head_w = 0;
  std::vector<ManifestGraph> graphs;
  std::string reference_image;
  std::vector<std::string> reference_files;
};

nlohmann::ordered_json manifest_json(const PixoodFile& model, const LoadedBackbone& backbone, const ExportManifest& m);

}  // namespace pixood
