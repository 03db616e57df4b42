// What pixood::Model and pixood::Session share inside the library: the loaded model, and its prepared weights per
// (backend, precision).
#pragma once
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "model/pixood_file.h"
#include "pixood/model.h"
#include "stages/frame.h"

namespace pixood {

struct Model::Impl {
  std::string path;
  // The head's weights (owned copies) and settings; the backbone's tensors are not kept: each preparation reads
  // them from the file again, so that no second copy of the weights stays in memory after it.
  PixoodFile head;
  ModelInfo info;
  // An embedded backbone's tensors_fingerprint as opened: a preparation refuses the file if it has changed since.
  uint64_t embedded_fingerprint = 0;

  mutable std::mutex mutex;
  mutable std::map<std::pair<BackendKind, Precision>, std::shared_ptr<const PreparedNetwork>> prepared;

  // Prepared on first use, then shared. Thread-safe.
  std::shared_ptr<const PreparedNetwork> prepare(BackendKind backend, Precision precision) const;
};

}  // namespace pixood
