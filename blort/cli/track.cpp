// blort track: the tracking job over a video, writing a pose CSV and optionally an overlay.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <set>
#include <sstream>

#include "args.h"
#include "blort/core/camera.h"
#include "blort/core/pose_io.h"
#include "blort/tracker/tracker.h"
#include "commands.h"
#include "track_job.h"

namespace blort::cli {
namespace {

const char* kTrackHelp =
    "usage: blort track --model M --camera C.yaml --video V\n"
    "                   (--init init.csv | --init-pose tx,ty,tz,qx,qy,qz,qw | --init-visp f.pos)\n"
    "                   --out poses.csv [options]\n"
    "       blort track --objects OBJ... --camera C.yaml --video V --out poses.csv\n"
    "                   (learned objects, no init pose: see blort track --objects x --help)\n"
    "       blort track --detect --camera C.yaml --ground G.yaml --video V --out poses.csv\n"
    "                   (detected basic shapes: see blort track --detect --help)\n\n"
    "  --model M              OBJ/PLY/glTF/GLB/ViSP .cao model (metres, see --scale)\n"
    "  --scale S              multiply model coordinates by S (e.g. 0.001 for mm) [1]\n"
    "  --camera C             OpenCV YAML/XML (image_width, image_height, camera_matrix,\n"
    "                         distortion_coefficients) or a ViSP tracker XML with <camera>\n"
    "  --video V              anything cv::VideoCapture opens, e.g. frames/%04d.png\n"
    "  --init F               CSV with header frame,tx,ty,tz,qx,qy,qz,qw,...; first row used\n"
    "  --init-pose P          camera_T_object as tx,ty,tz,qx,qy,qz,qw (metres, quaternion)\n"
    "  --init-visp F          ViSP .pos file (tx ty tz thetaux thetauy thetauz)\n"
    "  --config cfg.yaml      tracker configuration (see README; defaults otherwise)\n"
    "  --write-config F.yaml  write the configuration in effect (every key, with --config,\n"
    "                         --particles and --backend applied) as a template, and exit\n"
    "  --particles RxN        R iterations of N particles per frame [4x200]\n"
    "  --capture-texture-at L frames (comma list, e.g. 0 or 0,40) or 'auto' to capture the\n"
    "                         model's colour texture from the video [0 for untextured models]\n"
    "  --out poses.csv        frame,tx,ty,tz,qx,qy,qz,qw,confidence,state (one row per frame)\n"
    "  --overlay out.mp4      overlay video (projected model edges and state)\n"
    "  --save-model M.obj     save the model with its captured texture at the end\n"
    "  --max-frames N         stop after N frames\n"
    "  --gl-backend B         auto|egl-device|egl-surfaceless|osmesa (or env BLORT_GL)\n"
    "  --backend B            likelihood backend auto|cpu|gl|gl-samples\n"
    "  --quiet                no progress output\n";

}  // namespace

int runTrack(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)  // learned objects: recognition replaces --model and the init pose
    if (std::string(argv[i]) == "--objects") return runTrackObjects(argc, argv);
  for (int i = 2; i < argc; ++i)  // detected shapes: the detector replaces --model and the init
    if (std::string(argv[i]) == "--detect") return runTrackDetect(argc, argv);
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kTrackHelp);
      return 0;
    }
  const Args args(argc, argv, 2,
                  {"model", "scale", "camera", "video", "init", "init-pose", "init-visp", "config",
                   "particles", "capture-texture-at", "out", "overlay", "save-model", "max-frames",
                   "gl-backend", "backend", "write-config"},
                  {"quiet"});
  TrackJob job;
  if (args.has("config")) job.config = TrackerConfig::load(args.get("config"));
  if (args.has("particles")) parseParticleBudget(args.get("particles"), job.config.filter);
  if (args.has("gl-backend")) job.config.gl_backend = args.get("gl-backend");
  if (args.has("backend")) job.config.backend = args.get("backend");
  job.config.validate();
  if (args.has("write-config")) {
    job.config.save(args.get("write-config"));
    std::printf("wrote %s\n", args.get("write-config").c_str());
    return 0;
  }
  job.model_path = args.require("model");
  job.model_scale = args.number("scale", 1.0);
  if (!(job.model_scale > 0) || !std::isfinite(job.model_scale))
    throw Error("option --scale: '" + args.get("scale") + "' is not a positive number");
  job.camera_path = args.require("camera");
  job.video_path = args.require("video");
  job.out_path = args.require("out");
  job.overlay_path = args.get("overlay");
  job.save_model_path = args.get("save-model");
  job.max_frames = args.integer("max-frames", -1);
  job.quiet = args.has("quiet");
  const int init_count = args.has("init") + args.has("init-pose") + args.has("init-visp");
  if (init_count != 1) throw Error("give exactly one of --init, --init-pose, --init-visp");
  if (args.has("init")) job.initial_pose = readPoseCsv(args.get("init")).front().camera_T_object;
  if (args.has("init-pose")) job.initial_pose = parsePoseString(args.get("init-pose"));
  if (args.has("init-visp")) job.initial_pose = readVispPos(args.get("init-visp"));
  job.capture_spec = args.get("capture-texture-at", "");
  const TrackSummary summary = runTrackJob(job);
  if (!job.quiet)
    std::printf(
        "tracked %d frames in %.2f s: %.1f fps end to end (%.2f ms/frame tracking), renderer %s\n",
        summary.frames, summary.seconds, summary.frames / std::max(1e-9, summary.seconds),
        summary.mean_track_ms, summary.renderer.c_str());
  return 0;
}

}  // namespace blort::cli
