// pixood::Model — a loaded .pixood model (docs/model-format.md) and its backbone, immutable and shared.
//
// Contract:
// - open() reads the model file and its backbone (embedded or referenced) once, checks every tensor against the
//   architecture and the head's shapes. Errors are pixood::Error naming the file and key.
// - session() makes a pixood::Session. Weights are prepared for a (backend, precision) pair on the first Session
//   that asks for it (packed, converted, uploaded) and shared by every later Session of that pair; the Model
//   owns them. Any number of Sessions, from any threads.
// - Copies of a Model are handles to the same loaded model (cheap; the last one releases it). A Session keeps
//   its Model alive.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "pixood/backbone.h"
#include "pixood/options.h"
#include "pixood/session.h"

namespace pixood {

struct ModelInfo {
  std::string path;
  std::vector<std::string> classes;
  std::vector<int> eval_classes;  // the model's defaults
  std::vector<int> taps;
  int label = 0;                  // the model's resolution label
  Rounding rounding = Rounding::Paper;
  float threshold = 0;            // default overlay threshold
  int eval_scale_factor = 1;
  BackboneInfo backbone;
};

class Model {
 public:
  static Model open(const std::string& path);

  const ModelInfo& info() const;
  // Throws pixood::Error for options the model or this build cannot honour (an unknown class, a backend this
  // build lacks, a precision the backend does not compute, a negative label or thread count).
  Session session(const SessionOptions& options = {}) const;
  // Bytes of the weights prepared so far, over all (backend, precision) pairs.
  size_t prepared_bytes() const;

 private:
  friend class Session;
  struct Impl;
  explicit Model(std::shared_ptr<const Impl> impl);
  std::shared_ptr<const Impl> impl_;
};

}  // namespace pixood
