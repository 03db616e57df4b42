// The exporter behind pixood::export_onnx (src/export/export.h), on a model already in memory.
#pragma once
#include "model/backbone_loader.h"
#include "model/pixood_file.h"
#include "export/export.h"

namespace pixood {

// `model` and `backbone` as read from options.model_path (which still names the file: the manifest's fingerprint
// and the reference outputs use it).
ExportResult export_model(const PixoodFile& model, const LoadedBackbone& backbone, const ExportOptions& options);

}  // namespace pixood
