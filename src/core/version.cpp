// Library version string.
#include "pixood/version.h"

namespace pixood {

const char* version() { return PIXOOD_VERSION; }

}  // namespace pixood
