// Library version (from CMake's project version).
#pragma once

namespace pixood {

const char* version();

}  // namespace pixood
