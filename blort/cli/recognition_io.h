#pragma once
// Shared input/output of the learning and recognition subcommands (learn, recognize,
// track --objects): cameras, videos, multi-value options and detection files.
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "args.h"
#include "blort/core/camera.h"
#include "blort/recognizer/object_model.h"
#include "blort/recognizer/recognizer.h"

namespace blort::cli {

/// OpenCV YAML/XML camera, or a ViSP tracker XML (needs the frame size). Checks the frame size.
Camera loadCameraFor(const std::string& path, const cv::Size& frame_size);
/// argv with the values following `--key` up to the next option joined by commas into one
/// value (so `--objects a b c` works with Args).
std::vector<std::string> joinMultiValue(int argc, char** argv, const std::string& key);
/// Loads every object directory in the list; throws naming the first bad one.
std::vector<ObjectModel> loadObjects(const std::vector<std::string>& paths);

/// One detection row of recognize's output.
struct DetectionRow {
  long frame = 0;
  Detection detection;
};
/// Writes rows as CSV (frame,object,tx,ty,tz,qx,qy,qz,qw,confidence) or JSON.
void writeDetections(const std::string& path, bool json, const std::vector<DetectionRow>& rows,
                     int frames, double ms_per_frame);

}  // namespace blort::cli
