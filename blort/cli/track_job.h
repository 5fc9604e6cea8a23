#pragma once
// The reusable tracking job behind `blort track` and `blort demo`.
#include <string>

#include "blort/core/se3.h"
#include "blort/tracker/config.h"

namespace blort::cli {

/// Inputs of one tracking run over a video.
struct TrackJob {
  std::string model_path, camera_path, video_path, out_path, overlay_path, save_model_path;
  double model_scale = 1.0;
  Isometry3d initial_pose = Isometry3d::Identity();
  TrackerConfig config;
  std::string capture_spec;  ///< "", "auto" or comma-separated frame numbers
  int max_frames = -1;
  bool quiet = false;
};

/// What a run measured.
struct TrackSummary {
  int frames = 0;
  double seconds = 0;        ///< wall time including decoding and output
  double mean_track_ms = 0;  ///< Tracker::track only
  int lost_frames = 0;
  std::string renderer;
};

/// Runs the job; throws blort::Error with a one-line message on bad input.
TrackSummary runTrackJob(const TrackJob& job);

}  // namespace blort::cli
