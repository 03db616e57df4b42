// The .pixood model file: one safetensors file, its configuration as JSON in the metadata (key "pixood"), its
// tensors the decoder, the prototypes, the Neyman–Pearson model and optionally the backbone. Schema:
// docs/model-format.md.
#pragma once
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/tensor.h"
#include "model/np_model.h"
#include "stages/decoder.h"
#include "stages/preprocess.h"

namespace pixood {

inline constexpr int kModelSchemaVersion = 1;

struct BackboneRef {
  std::string arch;        // named architecture recorded at fit time (informational when the file says "custom")
  std::string path;        // referenced checkpoint, relative to the model file; empty when embedded
  TensorMap embedded;      // the checkpoint's tensors (its own key names) when embedded
  int heads = 0;           // 0: from the checkpoint / named architecture
  std::string pos_interp;  // "" = the checkpoint layout's reference
  std::vector<int> taps;   // 0-based blocks; the decoder sees them concatenated in this order
};

struct PixoodModel {
  BackboneRef backbone;
  int label = 640;  // resolution label S
  Rounding rounding = Rounding::Paper;
  std::array<float, 3> mean = kImagenetMean, std = kImagenetStd;
  std::vector<std::string> classes;
  std::vector<int> eval_classes;     // default classes of `anomaly = 1 − max`
  std::vector<DecoderLayer> decoder;
  std::vector<Tensor> prototypes;    // per class [K_c, D] f32 (valid prototypes only)
  double sim_slope = 0.5;            // sim = 1 / (1 + slope · d)
  int eval_scale_factor = 1;         // bilinear upsampling of features and logits before prototypes / scoring
  double table_max_error = 0;        // the compact tables' bound against the full ones (0 = full tables)
  NpModel np;
  float threshold = 0.5f;            // default overlay threshold on the anomaly score
  nlohmann::json provenance = nlohmann::json::object();  // free-form: what made the file
};

// Reads and validates (schema version, every tensor's presence, dtype and shape, class indices). Errors name the
// file and the key. A referenced backbone path is resolved against the model file's folder (not opened here).
PixoodModel read_model(const std::string& path);
// Writes the file (atomically). Validates first, so an invalid model is never written.
void write_model(const std::string& path, const PixoodModel& model);
// The backbone checkpoint a referenced model points to, as an absolute path (throws if it does not exist).
std::string resolve_backbone_path(const std::string& model_path, const PixoodModel& model);
// Structural checks shared by the reader and the writer.
void validate_model(const PixoodModel& model, const std::string& what);

}  // namespace pixood
