// blort detect: basic-shape detection (cuboids, cylinders, cones) on a known ground plane;
// writes shapes.json with camera_T_object, dimensions and a closed mesh per shape.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "args.h"
#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/detector/detector.h"
#include "commands.h"

namespace blort::cli {
namespace {

namespace fs = std::filesystem;

const char* kDetectHelp =
    "usage: blort detect --camera C.yaml --ground G.yaml (--image I | --video V)\n"
    "                    --out shapes.json [options]\n\n"
    "  --camera C        OpenCV YAML/XML intrinsics or a ViSP tracker XML with <camera>\n"
    "  --ground G        OpenCV YAML with world_T_camera (4x4 opencv-matrix); the ground is the\n"
    "                    world plane z = 0, z up\n"
    "  --image I         one image\n"
    "  --video V         anything cv::VideoCapture opens (e.g. frames/%04d.png); one shape\n"
    "                    list per frame under \"frames\" (the ground pose is the same for all)\n"
    "  --budget-ms T     processing time per image, edge detection included [300]\n"
    "  --target N        stop early once N shapes are found [0: off]\n"
    "  --config cfg.yaml detector parameters (see README)\n"
    "  --out shapes.json result; meshes are written next to it as <stem>_<frame>_<i>.obj\n"
    "  --overlay out.png overlay of the detected shapes (first frame for a video)\n"
    "  --max-frames N    stop after N frames of a video\n"
    "  --quiet           no progress output\n";

Camera loadCamera(const std::string& path, const cv::Size& size) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".xml") {
    // A ViSP tracker XML has <camera><px>...; an OpenCV XML has camera_matrix.
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    if (ss.str().find("<px>") != std::string::npos)
      return Camera::fromVispXml(path, size.width, size.height);
  }
  return Camera::fromFile(path);
}

std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

/// JSON list of the shapes of one image; writes each mesh as OBJ.
std::string shapesJson(const detector::DetectionResult& r, const fs::path& out_path, int frame,
                       const std::string& indent) {
  std::ostringstream o;
  o << "[";
  for (size_t i = 0; i < r.shapes.size(); ++i) {
    const detector::DetectedShape& s = r.shapes[i];
    const fs::path mesh_path =
        out_path.parent_path() /
        (out_path.stem().string() + (frame >= 0 ? "_" + std::to_string(frame) : std::string()) +
         "_" + std::to_string(i) + ".obj");
    saveMeshObj(s.mesh, mesh_path.string());
    const Eigen::Vector3d t = s.camera_T_object.translation();
    const Eigen::Quaterniond q(s.camera_T_object.linear());
    o << (i ? "," : "") << "\n"
      << indent << "  {\"type\": \"" << detector::toString(s.type) << "\", "
      << "\"tx\": " << jsonNumber(t.x()) << ", \"ty\": " << jsonNumber(t.y())
      << ", \"tz\": " << jsonNumber(t.z()) << ", \"qx\": " << jsonNumber(q.x())
      << ", \"qy\": " << jsonNumber(q.y()) << ", \"qz\": " << jsonNumber(q.z())
      << ", \"qw\": " << jsonNumber(q.w()) << ", \"dimensions\": [";
    if (s.type == detector::ShapeType::Cuboid)
      o << jsonNumber(s.dimensions.x()) << ", " << jsonNumber(s.dimensions.y()) << ", "
        << jsonNumber(s.dimensions.z());
    else
      o << jsonNumber(s.dimensions.x()) << ", " << jsonNumber(s.dimensions.y());
    const Eigen::Vector3d w = s.world_T_object.translation();
    o << "], \"score\": " << jsonNumber(s.score) << ", \"found_ms\": " << jsonNumber(s.found_ms)
      << ", \"reprojection_px\": " << jsonNumber(s.reprojection_px) << ", \"world_xyz\": ["
      << jsonNumber(w.x()) << ", " << jsonNumber(w.y()) << ", " << jsonNumber(w.z())
      << "], \"mesh\": " << jsonString(mesh_path.string()) << "}";
  }
  o << (r.shapes.empty() ? "]" : "\n" + indent + "]");
  return o.str();
}

}  // namespace

int runDetect(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kDetectHelp);
      return 0;
    }
  const Args args(argc, argv, 2,
                  {"camera", "ground", "image", "video", "budget-ms", "target", "config", "out",
                   "overlay", "max-frames"},
                  {"quiet"});
  const bool quiet = args.has("quiet");
  if (args.has("image") == args.has("video")) throw Error("give exactly one of --image, --video");
  const fs::path out_path = args.require("out");
  const Isometry3d world_T_camera = detector::loadWorldTCamera(args.require("ground"));
  detector::DetectorConfig config = args.has("config")
                                        ? detector::DetectorConfig::load(args.get("config"))
                                        : detector::DetectorConfig();
  config.budget_ms = args.number("budget-ms", config.budget_ms);
  config.target_shapes = args.integer("target", config.target_shapes);
  config.validate();
  const int max_frames = args.integer("max-frames", 0);

  std::vector<cv::Mat> frames;
  cv::VideoCapture video;
  cv::Mat first;
  if (args.has("image")) {
    const std::string path = args.get("image");
    first = cv::imread(path, cv::IMREAD_COLOR);
    if (first.empty()) throw Error(path + ": cannot read image");
  } else {
    const std::string path = args.get("video");
    if (!video.open(path) || !video.read(first) || first.empty())
      throw Error(path + ": cannot read video");
  }
  const Camera camera = loadCamera(args.require("camera"), first.size());
  if (camera.width() != first.cols || camera.height() != first.rows)
    throw Error(cv::format("%s: camera is %dx%d but the images are %dx%d",
                           args.get("camera").c_str(), camera.width(), camera.height(), first.cols,
                           first.rows));
  const Undistorter undistort(camera);
  const detector::Detector det(camera, config);
  if (!out_path.parent_path().empty()) fs::create_directories(out_path.parent_path());

  std::ofstream out(out_path);
  if (!out) throw Error(out_path.string() + ": cannot write");
  cv::Mat frame = first;
  int index = 0;
  size_t total = 0;
  const bool is_video = args.has("video");
  if (is_video) out << "{\"frames\": [";
  for (;;) {
    cv::Mat undistorted;
    undistort.apply(frame, undistorted);
    auto session = det.start(undistorted, world_T_camera);
    session.runUntil(config.budget_ms);
    const detector::DetectionResult r = session.result();
    total += r.shapes.size();
    if (is_video)
      out << (index ? "," : "") << "\n  {\"frame\": " << index
          << ", \"shapes\": " << shapesJson(r, out_path, index, "  ") << "}";
    else
      out << "{\"shapes\": " << shapesJson(r, out_path, -1, "") << "}\n";
    if (index == 0 && args.has("overlay")) {
      const std::string ov = args.get("overlay");
      if (!cv::imwrite(ov, detector::drawDetections(undistorted, camera, r)))
        throw Error(ov + ": cannot write overlay");
    }
    if (!quiet)
      std::fprintf(stderr, "frame %d: %zu shapes (%zu lines, %zu quads, %zu ellipses, %.0f ms)\n",
                   index, r.shapes.size(), r.lines, r.quads, r.ellipses, r.elapsed_ms);
    ++index;
    if (!is_video || (max_frames > 0 && index >= max_frames)) break;
    if (!video.read(frame) || frame.empty()) break;
    if (frame.size() != first.size())
      throw Error("video frame " + std::to_string(index) + " changes size");
  }
  if (is_video) out << "\n]}\n";
  if (!out) throw Error(out_path.string() + ": write failed");
  if (!quiet)
    std::fprintf(stderr, "wrote %s (%zu shapes in %d frame(s))\n", out_path.c_str(), total, index);
  return 0;
}

}  // namespace blort::cli
