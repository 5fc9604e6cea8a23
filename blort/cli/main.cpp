// blort: command-line entry point dispatching to subcommands.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <string>

#include "blort/core/error.h"
#include "commands.h"

namespace {

void printUsage() {
  std::printf(
      "blort - headless render-and-compare 6-DoF object tracking (BLORT)\n\n"
      "usage: blort <command> [options]   (blort <command> --help for its options)\n\n"
      "commands:\n"
      "  track     track a model through a video from an initial pose; writes poses CSV\n"
      "  detect    find cuboids/cylinders/cones on a known ground plane; writes shapes.json\n"
      "  demo      generate a bundled sequence and track it (the main job on defaults)\n"
      "  generate  render a synthetic test sequence with ground truth\n"
      "  learn     learn an object (SIFT codebook on the mesh) from a video shown to the tracker\n"
      "  recognize find learned objects in an image or video; writes camera_T_object per "
      "detection\n"
      "  bench     frame-rate benchmark of the tracker (box at 2x50, 3x100, 4x300)\n");
}

}  // namespace

int main(int argc, char** argv) {
  // OpenMP threads must not spin while llvmpipe's threads rasterise on the same 2 cores.
  // libgomp reads its environment when it is loaded, before main, so set the policy and start
  // the program once more (only when the user has not chosen a policy).
  if (!std::getenv("OMP_WAIT_POLICY")) {
    setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    execv("/proc/self/exe", argv);  // returns only on failure: then go on with the default
  }
  cv::setNumThreads(1);  // blort parallelises itself; OpenCV's pool would oversubscribe
  // Bad input is reported as one "blort <command>: error: ..." line. OpenCV's and FFmpeg's own
  // chatter (videoio backend probing, a missing file, the end of an image sequence) would bury
  // it; OPENCV_LOG_LEVEL / OPENCV_FFMPEG_LOGLEVEL / OPENCV_FFMPEG_DEBUG bring it back.
  if (!std::getenv("OPENCV_LOG_LEVEL"))
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  if (!std::getenv("OPENCV_FFMPEG_LOGLEVEL") && !std::getenv("OPENCV_FFMPEG_DEBUG"))
    setenv("OPENCV_FFMPEG_LOGLEVEL", "-8", 0);  // AV_LOG_QUIET
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") ||
      !std::strcmp(argv[1], "help")) {
    printUsage();
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  try {
    if (command == "track") return blort::cli::runTrack(argc, argv);
    if (command == "detect") return blort::cli::runDetect(argc, argv);
    if (command == "bench") return blort::cli::runBench(argc, argv);
    if (command == "demo") return blort::cli::runDemo(argc, argv);
    if (command == "generate") return blort::cli::runGenerate(argc, argv);
    if (command == "learn") return blort::cli::runLearn(argc, argv);
    if (command == "recognize") return blort::cli::runRecognize(argc, argv);
    std::fprintf(stderr, "blort: unknown command '%s' (see blort --help)\n", command.c_str());
    return 2;
  } catch (const blort::Error& e) {
    std::fprintf(stderr, "blort %s: error: %s\n", command.c_str(), e.what());
  } catch (const cv::Exception& e) {
    std::fprintf(stderr, "blort %s: error: OpenCV: %s\n", command.c_str(), e.err.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "blort %s: error: %s\n", command.c_str(), e.what());
  }
  return 1;
}
