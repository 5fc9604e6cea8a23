#pragma once
// Error type thrown by every blort API on bad input or failed resources.
#include <stdexcept>
#include <string>

namespace blort {

/// One-line, user-facing error: names the file or parameter and the problem.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace blort
