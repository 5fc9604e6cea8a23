#pragma once
// Minimal `--key value` / `--flag` command-line parsing for the blort subcommands.
#include <map>
#include <set>
#include <string>
#include <vector>

#include "blort/core/error.h"

namespace blort::cli {

/// Parsed options of one subcommand; unknown options are rejected with a message.
class Args {
 public:
  /// value_options take one value, flags none. Throws blort::Error on unknown/missing values.
  Args(int argc, char** argv, int first, const std::set<std::string>& value_options,
       const std::set<std::string>& flags);
  bool has(const std::string& key) const { return values_.count(key) || flags_.count(key); }
  std::string get(const std::string& key, const std::string& fallback = "") const;
  std::string require(const std::string& key) const;
  double number(const std::string& key, double fallback) const;
  int integer(const std::string& key, int fallback) const;

 private:
  std::map<std::string, std::string> values_;
  std::set<std::string> flags_;
};

}  // namespace blort::cli
