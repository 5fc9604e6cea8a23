// blort recognize: finds learned objects in an image or a video; writes camera_T_object per
// detection (CSV or JSON).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "args.h"
#include "blort/recognizer/recognizer.h"
#include "commands.h"
#include "recognition_io.h"

namespace blort::cli {
namespace {

const char* kRecognizeHelp =
    "usage: blort recognize --objects OBJ [OBJ...] --camera C.yaml (--image I | --video V)\n"
    "                       --out result.csv|result.json [options]\n\n"
    "Detects SIFT features, matches them against each object's codebook (ratio test), and\n"
    "estimates camera_T_object by RANSAC over P3P with probabilistic termination, refined on the\n"
    "inliers. One row per detection: frame,object,tx,ty,tz,qx,qy,qz,qw,confidence (frame 0 for an\n"
    "image; video frames numbered from 0 as in blort track); confidence = inliers / features\n"
    "inside the object's projected outline.\n\n"
    "  --objects OBJ...       object directories written by blort learn (space or comma list)\n"
    "  --camera C             OpenCV YAML/XML camera or ViSP tracker XML\n"
    "  --image I | --video V  one image, or a video / image pattern (frames/%04d.png)\n"
    "  --out F                output file; JSON when it ends in .json or with --json\n"
    "  --json                 write JSON (frames, ms_per_frame, detections with inliers)\n"
    "  --config R.yaml        recognizer configuration (any subset of the keys that\n"
    "                         --write-config writes; the options below override it)\n"
    "  --write-config R.yaml  write the configuration in effect (all keys) and exit\n"
    "  --min-confidence C     drop detections below this confidence [0.2]\n"
    "  --max-instances N      detections per object and frame [3]\n"
    "  --eta0 P               RANSAC failure probability of the termination rule [0.01]\n"
    "  --matcher M            flann|brute [flann]\n"
    "  --max-frames N         stop after N video frames\n"
    "  --quiet                no progress output\n";

}  // namespace

int runRecognize(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kRecognizeHelp);
      return 0;
    }
  std::vector<std::string> joined = joinMultiValue(argc, argv, "objects");
  std::vector<char*> av;
  for (auto& s : joined) av.push_back(s.data());
  const Args args(static_cast<int>(av.size()), av.data(), 2,
                  {"objects", "camera", "image", "video", "out", "config", "min-confidence",
                   "max-instances", "eta0", "matcher", "max-frames", "write-config"},
                  {"json", "quiet"});
  RecognizerConfig config;
  if (args.has("config")) config = RecognizerConfig::load(args.get("config"));
  config.min_confidence = args.number("min-confidence", config.min_confidence);
  config.max_instances = args.integer("max-instances", config.max_instances);
  config.ransac.eta0 = args.number("eta0", config.ransac.eta0);
  config.matcher = args.get("matcher", config.matcher);
  config.validate();
  if (args.has("write-config")) {
    config.save(args.get("write-config"));
    std::printf("wrote %s\n", args.get("write-config").c_str());
    return 0;
  }
  if (args.has("image") == args.has("video")) throw Error("give exactly one of --image, --video");
  const std::string out_path = args.require("out");
  const bool json = args.has("json") || std::filesystem::path(out_path).extension() == ".json";
  const bool quiet = args.has("quiet");
  const std::vector<ObjectModel> objects = loadObjects(splitList(args.require("objects")));
  const std::string camera_path = args.require("camera");
  const int max_frames = args.integer("max-frames", -1);

  std::vector<DetectionRow> rows;
  int frames = 0;
  double total_ms = 0;
  auto run = [&](Recognizer& recognizer, const cv::Mat& frame, long index) {
    const auto t0 = std::chrono::steady_clock::now();
    for (const Detection& d : recognizer.recognize(frame)) rows.push_back(DetectionRow{index, d});
    total_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++frames;
  };
  if (args.has("image")) {
    const std::string image_path = args.get("image");
    if (!std::filesystem::exists(image_path)) throw Error(image_path + ": image file not found");
    const cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
    if (image.empty()) throw Error(image_path + ": cannot read image (not an image?)");
    Recognizer recognizer(loadCameraFor(camera_path, image.size()), config);
    for (const ObjectModel& o : objects) recognizer.addObject(o);
    run(recognizer, image, 0);
  } else {
    const std::string video_path = args.get("video");
    cv::VideoCapture video = openVideoInput(video_path);
    cv::Mat frame = readFirstFrame(video, video_path);
    Recognizer recognizer(loadCameraFor(camera_path, frame.size()), config);
    for (const ObjectModel& o : objects) recognizer.addObject(o);
    const int total = static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT));
    for (long index = 0; !frame.empty(); ++index) {
      if (max_frames >= 0 && index >= max_frames) break;
      if (frame.size() != cv::Size(recognizer.camera().width(), recognizer.camera().height()))
        throw Error(video_path + ": frame " + std::to_string(index) + " has a different size");
      run(recognizer, frame, index);
      if (!quiet && (index % 10 == 0 || index + 1 == total))
        std::fprintf(stderr, "\r  frame %ld/%d  detections %zu  %.0f ms/frame ", index + 1, total,
                     rows.size(), total_ms / frames);
      if (!video.read(frame)) break;
    }
    if (!quiet) std::fprintf(stderr, "\n");
  }
  writeDetections(out_path, json, rows, frames, total_ms / std::max(1, frames));
  if (!quiet)
    std::printf("%zu detections in %d frame(s), %.1f ms/frame for %zu object(s), wrote %s\n",
                rows.size(), frames, total_ms / std::max(1, frames), objects.size(),
                out_path.c_str());
  return 0;
}

}  // namespace blort::cli
