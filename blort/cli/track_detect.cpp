// blort track --detect: tracking without models or initial poses; the basic-shape detector
// finds the cuboids/cylinders/cones on the ground and every detected shape is tracked.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/videoio.hpp>

#include "args.h"
#include "blort/core/pose_io.h"
#include "blort/detector/detect_and_track.h"
#include "commands.h"
#include "recognition_io.h"

namespace blort::cli {
namespace {

const char* kTrackDetectHelp =
    "usage: blort track --detect --camera C.yaml --ground G.yaml --video V --out poses.csv\n"
    "                   [options]\n\n"
    "Detects basic shapes (cuboids, cylinders, cones) standing on the ground plane in the first\n"
    "frame, starts a track for each (lifted mesh, detected pose, colour texture captured from\n"
    "that frame) and re-runs detection every --detect-every frames to pick up new objects; a\n"
    "detection whose 3D centre lies within half an object size of a tracked object is the same\n"
    "object (a LOST track is re-started from it). One CSV for all objects:\n"
    "  frame,tx,ty,tz,qx,qy,qz,qw,confidence,state,object\n"
    "one row per frame and object from the frame the object was detected on; object is the\n"
    "object's number (0, 1, ... in order of detection); poses are camera_T_object with the\n"
    "object origin at the shape's centre (meshes: --save-models).\n\n"
    "  --detect               this mode\n"
    "  --camera C             OpenCV YAML/XML camera or ViSP tracker XML\n"
    "  --ground G             OpenCV YAML with world_T_camera (4x4 opencv-matrix) of the first\n"
    "                         frame; ground = world plane z = 0, z up\n"
    "  --video V              video or image pattern (e.g. frames/%04d.png)\n"
    "  --out poses.csv        output CSV (above)\n"
    "  --overlay out.mp4      overlay video (tracked model edges and states)\n"
    "  --detect-every N       re-run detection every N frames, 0 = first frame only [30]\n"
    "  --budget-ms T          detection time on the first frame [400]\n"
    "  --redetect-budget-ms T detection time on the re-detection frames [120]\n"
    "  --moving-camera        the camera moves over static objects: the ground pose of a\n"
    "                         re-detection frame comes from the best tracked object\n"
    "  --no-texture           do not capture the objects' texture at detection\n"
    "  --max-objects N        track at most N objects [16]\n"
    "  --detector-config F    detector parameters (see README)\n"
    "  --config cfg.yaml      tracker configuration\n"
    "  --save-models DIR      save each object's mesh with its captured texture at the end\n"
    "                         (DIR/object_<n>.obj)\n"
    "  --max-frames N         stop after N frames\n"
    "  --quiet                no progress output\n";

std::string describe(const detector::DetectedShape& s) {
  if (s.type == detector::ShapeType::Cuboid)
    return cv::format("cuboid %.0fx%.0fx%.0f mm", 1000 * s.dimensions.x(), 1000 * s.dimensions.y(),
                      1000 * s.dimensions.z());
  return cv::format("%s r %.0f h %.0f mm", detector::toString(s.type), 1000 * s.dimensions.x(),
                    1000 * s.dimensions.y());
}

}  // namespace

int runTrackDetect(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kTrackDetectHelp);
      return 0;
    }
  const Args args(argc, argv, 2,
                  {"camera", "ground", "video", "out", "overlay", "detect-every", "budget-ms",
                   "redetect-budget-ms", "max-objects", "detector-config", "config", "save-models",
                   "max-frames"},
                  {"detect", "moving-camera", "no-texture", "quiet"});
  const std::string video_path = args.require("video");
  const std::string out_path = args.require("out");
  const Isometry3d world_T_camera = detector::loadWorldTCamera(args.require("ground"));
  detector::DetectAndTrackConfig config;
  if (args.has("detector-config"))
    config.detector = detector::DetectorConfig::load(args.get("detector-config"));
  config.detector.budget_ms = args.number("budget-ms", 400);
  config.redetect_budget_ms = args.number("redetect-budget-ms", config.redetect_budget_ms);
  config.detect_every = args.integer("detect-every", config.detect_every);
  config.max_objects = args.integer("max-objects", config.max_objects);
  config.camera_moves = args.has("moving-camera");
  config.capture_texture = !args.has("no-texture");
  config.validate();
  TrackerConfig tracker_config;
  if (args.has("config")) tracker_config = TrackerConfig::load(args.get("config"));
  tracker_config.validate();
  const int max_frames = args.integer("max-frames", -1);
  const bool quiet = args.has("quiet");

  cv::VideoCapture video = openVideoInput(video_path);
  cv::Mat frame = readFirstFrame(video, video_path);
  const Camera camera = loadCameraFor(args.require("camera"), frame.size());
  std::ofstream out = openCsvOutput(out_path, "frame,tx,ty,tz,qx,qy,qz,qw,confidence,state,object");
  cv::VideoWriter overlay;
  if (args.has("overlay")) overlay = openOverlayVideo(args.get("overlay"), frame.size());

  detector::DetectAndTrack tracker(camera, world_T_camera, config, tracker_config);
  const int total = static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT));
  int frames = 0, detections = 0;
  double track_ms = 0, detect_ms = 0;
  for (int index = 0; !frame.empty(); ++index) {
    if (max_frames >= 0 && index >= max_frames) break;
    if (frame.size() != cv::Size(camera.width(), camera.height()))
      throw Error(video_path + ": frame " + std::to_string(index) + " has a different size");
    const detector::DetectAndTrackFrame r = tracker.process(frame);
    ++frames;
    track_ms += r.track_ms;
    detect_ms += r.detect_ms;
    detections += r.detected;
    for (const ObjectEstimate& e : r.estimates)
      out << index << ',' << formatPose(e.camera_T_object) << ',' << e.confidence << ','
          << toString(e.state) << ',' << e.id << '\n';
    if (!quiet) {
      for (int id : r.new_ids)
        std::fprintf(stderr, "  frame %d: object %d = %s\n", index, id,
                     describe(tracker.objects()[size_t(id)].detection).c_str());
      for (int id : r.reinitialised_ids)
        std::fprintf(stderr, "  frame %d: object %d re-started from a detection\n", index, id);
      if (index % 50 == 0 || index + 1 == total)
        std::fprintf(stderr, "  frame %d/%d  objects %zu  %.1f ms/frame tracking\n", index + 1,
                     total, tracker.objects().size(), track_ms / frames);
    }
    if (overlay.isOpened()) overlay.write(tracker.tracker().drawOverlay(frame));
    if (!video.read(frame)) break;
  }
  if (!out) throw Error(out_path + ": write error");
  if (args.has("save-models")) {
    const std::filesystem::path dir = args.get("save-models");
    std::filesystem::create_directories(dir);
    for (const detector::TrackedDetection& o : tracker.objects())
      tracker.tracker().saveModel(o.id,
                                  (dir / ("object_" + std::to_string(o.id) + ".obj")).string());
  }
  if (!quiet)
    std::printf(
        "tracked %d frames, %zu objects detected in %d detection runs (%.0f ms each), "
        "%.1f ms/frame tracking\n",
        frames, tracker.objects().size(), detections, detect_ms / std::max(1, detections),
        track_ms / std::max(1, frames));
  return 0;
}

}  // namespace blort::cli
