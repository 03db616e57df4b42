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
#include "io/safetensors.h"
#include "model/decoder_layer.h"
#include "model/input_size.h"
#include "model/np_params.h"

namespace pixood {

inline constexpr int kModelSchemaVersion = 1;

struct BackboneRef {
  std::string arch;        // named architecture recorded at fit time (informational when the file says "custom")
  std::string path;        // referenced checkpoint, relative to the model file; empty when embedded
  TensorMap embedded;      // the checkpoint's tensors (its own key names) when embedded
  int heads = 0;           // 0: from the checkpoint / named architecture
  std::string pos_interp;  // "" = the checkpoint layout's reference
  std::vector<int> taps;   // 0-based blocks; the decoder sees them concatenated in this order
  // A referenced file's size and SHA-256 as recorded at write time (write_model fills them from the file);
  // -1 / "" for an embedded backbone or a file written before they were recorded.
  int64_t file_size = -1;
  std::string file_sha256;
};

struct PixoodFile {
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
  NpParams np;
  float threshold = 0.5f;            // default overlay threshold on the anomaly score
  nlohmann::json provenance = nlohmann::json::object();  // free-form: what made the file
};

// Reads, verifies the digests (model_integrity.h; a file without them opens with a warning) and validates
// (schema version, every tensor's presence, dtype and shape, every value's range, finite weights, class indices).
// Errors name the file and the key. A referenced backbone path is resolved against the model file's folder (not
// opened here).
PixoodFile read_model(const std::string& path);
// The model in an already parsed file, validated; no digest check (read_model and `pixood verify` do that first).
PixoodFile model_from_safetensors(const SafetensorsFile& file, const std::string& path);
// Writes the file (atomically) with its digests and, for a referenced backbone, that file's size and SHA-256.
// Validates first, so an invalid model is never written.
void write_model(const std::string& path, const PixoodFile& model);
// The backbone checkpoint a referenced model points to, as an absolute path, checked against the size and digest
// the model recorded (throws if it does not exist or differs; PIXOOD_BACKBONE_DIGEST=skip checks the size only).
std::string resolve_backbone_path(const std::string& model_path, const PixoodFile& model);
// The resolved path, refused unless it is a regular file (missing, a folder, a FIFO: each said so); no digest check.
std::string resolve_backbone_file(const std::string& model_path, const PixoodFile& model);
// The same path without opening it.
std::string backbone_path_of(const std::string& model_path, const PixoodFile& model);
// Structural and value checks shared by the reader and the writer.
void validate_model(const PixoodFile& model, const std::string& what);

// Bounds of the settings a model may carry (beyond them a file is refused as corrupt).
inline constexpr int kMaxClasses = 255;  // class maps are 8-bit
inline constexpr int kMaxModelLabel = kMaxResolutionLabel;
// The image is normalised as (x - mean) / std with x in [0, 1]: within these bounds |normalised| <= 1e6, the bound
// weights have too (core/finite.h kMaxWeightMagnitude); outside them a std of 1e-44 or a mean of 3e38 turns every
// map into NaN.
inline constexpr double kMaxPreprocessMean = 100;
inline constexpr double kMinPreprocessStd = 1e-4;
inline constexpr double kMaxPreprocessStd = 1e4;
inline constexpr double kMaxSimSlope = 1e6;
inline constexpr double kMaxLutCoordinate = 1e9;
inline constexpr int kMaxEvalScaleFactor = 16;
inline constexpr int kMaxLutNodes = 100000;  // per axis

}  // namespace pixood
