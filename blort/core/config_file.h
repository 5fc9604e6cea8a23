#pragma once
// Typed reading and writing of flat YAML configuration files (cv::FileStorage), shared by every
// module's Config::load/save so that all configs report bad files and bad keys the same way.
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>

#include "blort/core/error.h"

namespace blort {

/// Opens a YAML file for reading; throws blort::Error "<path>: cannot open <what>" or "<path>:
/// cannot parse <what> (expected YAML)".
/// A file without OpenCV's "%YAML:1.0" first line (plain YAML, as people write it by hand) is
/// read as if it had one; JSON, XML and gzipped (.gz) FileStorage files are read as they are.
inline cv::FileStorage openConfigForRead(const std::string& path, const std::string& what) {
  cv::FileStorage fs;
  const bool compressed = path.size() > 3 && path.compare(path.size() - 3, 3, ".gz") == 0;
  if (compressed) {  // OpenCV decompresses by name; such files come from OpenCV, with the header
    try {
      if (fs.open(path, cv::FileStorage::READ)) return fs;
    } catch (const std::exception&) {
    }
    throw Error(path + ": cannot open or parse " + what);
  }
  std::ifstream in(path, std::ios::binary);
  // A directory opens as a stream on Linux and reads as empty: it must not pass for an empty
  // file (all defaults).
  std::error_code ec;
  if (!in || std::filesystem::is_directory(path, ec)) throw Error(path + ": cannot open " + what);
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error(path + ": cannot read " + what);
  std::string content = text.str();
  const size_t first = content.find_first_not_of(" \t\r\n");
  const bool other_format =
      first != std::string::npos && (content[first] == '<' || content[first] == '{');
  if (!other_format && content.compare(0, 5, "%YAML") != 0) content = "%YAML:1.0\n" + content;
  try {
    if (fs.open(content, cv::FileStorage::READ | cv::FileStorage::MEMORY)) return fs;
  } catch (const std::exception&) {
  }
  throw Error(path + ": cannot parse " + what + " (expected YAML)");
}

/// Opens a YAML file for writing; throws blort::Error "<path>: cannot write <what>".
inline cv::FileStorage openConfigForWrite(const std::string& path, const std::string& what) {
  cv::FileStorage fs;
  try {
    if (fs.open(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML)) return fs;
  } catch (const std::exception&) {
  }
  throw Error(path + ": cannot write " + what);
}

/// Visitor that fills a field from its key when the key is present (others keep their value);
/// a value of the wrong type throws blort::Error naming the file and the key.
struct ConfigReader {
  const cv::FileStorage& fs;
  const std::string& path;
  template <typename T>
  void operator()(const char* key, T& value) const {
    const cv::FileNode node = fs[key];
    if (node.empty()) return;
    if constexpr (std::is_same_v<T, std::string>) {
      if (!node.isString()) throw Error(path + ": '" + key + "' must be a string");
      value = static_cast<std::string>(node);
    } else if constexpr (std::is_same_v<T, bool>) {
      if (!node.isInt()) throw Error(path + ": '" + key + "' must be 0 or 1");
      value = static_cast<int>(node) != 0;
    } else if constexpr (std::is_same_v<T, unsigned>) {
      if (!node.isInt() || static_cast<int>(node) < 0)
        throw Error(path + ": '" + key + "' must be a non-negative integer");
      value = static_cast<unsigned>(static_cast<int>(node));
    } else if constexpr (std::is_same_v<T, int>) {
      if (!node.isInt()) throw Error(path + ": '" + key + "' must be an integer");
      value = static_cast<int>(node);
    } else {
      if (!node.isReal() && !node.isInt()) throw Error(path + ": '" + key + "' must be a number");
      value = static_cast<T>(static_cast<double>(node));
    }
  }
};

/// Visitor that writes a field under its key (bools and unsigned as ints, floats as doubles).
struct ConfigWriter {
  cv::FileStorage& fs;
  template <typename T>
  void operator()(const char* key, const T& value) const {
    if constexpr (std::is_same_v<T, unsigned> || std::is_same_v<T, bool>)
      fs << key << static_cast<int>(value);
    else if constexpr (std::is_same_v<T, float>)
      fs << key << static_cast<double>(value);
    else
      fs << key << value;
  }
};

/// Visitor that only records the keys a Config has.
struct ConfigKeys {
  std::set<std::string>& keys;
  template <typename T>
  void operator()(const char* key, const T&) const {
    keys.insert(key);
  }
};

/// Reads a Config from a YAML file through visit_fields(config, visitor) (one call per key; keys
/// not in the file keep their defaults) and validates it; errors name the file. A key the
/// Config does not have is an error (a misspelt key would otherwise be ignored silently).
template <typename Config, typename VisitFields>
Config loadConfigFile(const std::string& path, const std::string& what, VisitFields visit_fields) {
  const cv::FileStorage fs = openConfigForRead(path, what);
  Config config;
  std::set<std::string> known;
  visit_fields(config, ConfigKeys{known});
  const cv::FileNode root = fs.root();
  if (root.isMap())
    for (const std::string& key : root.keys())
      if (!known.count(key)) throw Error(path + ": unknown key '" + key + "' in " + what);
  visit_fields(config, ConfigReader{fs, path});
  try {
    config.validate();
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
  return config;
}

/// Writes every key of a Config that visit_fields(config, visitor) lists.
template <typename Config, typename VisitFields>
void saveConfigFile(const Config& config, const std::string& path, const std::string& what,
                    VisitFields visit_fields) {
  cv::FileStorage fs = openConfigForWrite(path, what);
  Config copy = config;  // the field table takes mutable references (it also serves reading)
  visit_fields(copy, ConfigWriter{fs});
}

}  // namespace blort
