// Small text helpers for parsers: UTF-8 validation and quoting untrusted text in error messages.
#pragma once
#include <string>
#include <string_view>

namespace pixood {

bool valid_utf8(std::string_view s);
// Printable ASCII kept, other bytes as \xNN, cut after max_chars with "...".
std::string printable(std::string_view s, size_t max_chars = 120);

}  // namespace pixood
