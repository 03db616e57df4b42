// libFuzzer target: the .pixood loader on arbitrary bytes — the safetensors container, the digests, the
// settings/value checks and the embedded backbone's architecture, each run even when the one before refuses (so
// mutated settings reach the value checks although they break the digest). Only pixood::Error may escape.
#include <cstddef>
#include <cstdint>
#include <span>

#include "io/safetensors.h"
#include "model/backbone_loader.h"
#include "model/model_integrity.h"
#include "model/pixood_file.h"
#include "pixood/error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  pixood::SafetensorsFile f;
  try {
    f = pixood::parse_safetensors(bytes, nullptr, "fuzz.pixood");
  } catch (const pixood::Error&) {
    return 0;
  }
  try {
    (void)pixood::check_integrity(f, "fuzz.pixood");
  } catch (const pixood::Error&) {
  }
  try {
    const pixood::PixoodFile m = pixood::model_from_safetensors(f, "fuzz.pixood");
    pixood::validate_model(m, "fuzz.pixood");  // what write_model checks must hold for what was read
    if (!m.backbone.embedded.empty()) {
      // What Model::open does next: the embedded backbone's architecture and weights (a 0x0 patch kernel passed
      // the model's checks and reached oneDNN).
      pixood::BackboneLoadOptions o;
      o.heads = m.backbone.heads;
      o.sibling_config = false;
      (void)pixood::load_backbone_tensors(m.backbone.embedded, "fuzz.pixood (embedded backbone)", "embedded", o);
    }
  } catch (const pixood::Error&) {
  }
  return 0;
}
