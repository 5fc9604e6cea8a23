#include "recognition_io.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "blort/core/error.h"
#include "blort/core/pose_io.h"

namespace blort::cli {

Camera loadCameraFor(const std::string& path, const cv::Size& frame_size) {
  if (!std::filesystem::exists(path)) throw Error(path + ": camera file not found");
  std::ifstream in(path);
  std::string head(512, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  const Camera camera = head.find("<conf>") != std::string::npos
                            ? Camera::fromVispXml(path, frame_size.width, frame_size.height)
                            : Camera::fromFile(path);
  if (frame_size.width != camera.width() || frame_size.height != camera.height())
    throw Error("frames are " + std::to_string(frame_size.width) + "x" +
                std::to_string(frame_size.height) + " but " + path + " says " +
                std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
  return camera;
}

std::vector<std::string> joinMultiValue(int argc, char** argv, const std::string& key) {
  std::vector<std::string> out;
  const std::string option = "--" + key;
  for (int i = 0; i < argc; ++i) {
    out.push_back(argv[i]);
    if (out.back() != option) continue;
    std::string joined;
    while (i + 1 < argc && std::string(argv[i + 1]).rfind("--", 0) != 0)
      joined += (joined.empty() ? "" : ",") + std::string(argv[++i]);
    if (!joined.empty()) out.push_back(joined);
  }
  return out;
}

std::vector<ObjectModel> loadObjects(const std::vector<std::string>& paths) {
  if (paths.empty()) throw Error("--objects: no object given");
  std::vector<ObjectModel> objects;
  for (const std::string& p : paths) objects.push_back(loadObjectModel(p));
  return objects;
}

void writeDetections(const std::string& path, bool json, const std::vector<DetectionRow>& rows,
                     int frames, double ms_per_frame) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write output");
  out.precision(9);
  if (!json) {
    out << "frame,object,tx,ty,tz,qx,qy,qz,qw,confidence\n";
    for (const auto& r : rows)
      out << r.frame << ',' << r.detection.name << ',' << formatPose(r.detection.camera_T_object)
          << ',' << r.detection.confidence << '\n';
  } else {
    out << "{\n  \"frames\": " << frames << ",\n  \"ms_per_frame\": " << ms_per_frame
        << ",\n  \"detections\": [";
    // "t": [tx, ty, tz], "q": [qx, qy, qz, qw] of a camera_T_object.
    auto pose = [&](const Isometry3d& camera_T_object) {
      const Eigen::Vector3d t = camera_T_object.translation();
      const Eigen::Quaterniond q(camera_T_object.linear());
      out << "\"t\": [" << t.x() << ", " << t.y() << ", " << t.z() << "], \"q\": [" << q.x() << ", "
          << q.y() << ", " << q.z() << ", " << q.w() << "]";
    };
    for (size_t i = 0; i < rows.size(); ++i) {
      const Detection& d = rows[i].detection;
      std::string name;
      for (char c : d.name)
        name += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
      out << (i ? "," : "") << "\n    {\"frame\": " << rows[i].frame << ", \"object\": \"" << name
          << "\", ";
      pose(d.camera_T_object);
      out << ", \"confidence\": " << d.confidence << ", \"inliers\": " << d.inliers
          << ", \"detected\": " << d.detected << ", \"outline_support\": " << d.outline_support
          << ", \"alternatives\": [";
      for (size_t k = 0; k < d.alternatives.size(); ++k) {
        out << (k ? ", {" : "{");
        pose(d.alternatives[k]);
        out << "}";
      }
      out << "]}";
    }
    out << "\n  ]\n}\n";
  }
  if (!out) throw Error(path + ": write error");
}

}  // namespace blort::cli
