// The blort API in about ten lines: load a model and a camera, open a video, set the initial
// pose, track every frame and print camera_T_object with its confidence and state.
//
//   track_video MODEL CAMERA.yaml VIDEO "tx,ty,tz,qx,qy,qz,qw"
// e.g. on a generated sequence, starting from its ground-truth pose of frame 0:
//   blort generate --frames 30 --out seq
//   pose=$(sed -n 2p seq/groundtruth.csv | cut -d, -f2-)
//   track_video seq/model.obj seq/camera.yaml seq/frames/%04d.png "$pose"
#include <blort/core/camera.h>
#include <blort/core/mesh.h>
#include <blort/core/pose_io.h>
#include <blort/tracker/tracker.h>

#include <cstdio>
#include <exception>
#include <opencv2/videoio.hpp>
#include <stdexcept>
#include <string>

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s MODEL CAMERA.yaml VIDEO tx,ty,tz,qx,qy,qz,qw\n", argv[0]);
    return 2;
  }
  try {
    blort::Tracker tracker(blort::Camera::fromFile(argv[2]));   // camera intrinsics + size
    const int id = tracker.addModel(blort::loadMesh(argv[1]));  // OBJ/PLY/glTF/.cao model
    tracker.setPose(id, blort::parsePoseString(argv[4]));       // initial camera_T_object
    cv::VideoCapture video(argv[3]);                            // file or image pattern
    if (!video.isOpened()) throw std::runtime_error(std::string(argv[3]) + ": cannot open video");
    cv::Mat frame;
    for (int index = 0; video.read(frame); ++index) {
      const blort::ObjectEstimate e = tracker.track(frame).at(id);
      std::printf("%d,%s,%.3f,%s\n", index, blort::formatPose(e.camera_T_object).c_str(),
                  e.confidence, blort::toString(e.state));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "track_video: %s\n", e.what());
    return 1;
  }
  return 0;
}
