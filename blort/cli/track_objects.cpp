// blort track --objects: tracking of learned objects without an initial pose; recognition
// initialises each track and re-initialises it whenever it is lost.
#include <chrono>
#include <cstdio>
#include <fstream>

#include "args.h"
#include "blort/core/pose_io.h"
#include "blort/recognizer/recovering_tracker.h"
#include "commands.h"
#include "recognition_io.h"

namespace blort::cli {
namespace {

const char* kTrackObjectsHelp =
    "usage: blort track --objects OBJ [OBJ...] --camera C.yaml --video V --out poses.csv "
    "[options]\n\n"
    "Tracks learned objects (blort learn) without an initial pose: recognition finds each object,\n"
    "initialises its track, and re-initialises it when the track is LOST (or BAD and in\n"
    "disagreement with recognition). Recognition runs in a worker thread, so tracking never\n"
    "waits for it (--sync-recognition: inline, deterministic). One CSV for all objects:\n"
    "  frame,object,tx,ty,tz,qx,qy,qz,qw,confidence,state,recovered\n"
    "with a row per frame and object once the object has been found; recovered=1 marks frames on\n"
    "which the track was (re-)initialised from recognition.\n\n"
    "  --objects OBJ...       object directories (space or comma list)\n"
    "  --camera C             OpenCV YAML/XML camera or ViSP tracker XML\n"
    "  --video V              video or image pattern\n"
    "  --out poses.csv        output CSV (above)\n"
    "  --config cfg.yaml      tracker configuration\n"
    "  --recognizer-config R  recognizer configuration (YAML, RecognizerConfig::save keys)\n"
    "  --sync-recognition     recognise inline on the frames that need it\n"
    "  --min-confidence C     recognition confidence needed to (re-)initialise [0.2; overrides\n"
    "                         the recognizer configuration]\n"
    "  --max-frames N         stop after N frames\n"
    "  --quiet                no progress output\n";

}  // namespace

int runTrackObjects(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kTrackObjectsHelp);
      return 0;
    }
  std::vector<std::string> joined = joinMultiValue(argc, argv, "objects");
  std::vector<char*> av;
  for (auto& s : joined) av.push_back(s.data());
  const Args args(static_cast<int>(av.size()), av.data(), 2,
                  {"objects", "camera", "video", "out", "config", "recognizer-config",
                   "min-confidence", "max-frames"},
                  {"sync-recognition", "quiet"});
  const std::vector<ObjectModel> objects = loadObjects(splitList(args.require("objects")));
  const std::string video_path = args.require("video");
  const std::string out_path = args.require("out");
  TrackerConfig tracker_config;
  if (args.has("config")) tracker_config = TrackerConfig::load(args.get("config"));
  RecoveryConfig config;
  config.asynchronous = !args.has("sync-recognition");
  if (args.has("recognizer-config"))
    config.recognizer = RecognizerConfig::load(args.get("recognizer-config"));
  config.recognizer.min_confidence =
      args.number("min-confidence", config.recognizer.min_confidence);
  config.validate();
  const int max_frames = args.integer("max-frames", -1);
  const bool quiet = args.has("quiet");

  cv::VideoCapture video = openVideoInput(video_path);
  cv::Mat frame = readFirstFrame(video, video_path);
  const Camera camera = loadCameraFor(args.require("camera"), frame.size());
  std::ofstream out =
      openCsvOutput(out_path, "frame,object,tx,ty,tz,qx,qy,qz,qw,confidence,state,recovered");

  RecoveringTracker tracker(camera, tracker_config, config);
  for (const ObjectModel& o : objects) tracker.addObject(o);
  const int total = static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT));
  int frames = 0, recoveries = 0;
  double ms = 0;
  for (int index = 0; !frame.empty(); ++index) {
    if (max_frames >= 0 && index >= max_frames) break;
    if (frame.size() != cv::Size(camera.width(), camera.height()))
      throw Error(video_path + ": frame " + std::to_string(index) + " has a different size");
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<RecoveredEstimate> estimates = tracker.process(frame);
    ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++frames;
    for (const RecoveredEstimate& r : estimates) {
      if (!r.found) continue;
      recoveries += r.recovered;
      out << index << ',' << r.name << ',' << formatPose(r.estimate.camera_T_object) << ','
          << r.estimate.confidence << ',' << toString(r.estimate.state) << ','
          << (r.recovered ? 1 : 0) << '\n';
    }
    if (!quiet && (index % 50 == 0 || index + 1 == total))
      std::fprintf(stderr, "  frame %d/%d  (re-)initialisations %d  %.1f ms/frame\n", index + 1,
                   total, recoveries, ms / frames);
    if (!video.read(frame)) break;
  }
  tracker.waitForRecognition();
  if (!out) throw Error(out_path + ": write error");
  if (!quiet)
    std::printf(
        "tracked %d frames, %d (re-)initialisations from %d recognitions (%.0f ms each), %.1f "
        "ms/frame\n",
        frames, recoveries, tracker.recognitionsRun(), tracker.meanRecognitionMs(),
        ms / std::max(1, frames));
  return 0;
}

}  // namespace blort::cli
