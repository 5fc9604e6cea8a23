// blort learn: learning by showing. Tracks a model through a video from an initial pose,
// learns SIFT features at keyframes and writes an object directory (mesh, texture, codebook).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "args.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/recognizer/learner.h"
#include "commands.h"
#include "recognition_io.h"

namespace blort::cli {
namespace {

const char* kLearnHelp =
    "usage: blort learn --model M --camera C.yaml --video V\n"
    "                   (--init init.csv | --init-pose tx,ty,tz,qx,qy,qz,qw | --init-visp f.pos)\n"
    "                   --out OBJECT [options]\n\n"
    "Tracks the model through a video in which the object is shown from several sides (texture\n"
    "capture included), learns SIFT features at keyframes and writes the object directory OBJECT\n"
    "(object.yaml, mesh.obj + texture, codebook.bin; see README \"Object files\").\n\n"
    "  --model M              OBJ/PLY/glTF/GLB/ViSP .cao model (metres, see --scale)\n"
    "  --scale S              multiply model coordinates by S [1]\n"
    "  --camera C             OpenCV YAML/XML camera or ViSP tracker XML\n"
    "  --video V              anything cv::VideoCapture opens, e.g. frames/%04d.png\n"
    "  --init / --init-pose / --init-visp   initial camera_T_object, as in blort track\n"
    "  --out OBJECT           object directory to write (created)\n"
    "  --name N               object name [directory stem]\n"
    "  --keyframes K          'auto' (tracker GOOD, viewpoint > --keyframe-angle from every\n"
    "                         earlier keyframe, frame sharp) or a comma list of frames [auto]\n"
    "  --keyframe-angle D     auto keyframes: minimum viewpoint change in degrees [20]\n"
    "  --max-view-angle D     keep features on faces seen within D degrees of frontal [65]\n"
    "  --bandwidth H          mean-shift bandwidth in unit-SIFT space [0.25]\n"
    "  --config cfg.yaml      tracker configuration (see README)\n"
    "  --learn-config L.yaml  learning configuration (LearnConfig keys: features_*, codebook_*,\n"
    "                         keyframe_*, ...; the options above override it)\n"
    "  --max-frames N         stop after N frames\n"
    "  --quiet                no progress output\n";

std::set<int> parseKeyframes(const std::string& spec) {
  if (spec == "auto") return {};
  return parseFrameList(spec, "--keyframes");
}

/// A one-line progress bar redrawn in place on a terminal; a plain line every 25 frames otherwise.
void progress(int frame, int total, const LearnFrameStatus& s, const ObjectLearner& learner) {
  const bool tty = isatty(fileno(stderr));
  if (!tty && frame % 25 != 0 && frame + 1 != total && !s.keyframe) return;
  const int width = 30;
  const int filled = total > 0 ? std::min(width, width * (frame + 1) / total) : 0;
  std::fprintf(stderr, "\r  [%.*s%.*s] frame %d/%d  %s  views %zu  features %zu  entries %zu ",
               filled, "##############################", width - filled,
               "..............................", frame + 1, total, toString(s.estimate.quality),
               learner.viewCount(), learner.codebook().sampleCount(),
               learner.codebook().entryCount());
  if (!tty) std::fprintf(stderr, "\n");
}

}  // namespace

int runLearn(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kLearnHelp);
      return 0;
    }
  const Args args(argc, argv, 2,
                  {"model", "scale", "camera", "video", "init", "init-pose", "init-visp", "out",
                   "name", "keyframes", "keyframe-angle", "max-view-angle", "bandwidth", "config",
                   "learn-config", "max-frames"},
                  {"quiet"});
  const std::string out_dir = args.require("out");
  const std::string video_path = args.require("video");
  const int init_count = args.has("init") + args.has("init-pose") + args.has("init-visp");
  if (init_count != 1) throw Error("give exactly one of --init, --init-pose, --init-visp");
  Isometry3d initial = Isometry3d::Identity();
  if (args.has("init")) initial = readPoseCsv(args.get("init")).front().camera_T_object;
  if (args.has("init-pose")) initial = parsePoseString(args.get("init-pose"));
  if (args.has("init-visp")) initial = readVispPos(args.get("init-visp"));
  const std::set<int> keyframes = parseKeyframes(args.get("keyframes", "auto"));
  LearnConfig learn;
  if (args.has("learn-config")) learn = LearnConfig::load(args.get("learn-config"));
  learn.keyframe_min_angle_deg = args.number("keyframe-angle", learn.keyframe_min_angle_deg);
  learn.max_view_angle_deg = args.number("max-view-angle", learn.max_view_angle_deg);
  learn.codebook.bandwidth = args.number("bandwidth", learn.codebook.bandwidth);
  learn.validate();
  TrackerConfig tracker_config;
  if (args.has("config")) tracker_config = TrackerConfig::load(args.get("config"));
  const int max_frames = args.integer("max-frames", -1);
  const bool quiet = args.has("quiet");
  MeshLoadOptions load;
  load.scale = args.number("scale", 1.0);
  if (!(load.scale > 0) || !std::isfinite(load.scale))
    throw Error("option --scale must be a positive number");
  const Mesh mesh = loadMesh(args.require("model"), load);

  cv::VideoCapture video = openVideoInput(video_path);
  cv::Mat frame = readFirstFrame(video, video_path);
  const Camera camera = loadCameraFor(args.require("camera"), frame.size());
  std::string name = args.get("name", std::filesystem::path(out_dir).stem().string());
  if (name.empty()) name = "object";

  VideoLearner learner(camera, mesh, initial, tracker_config, learn, keyframes);
  const int total = static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT));
  int frames = 0;
  for (int index = 0; !frame.empty(); ++index) {
    if (max_frames >= 0 && index >= max_frames) break;
    if (frame.size() != cv::Size(camera.width(), camera.height()))
      throw Error(video_path + ": frame " + std::to_string(index) + " has a different size");
    const LearnFrameStatus s = learner.process(frame);
    ++frames;
    if (!quiet) progress(index, total, s, learner.learner());
    if (!video.read(frame)) break;
  }
  if (!quiet && isatty(fileno(stderr))) std::fprintf(stderr, "\n");
  if (learner.learner().viewCount() == 0)
    throw Error(video_path +
                ": no keyframe could be learned (tracking never GOOD, or no features)");
  const ObjectModel object = learner.finish(name, video_path);
  saveObjectModel(object, out_dir);
  const Codebook& book = object.codebook;
  std::printf(
      "learned '%s' from %d frames: %zu views, %zu features -> %zu codebook entries (%.2fx), wrote "
      "%s\n",
      name.c_str(), frames, object.info.keyframes.size(), book.sampleCount(), book.entryCount(),
      book.compression(), out_dir.c_str());
  return 0;
}

}  // namespace blort::cli
