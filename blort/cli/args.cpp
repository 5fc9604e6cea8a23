#include "args.h"

#include <climits>
#include <cmath>
#include <filesystem>
#include <sstream>

namespace blort::cli {

Args::Args(int argc, char** argv, int first, const std::set<std::string>& value_options,
           const std::set<std::string>& flags) {
  for (int i = first; i < argc; ++i) {
    std::string key = argv[i];
    if (key.rfind("--", 0) != 0)
      throw Error("unexpected argument '" + key + "' (options start with --)");
    key = key.substr(2);
    const auto eq = key.find('=');
    if (eq != std::string::npos) {
      const std::string name = key.substr(0, eq);
      if (!value_options.count(name)) throw Error("unknown option --" + name);
      values_[name] = key.substr(eq + 1);
    } else if (flags.count(key)) {
      flags_.insert(key);
    } else if (value_options.count(key)) {
      if (i + 1 >= argc) throw Error("option --" + key + " needs a value");
      values_[key] = argv[++i];
    } else {
      throw Error("unknown option --" + key);
    }
  }
}

std::string Args::get(const std::string& key, const std::string& fallback) const {
  const auto it = values_.find(key);
  return it == values_.end() ? fallback : it->second;
}

std::string Args::require(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) throw Error("missing required option --" + key);
  return it->second;
}

double Args::number(const std::string& key, double fallback) const {
  if (!values_.count(key)) return fallback;
  try {
    size_t used = 0;
    const double v = std::stod(values_.at(key), &used);
    if (used != values_.at(key).size()) throw std::invalid_argument("");
    return v;
  } catch (const std::exception&) {
    throw Error("option --" + key + ": '" + values_.at(key) + "' is not a number");
  }
}

int Args::integer(const std::string& key, int fallback) const {
  const double v = number(key, fallback);
  // Range check first: casting NaN or an out-of-range double to int is undefined behaviour.
  if (!(v >= INT_MIN && v <= INT_MAX) || v != std::trunc(v))
    throw Error("option --" + key + " must be an integer");
  return static_cast<int>(v);
}

std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::set<int> parseFrameList(const std::string& spec, const std::string& option) {
  std::set<int> frames;
  for (const std::string& item : splitList(spec)) {
    try {
      size_t used = 0;
      const int f = std::stoi(item, &used);
      if (used != item.size() || f < 0) throw std::invalid_argument("");
      frames.insert(f);
    } catch (const std::exception&) {
      throw Error(option + ": '" + item + "' is not a frame number (or use 'auto')");
    }
  }
  return frames;
}

cv::VideoCapture openVideoInput(const std::string& path) {
  const bool is_pattern = path.find('%') != std::string::npos;
  if (!is_pattern && !std::filesystem::exists(path)) throw Error(path + ": video file not found");
  cv::VideoCapture capture;
  try {
    capture.open(path, is_pattern ? cv::CAP_IMAGES : cv::CAP_ANY);
  } catch (const cv::Exception&) {
    // reported below: a file OpenCV cannot open is "not a video"
  }
  if (!capture.isOpened())
    throw Error(path + ": cannot open video (not a video or image sequence)");
  return capture;
}

cv::Mat readFirstFrame(cv::VideoCapture& video, const std::string& path) {
  cv::Mat frame;
  if (!video.read(frame) || frame.empty()) throw Error(path + ": no frames could be read");
  return frame;
}

std::ofstream openCsvOutput(const std::string& path, const std::string& header) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write output CSV");
  out << header << "\n";
  return out;
}

cv::VideoWriter openOverlayVideo(const std::string& path, cv::Size size) {
  const bool avi = std::filesystem::path(path).extension() == ".avi";
  const int fourcc = avi ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G')
                         : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
  cv::VideoWriter overlay(path, fourcc, 30.0, size);
  if (!overlay.isOpened()) throw Error(path + ": cannot write overlay video");
  return overlay;
}

}  // namespace blort::cli
