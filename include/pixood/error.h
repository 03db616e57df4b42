// pixood's one exception type: every failure the user can cause (bad file, bad key, bad option) is an Error
// whose message names what is wrong and where (file, key, option).
#pragma once
#include <stdexcept>
#include <string>

namespace pixood {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace pixood
