#include "track_job.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/videoio.hpp>
#include <set>
#include <sstream>

#include "args.h"
#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/tracker/tracker.h"
#include "frame_prefetcher.h"

namespace blort::cli {
namespace {

bool looksLikeVispXml(const std::string& path) {
  std::ifstream in(path);
  std::string head(512, '\0');
  in.read(head.data(), head.size());
  return head.find("<conf>") != std::string::npos;
}

}  // namespace

TrackSummary runTrackJob(const TrackJob& job) {
  const auto t0 = std::chrono::steady_clock::now();
  cv::VideoCapture video = openVideoInput(job.video_path);
  cv::Mat frame = readFirstFrame(video, job.video_path);
  if (!std::filesystem::exists(job.camera_path))
    throw Error(job.camera_path + ": camera file not found");
  const Camera camera = looksLikeVispXml(job.camera_path)
                            ? Camera::fromVispXml(job.camera_path, frame.cols, frame.rows)
                            : Camera::fromFile(job.camera_path);
  if (frame.cols != camera.width() || frame.rows != camera.height())
    throw Error(job.video_path + ": frames are " + std::to_string(frame.cols) + "x" +
                std::to_string(frame.rows) + " but " + job.camera_path + " says " +
                std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
  MeshLoadOptions load_options;
  load_options.scale = job.model_scale;
  const Mesh mesh = loadMesh(job.model_path, load_options);
  bool textured = false;
  for (bool t : mesh.face_textured) textured = textured || t;
  const std::string capture_spec =
      job.capture_spec.empty() ? (textured ? "" : "0") : job.capture_spec;
  const bool auto_capture = capture_spec == "auto";
  const std::set<int> capture_frames =
      auto_capture ? std::set<int>{} : parseFrameList(capture_spec, "--capture-texture-at");

  std::ofstream out = openCsvOutput(job.out_path, "frame,tx,ty,tz,qx,qy,qz,qw,confidence,state");
  cv::VideoWriter overlay;
  if (!job.overlay_path.empty()) overlay = openOverlayVideo(job.overlay_path, frame.size());

  if (!job.save_model_path.empty()) {  // fail now, not after tracking the whole video
    const std::filesystem::path parent = std::filesystem::path(job.save_model_path).parent_path();
    if (!parent.empty() && !std::filesystem::is_directory(parent))
      throw Error(job.save_model_path + ": cannot save model (no directory " + parent.string() +
                  ")");
  }

  Tracker tracker(camera, job.config);
  const int id = tracker.addModel(mesh);
  tracker.setPose(id, job.initial_pose);
  const int total = static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT));
  FramePrefetcher frames(std::move(video));  // decodes the next frames while this one is tracked
  TrackSummary summary;
  summary.renderer = tracker.rendererName();
  if (!job.quiet)
    std::fprintf(stderr, "blort track: %s, renderer %s\n", job.video_path.c_str(),
                 summary.renderer.c_str());
  double track_ms = 0;
  for (int index = 0; !frame.empty(); ++index) {
    if (job.max_frames >= 0 && index >= job.max_frames) break;
    if (frame.cols != camera.width() || frame.rows != camera.height())
      throw Error(job.video_path + ": frame " + std::to_string(index) + " has a different size");
    const auto t_track = std::chrono::steady_clock::now();
    const ObjectEstimate e = tracker.track(frame).at(id);
    track_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_track)
            .count();
    const bool capture_now = auto_capture
                                 ? (e.quality == Quality::Good && tracker.wantsTextureCapture(id))
                                 : capture_frames.count(index) > 0;
    if (capture_now) tracker.captureTexture(id);
    out << index << ',' << formatPose(e.camera_T_object) << ',' << e.confidence << ','
        << toString(e.state) << '\n';
    if (e.state == TrackState::Lost) ++summary.lost_frames;
    if (overlay.isOpened()) overlay.write(tracker.drawOverlay(frame));
    ++summary.frames;
    if (!job.quiet && (index % 50 == 0 || index + 1 == total))
      std::fprintf(stderr, "  frame %d/%d  c=%.2f %s  %.1f ms/frame\n", index + 1, total,
                   e.confidence, toString(e.state), track_ms / summary.frames);
    if (!frames.next(frame)) break;
  }
  if (!job.save_model_path.empty()) tracker.saveModel(id, job.save_model_path);
  summary.mean_track_ms = track_ms / std::max(1, summary.frames);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace blort::cli
