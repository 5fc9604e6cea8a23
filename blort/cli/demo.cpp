// blort demo: the main job on bundled defaults: generate a box sequence, track it, report.
#include <cstdio>
#include <filesystem>

#include "args.h"
#include "blort/core/pose_io.h"
#include "blort/core/pose_metrics.h"
#include "blort/gl/context.h"
#include "blort/synth/sequence.h"
#include "commands.h"
#include "track_job.h"

namespace blort::cli {

int runDemo(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf(
          "usage: blort demo [--out DIR] [--frames N] [--particles RxN]\n\n"
          "Generates a textured box sequence with ground truth (DIR/sequence), tracks it with the\n"
          "default configuration and writes DIR/poses.csv and DIR/overlay.mp4 [DIR=blort-demo].\n");
      return 0;
    }
  const Args args(argc, argv, 2, {"out", "frames", "particles", "gl-backend"}, {});
  const std::filesystem::path dir = args.get("out", "blort-demo");
  const std::filesystem::path seq = dir / "sequence";
  synth::SequenceSpec spec;
  spec.frames = args.integer("frames", 150);
  spec.validate();
  {
    auto context = gl::Context::create(gl::parseBackend(args.get("gl-backend", "auto")));
    std::fprintf(stderr, "blort demo: generating %d frames into %s (%s)\n", spec.frames,
                 seq.c_str(), context->renderer().c_str());
    synth::generateSequence(seq.string(), *context, defaultBox(spec.seed), spec);
  }
  TrackJob job;
  job.model_path = (seq / "model.obj").string();
  job.camera_path = (seq / "camera.yaml").string();
  job.video_path = (seq / "frames" / "%04d.png").string();
  job.out_path = (dir / "poses.csv").string();
  job.overlay_path = (dir / "overlay.mp4").string();
  const auto truth = readPoseCsv((seq / "groundtruth.csv").string());
  job.initial_pose = truth.front().camera_T_object;
  if (args.has("particles")) parseParticleBudget(args.get("particles"), job.config.filter);
  if (args.has("gl-backend")) job.config.gl_backend = args.get("gl-backend");
  const TrackSummary summary = runTrackJob(job);

  const auto estimates = readPoseCsv(job.out_path);
  std::vector<PoseError> errors;
  for (size_t i = 0; i < estimates.size() && i < truth.size(); ++i)
    errors.push_back(poseError(estimates[i].camera_T_object, truth[i].camera_T_object));
  const AccuracySummary acc = summarizeAccuracy(errors);
  std::printf("renderer: %s\n", summary.renderer.c_str());
  std::printf("frames: %d   tracking: %.2f ms/frame = %.1f fps   end to end: %.1f fps\n",
              summary.frames, summary.mean_track_ms, 1000.0 / summary.mean_track_ms,
              summary.frames / summary.seconds);
  std::printf(
      "accuracy vs ground truth: %.1f%% of frames within 5 cm / 5 deg, median %.1f mm / %.2f deg\n",
      100 * acc.success_rate, 1000 * acc.median_translation_m,
      acc.median_rotation_rad * 180 / M_PI);
  std::printf("wrote %s and %s\n", job.out_path.c_str(), job.overlay_path.c_str());
  return 0;
}

}  // namespace blort::cli
