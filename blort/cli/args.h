#pragma once
// Minimal `--key value` / `--flag` command-line parsing for the blort subcommands, and the
// input helpers they share (videos, lists).
#include <fstream>
#include <map>
#include <opencv2/videoio.hpp>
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

/// Splits a comma-separated list, dropping empty items.
std::vector<std::string> splitList(const std::string& text);
/// Parses "0,40,80" into frame numbers; throws "<option>: '<item>' is not a frame number (or
/// use 'auto')" for anything else.
std::set<int> parseFrameList(const std::string& spec, const std::string& option);
/// Opens a video file or an image pattern (%04d) with cv::VideoCapture; throws blort::Error
/// naming the path when it is missing or not a video.
cv::VideoCapture openVideoInput(const std::string& path);
/// The first frame of an opened video; throws "<path>: no frames could be read" when empty.
cv::Mat readFirstFrame(cv::VideoCapture& video, const std::string& path);
/// Creates the output CSV and writes its header line; throws "<path>: cannot write output CSV".
std::ofstream openCsvOutput(const std::string& path, const std::string& header);
/// Opens an overlay video of `size` at 30 fps (MJPG for .avi, mp4v otherwise); throws
/// "<path>: cannot write overlay video".
cv::VideoWriter openOverlayVideo(const std::string& path, cv::Size size);

}  // namespace blort::cli
