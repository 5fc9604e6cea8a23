// blort bench: frame rate of the tracker on a generated 640x480 box sequence at the paper's
// particle budgets, with accuracy against the ground truth, as a Markdown table and CSV.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "args.h"
#include "blort/core/pose_metrics.h"
#include "blort/gl/context.h"
#include "blort/synth/sequence.h"
#include "blort/tracker/tracker.h"
#include "commands.h"

namespace blort::cli {
namespace {

std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

struct BenchRow {
  std::string budget;
  double ms = 0;
  StageTimes stages;
  AccuracySummary accuracy;
};

}  // namespace

int runBench(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf(
          "usage: blort bench [--frames N] [--budgets 2x50,3x100,4x300,4x200] [--csv out.csv]\n"
          "                   [--backend auto|cpu|gl] [--gl-backend B]\n\n"
          "Tracks a generated 640x480 textured box sequence at each particle budget (R iterations\n"
          "x N particles) and prints ms/frame, fps and accuracy (image processing included,\n"
          "decoding excluded: frames are rendered in memory first).\n");
      return 0;
    }
  const Args args(argc, argv, 2, {"frames", "budgets", "csv", "backend", "gl-backend"}, {});
  synth::SequenceSpec spec;
  spec.frames = args.integer("frames", 120);
  spec.validate();
  TrackerConfig base;
  if (args.has("backend")) base.backend = args.get("backend");
  if (args.has("gl-backend")) base.gl_backend = args.get("gl-backend");

  const Mesh box = defaultBox(spec.seed);
  const synth::Sequence truth = synth::makeTrajectory(spec, box);
  std::vector<cv::Mat> frames;
  {
    auto context = gl::Context::create(gl::parseBackend(base.gl_backend));
    synth::SequenceRenderer renderer(*context, box, spec);
    for (int i = 0; i < spec.frames; ++i) frames.push_back(renderer.renderFrame(i, truth.camera_T_object[i]));
  }
  std::vector<BenchRow> rows;
  std::string renderer_name;
  // The paper's budgets, then the default configuration's.
  std::stringstream budgets(args.get("budgets", "2x50,3x100,4x300,4x200"));
  for (std::string budget; std::getline(budgets, budget, ',');) {
    TrackerConfig config = base;
    parseParticleBudget(budget, config.filter);
    Tracker tracker(truth.camera, config);
    renderer_name = tracker.rendererName();
    const int id = tracker.addModel(box);
    tracker.setPose(id, truth.camera_T_object[0]);
    BenchRow row;
    row.budget = budget;
    std::vector<PoseError> errors;
    double total_ms = 0;
    for (int i = 0; i < spec.frames; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const ObjectEstimate e = tracker.track(frames[i]).at(id);
      total_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const StageTimes& s = tracker.lastStageTimes();
      row.stages.undistort += s.undistort;
      row.stages.camera_edges += s.camera_edges;
      row.stages.model_edges += s.model_edges;
      row.stages.particles += s.particles;
      errors.push_back(poseError(e.camera_T_object, truth.camera_T_object[i]));
    }
    row.ms = total_ms / spec.frames;
    for (double* v : {&row.stages.undistort, &row.stages.camera_edges, &row.stages.model_edges, &row.stages.particles})
      *v /= spec.frames;
    row.accuracy = summarizeAccuracy(errors);
    rows.push_back(row);
    std::fprintf(stderr, "  %s: %.2f ms/frame\n", budget.c_str(), row.ms);
  }
#ifdef NDEBUG
  const char* build = "release";
#else
  const char* build = "debug";
#endif
  std::printf("renderer: %s\ncpu: %s (%s build)\nobject: box 9x6x4 cm (6 faces), textured, %dx%d, %d frames\n\n",
              renderer_name.c_str(), cpuModel().c_str(), build, spec.width, spec.height, spec.frames);
  std::printf("| particles | ms/frame | fps | camera edges ms | model edges ms | particles ms | within 5cm/5deg | median mm | median deg |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (const BenchRow& r : rows)
    std::printf("| %s | %.2f | %.1f | %.2f | %.2f | %.2f | %.1f%% | %.2f | %.2f |\n", r.budget.c_str(), r.ms,
                1000 / r.ms, r.stages.camera_edges, r.stages.model_edges, r.stages.particles,
                100 * r.accuracy.success_rate, 1000 * r.accuracy.median_translation_m,
                r.accuracy.median_rotation_rad * 180 / M_PI);
  if (args.has("csv")) {
    std::ofstream csv(args.get("csv"));
    if (!csv) throw Error(args.get("csv") + ": cannot write benchmark CSV");
    csv << "object,budget,ms_per_frame,fps,camera_edges_ms,model_edges_ms,particles_ms,success_rate,"
           "median_translation_m,median_rotation_deg,renderer,cpu,build\n";
    for (const BenchRow& r : rows)
      csv << "box," << r.budget << ',' << r.ms << ',' << 1000 / r.ms << ',' << r.stages.camera_edges << ','
          << r.stages.model_edges << ',' << r.stages.particles << ',' << r.accuracy.success_rate << ','
          << r.accuracy.median_translation_m << ',' << r.accuracy.median_rotation_rad * 180 / M_PI << ",\""
          << renderer_name << "\",\"" << cpuModel() << "\"," << build << '\n';
  }
  return 0;
}

}  // namespace blort::cli
