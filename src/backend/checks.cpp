// The shared refusals of backend/checks.h.
#include "backend/checks.h"

#include <string>

#include "core/check.h"

namespace pixood {

void require_precision(const Backend& backend, Precision precision) {
  if (backend.supports(precision)) return;
  std::string has;
  for (Precision p : all_precisions())
    if (backend.supports(p)) has += (has.empty() ? "" : ", ") + std::string(name(p));
  fail("the {} backend does not compute in {} on this machine (it has: {})", backend.name(), name(precision), has);
}

void require_lut(bool has_lut, Scoring variant, std::string_view what) {
  PIXOOD_CHECK(variant != Scoring::Lut || has_lut, "{}: the model has no LUT for scoring 'lut' (use exact or baseline)",
               what);
}

}  // namespace pixood
