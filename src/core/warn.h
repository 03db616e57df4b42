// Warnings the library gives without failing (a model file without digests, a skipped check): printed once per
// distinct message as "warning: ..." on stderr, or handed to a sink (tests, GUIs).
#pragma once
#include <functional>
#include <string>

namespace pixood {

void warn(const std::string& message);
// Replaces the sink (nullptr restores stderr) and forgets which messages were given; returns the previous sink.
using WarningSink = std::function<void(const std::string&)>;
WarningSink set_warning_sink(WarningSink sink);

}  // namespace pixood
