// The shared oneDNN engine/stream and bf16 staging.
#include "backend/cpu/onednn_context.h"


namespace pixood::cpu {

OneDnnContext& OneDnnContext::get() {
  static OneDnnContext ctx;
  return ctx;
}


}  // namespace pixood::cpu
