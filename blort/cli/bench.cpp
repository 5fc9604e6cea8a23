// blort bench: the paper's frame-rate experiments on the current renderer.
//  - Table II: fps of the box (6 faces), cylinders low/mid/high (24/96/384 faces) and a complex
//    scene (1536 faces), textured, 640x480, at 2x50, 3x100 and 4x300 particles (plus the default
//    budget), with a per-stage breakdown and accuracy against the generated ground truth.
//  - Fig. 10: fps against the number of particles, as a PNG plot (--plot).
//  - Memory: resident (and, on NVIDIA, GPU) memory per tracked object and its drift over a long
//    run (--memory-frames).
// Frames are rendered in memory before timing, so decoding is excluded; image processing is
// included. Results print as Markdown and go to CSV (--csv) with renderer, CPU and build type.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "args.h"
#include "blort/core/pose_metrics.h"
#include "blort/gl/context.h"
#include "blort/recognizer/learner.h"
#include "blort/recognizer/recognizer.h"
#include "blort/synth/sequence.h"
#include "blort/tracker/tracker.h"
#include "commands.h"

namespace blort::cli {
namespace {

constexpr const char* kUsage =
    "usage: blort bench [--objects LIST] [--budgets LIST] [--frames N] [--csv out.csv]\n"
    "                   [--plot fig10.png] [--plot-particles LIST] [--memory-frames N]\n"
    "                   [--schedule BUDGET_MS] [--recognition-frames N]\n"
    "                   [--config cfg.yaml] [--backend auto|cpu|gl|gl-samples] [--gl-backend B]\n\n"
    "Reproduces the paper's Table II on this machine: each object is tracked through a generated\n"
    "640x480 sequence (textured, cluttered background, ground truth; every object at the box's\n"
    "apparent size, about 110 px; the block grid at 0.6 m) at each particle budget\n"
    "(R iterations x N particles). Prints fps per cell as Markdown, a per-stage breakdown and\n"
    "accuracy; frames are rendered in memory first (decoding excluded, image processing "
    "included).\n\n"
    "  --objects LIST        box,cylinder-low,cylinder-mid,cylinder-high,scene [these five]\n"
    "                        (6, 24, 96, 384 and 1536 faces; scene: a table top of 4 boxes\n"
    "                        and 4 cylinders), or blocks (1536 faces: a 16x16 grid of 1 cm\n"
    "                        blocks, seen at 0.6 m)\n"
    "  --budgets LIST        particle budgets [2x50,3x100,4x300,default]; 'default' = the\n"
    "                        configuration's own budget\n"
    "  --frames N            frames per sequence [100]\n"
    "  --csv FILE            one row per object and budget (fps, stages, accuracy, renderer,\n"
    "                        CPU, build type)\n"
    "  --plot FILE.png       the paper's Fig. 10: fps against particles per iteration for the\n"
    "                        box and the scene at R = 2, 3, 4\n"
    "  --plot-particles LIST particles per iteration of the plot [25,50,100,200,300,400,600]\n"
    "  --memory-frames N     also track the box for N frames (back and forth along its sequence)\n"
    "                        and report resident memory per object and its drift [0 = off]\n"
    "  --schedule MS         also run the particle-scheduling experiment: 3 boxes that start\n"
    "                        and stop moving, one tracker with a frame budget of MS ms\n"
    "  --recognition-frames N  recognition time per object and frame (BLORT Sec. V): each object\n"
    "                        is learned from 18 rendered turntable views and recognised in N\n"
    "                        frames of its sequence (SIFT, codebook matching, pose RANSAC) [10;\n"
    "                        0 = off]\n"
    "  --config cfg.yaml     tracker configuration (as for track) every cell starts from; the\n"
    "                        budgets override its particles [built-in defaults]\n"
    "  --backend B           likelihood backend auto|cpu|gl|gl-samples [auto; overrides\n"
    "                        the config]\n"
    "  --gl-backend B        auto|egl-device|egl-surfaceless|osmesa [auto]\n";

std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

const char* buildType() {
#ifdef NDEBUG
  return "release";
#else
  return "debug";
#endif
}

/// Resident set size of this process (MiB), from /proc/self/statm.
double residentMiB() {
  std::ifstream in("/proc/self/statm");
  long pages_total = 0, pages_resident = 0;
  in >> pages_total >> pages_resident;
  return static_cast<double>(pages_resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) /
         (1024.0 * 1024.0);
}

/// Free GPU memory (MiB) through GL_NVX_gpu_memory_info; negative where the driver lacks it
/// (Mesa's software rasterisers have no GPU memory to report).
double freeGpuMiB(gl::Context& context) {
  gl::ScopedCurrent current(context);
  const gl::Api& gl = context.api();
  GLint count = 0;
  gl.GetIntegerv(GL_NUM_EXTENSIONS, &count);
  for (GLint i = 0; i < count; ++i) {
    const char* name =
        reinterpret_cast<const char*>(gl.GetStringi(GL_EXTENSIONS, static_cast<GLuint>(i)));
    if (name && std::string(name) == "GL_NVX_gpu_memory_info") {
      GLint kib = 0;
      gl.GetIntegerv(0x9049 /* GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX */, &kib);
      return kib / 1024.0;
    }
  }
  return -1.0;
}

/// One benchmark object: a procedural textured model at a distance that suits its size.
struct BenchObject {
  std::string name;
  Mesh mesh;
  double distance_m;
};

/// Every object is seen at the box's apparent size (the box's bounding sphere at 0.5 m), so the
/// table compares the cost of faces, not of screen area.
double distanceForBoxSize(const Mesh& mesh) {
  const double box_radius = 0.5 * Eigen::Vector3d(0.09, 0.06, 0.04).norm();
  return 0.5 * mesh.boundingRadius() / box_radius;
}

BenchObject makeBenchObject(const std::string& name, unsigned seed) {
  const Eigen::Vector3f box_extents(0.09f, 0.06f, 0.04f);
  // Cylinder face counts of Table II include the two caps.
  auto cylinder = [&](int faces) {
    return makeCylinder(0.035f, 0.10f, faces - 2, synth::makeCylinderTexture(seed));
  };
  Mesh mesh;
  if (name == "box")
    mesh = makeBox(box_extents, synth::makeBoxTexture(box_extents, seed));
  else if (name == "cylinder-low")
    mesh = cylinder(24);
  else if (name == "cylinder-mid")
    mesh = cylinder(96);
  else if (name == "cylinder-high")
    mesh = cylinder(384);
  else if (name == "scene")
    mesh = synth::makeTableScene(seed);
  else if (name == "blocks")
    mesh = makeBlockScene(16, 0.16f, seed,
                          synth::makeBoxTexture(Eigen::Vector3f(0.03f, 0.03f, 0.03f), seed + 7));
  // The block grid's 256 blocks would be 5 px wide at the box's apparent size, too fine to
  // track (its texture and most of its edges vanish): it is seen at 0.6 m, about 1.6x the
  // box's size, so it measures screen area as much as faces. The table scene's parts are
  // 1-7 cm and it is seen at the box's apparent size like every other object.
  if (name == "blocks") return {name, mesh, 0.6};
  if (!mesh.vertices.empty()) return {name, mesh, distanceForBoxSize(mesh)};
  throw Error("unknown bench object '" + name +
              "' (box, cylinder-low, cylinder-mid, cylinder-high, scene, blocks)");
}

/// Frames and ground truth of one object's sequence.
struct BenchSequence {
  synth::Sequence truth;
  std::vector<cv::Mat> frames;
};

BenchSequence renderSequence(const BenchObject& object, int frames, const std::string& gl_backend) {
  synth::SequenceSpec spec;
  spec.frames = frames;
  spec.distance_m = object.distance_m;
  spec.validate();
  BenchSequence seq{synth::makeTrajectory(spec, object.mesh), {}};
  auto context = gl::Context::create(gl::parseBackend(gl_backend));
  synth::SequenceRenderer renderer(*context, object.mesh, spec);
  for (int i = 0; i < frames; ++i)
    seq.frames.push_back(renderer.renderFrame(i, seq.truth.camera_T_object[i]));
  return seq;
}

/// Timing and accuracy of one (object, budget) cell.
struct Cell {
  std::string object, budget;
  size_t faces = 0;
  double ms = 0;
  StageTimes stages;  // per-frame means
  AccuracySummary accuracy;
};

Cell runCell(const BenchObject& object, const BenchSequence& seq, const TrackerConfig& config,
             const std::string& budget, std::string& renderer_name) {
  Tracker tracker(seq.truth.camera, config);
  renderer_name = tracker.rendererName();
  const int id = tracker.addModel(object.mesh);
  tracker.setPose(id, seq.truth.camera_T_object[0]);
  Cell cell;
  cell.object = object.name;
  cell.budget = budget;
  cell.faces = object.mesh.faceCount();
  std::vector<PoseError> errors;
  double total_ms = 0;
  for (size_t i = 0; i < seq.frames.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const ObjectEstimate e = tracker.track(seq.frames[i]).at(id);
    total_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const StageTimes& s = tracker.lastStageTimes();
    cell.stages.undistort += s.undistort;
    cell.stages.camera_edges += s.camera_edges;
    cell.stages.model_edges += s.model_edges;
    cell.stages.particles += s.particles;
    cell.stages.evaluate += s.evaluate;
    errors.push_back(poseError(e.camera_T_object, seq.truth.camera_T_object[i]));
  }
  const double n = static_cast<double>(seq.frames.size());
  cell.ms = total_ms / n;
  for (double* v : {&cell.stages.undistort, &cell.stages.camera_edges, &cell.stages.model_edges,
                    &cell.stages.particles, &cell.stages.evaluate})
    *v /= n;
  cell.accuracy = summarizeAccuracy(errors);
  return cell;
}

/// Recognition time and rate of one object (BLORT Sec. V, Table I's "time per object").
struct RecognitionCell {
  std::string object;
  size_t views = 0, features = 0, entries = 0;
  int frames = 0, found = 0, exact = 0;   // exact: within 1 cm / 5 deg of the truth
  double features_ms = 0, object_ms = 0;  // per frame: SIFT; matching + RANSAC of this object
};

/// Learns `object` from 18 rendered turntable views at its bench distance (ground-truth poses,
/// another background than the sequence) and recognises it in `count` evenly spaced frames of
/// its sequence.
RecognitionCell runRecognition(const BenchObject& object, const BenchSequence& seq, int count,
                               const std::string& gl_backend) {
  RecognitionCell cell;
  cell.object = object.name;
  const Camera& camera = seq.truth.camera;
  {
    auto context = gl::Context::create(gl::parseBackend(gl_backend));
    synth::SequenceSpec spec;
    spec.seed = 77;
    spec.distance_m = object.distance_m;
    synth::SequenceRenderer renderer(*context, object.mesh, spec);
    ObjectLearner learner(camera, object.mesh);
    int index = 0;
    for (const Isometry3d& pose :
         turntablePoses(object.mesh, object.distance_m, 8, {25.0, -25.0}, true))
      learner.addView(renderer.renderFrame(index, pose), pose, index), ++index;
    cell.views = static_cast<size_t>(index);
    const ObjectModel model = learner.finish(object.name, object.mesh, "bench turntable");
    cell.features = model.codebook.sampleCount();
    cell.entries = model.codebook.entryCount();
    Recognizer recognizer(camera);
    recognizer.addObject(model);
    const int n = static_cast<int>(seq.frames.size());
    count = std::min(count, n);
    for (int k = 0; k < count; ++k) {
      const int i = static_cast<int>((k + 0.5) * n / count);
      const std::vector<Detection> found = recognizer.recognize(seq.frames[i]);
      ++cell.frames;
      cell.features_ms += recognizer.lastTimes().features_ms;
      cell.object_ms += recognizer.lastTimes().object_ms.at(0);
      if (found.empty()) continue;
      ++cell.found;
      const PoseError e = poseError(found.front().camera_T_object, seq.truth.camera_T_object[i]);
      cell.exact += e.translation_m < 0.01 && e.rotation_rad < 5 * M_PI / 180;
    }
  }
  if (cell.frames > 0) cell.features_ms /= cell.frames, cell.object_ms /= cell.frames;
  return cell;
}

void printRecognition(const std::vector<RecognitionCell>& cells) {
  std::printf(
      "\n### Recognition time per object and frame (BLORT Sec. V; learned from rendered views)\n\n"
      "| object | views | features -> entries | frames | found | within 1 cm / 5 deg | SIFT ms "
      "| match + RANSAC ms | ms per object |\n|---|---|---|---|---|---|---|---|---|\n");
  for (const RecognitionCell& c : cells)
    std::printf("| %s | %zu | %zu -> %zu | %d | %d | %d | %.1f | %.1f | %.1f |\n", c.object.c_str(),
                c.views, c.features, c.entries, c.frames, c.found, c.exact, c.features_ms,
                c.object_ms, c.features_ms + c.object_ms);
  std::printf(
      "(SIFT runs once per frame for all objects; \"ms per object\" is SIFT plus this object's "
      "matching and RANSAC, as when it is the only object searched for)\n");
}

/// A comma-separated option value that must not be empty.
std::vector<std::string> nonEmptyList(const std::string& text) {
  std::vector<std::string> out = splitList(text);
  if (out.empty()) throw Error("empty list '" + text + "'");
  return out;
}

std::string budgetOf(const ParticleFilterConfig& f) {
  return std::to_string(f.iterations) + "x" + std::to_string(f.particles);
}

void printTableII(const std::vector<Cell>& cells, const std::vector<std::string>& objects,
                  const std::vector<std::string>& budgets) {
  std::printf("### Table II: frames per second (640x480, textured, image processing included)\n\n");
  std::printf("| object | faces |");
  for (const std::string& b : budgets) std::printf(" %s |", b.c_str());
  std::printf("\n|---|---|");
  for (size_t i = 0; i < budgets.size(); ++i) std::printf("---|");
  std::printf("\n");
  for (const std::string& o : objects) {
    size_t faces = 0;
    std::string row;
    for (const std::string& b : budgets)
      for (const Cell& c : cells)
        if (c.object == o && c.budget == b) {
          faces = c.faces;
          char buf[32];
          std::snprintf(buf, sizeof buf, " %.1f |", 1000 / c.ms);
          row += buf;
        }
    std::printf("| %s | %zu |%s\n", o.c_str(), faces, row.c_str());
  }
}

void printBreakdown(const std::vector<Cell>& cells) {
  std::printf("\n### Per-stage breakdown (ms/frame) and accuracy (within 5 cm / 5 deg)\n\n");
  std::printf(
      "| object | particles | total | frame upload | image processing | edge-texture re-projection "
      "|"
      " particle evaluation | filter (resample, perturb, mean, refine) | success | median mm | "
      "median deg |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Cell& c : cells)
    std::printf("| %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f%% | %.2f | %.2f |\n",
                c.object.c_str(), c.budget.c_str(), c.ms, c.stages.undistort, c.stages.camera_edges,
                c.stages.model_edges, c.stages.evaluate, c.stages.particles - c.stages.evaluate,
                100 * c.accuracy.success_rate, 1000 * c.accuracy.median_translation_m,
                c.accuracy.median_rotation_rad * 180 / M_PI);
}

void writeCsv(const std::string& path, const std::vector<Cell>& cells,
              const std::string& renderer) {
  std::ofstream csv(path);
  if (!csv) throw Error(path + ": cannot write benchmark CSV");
  csv << "object,faces,budget,ms_per_frame,fps,upload_ms,camera_edges_ms,model_edges_ms,evaluate_"
         "ms,"
         "filter_ms,success_rate,median_translation_m,median_rotation_deg,renderer,cpu,build\n";
  for (const Cell& c : cells)
    csv << c.object << ',' << c.faces << ',' << c.budget << ',' << c.ms << ',' << 1000 / c.ms << ','
        << c.stages.undistort << ',' << c.stages.camera_edges << ',' << c.stages.model_edges << ','
        << c.stages.evaluate << ',' << c.stages.particles - c.stages.evaluate << ','
        << c.accuracy.success_rate << ',' << c.accuracy.median_translation_m << ','
        << c.accuracy.median_rotation_rad * 180 / M_PI << ",\"" << renderer << "\",\"" << cpuModel()
        << "\"," << buildType() << '\n';
  if (!csv) throw Error(path + ": write failed");
}

/// One curve of the Fig. 10 plot: fps at each particle count for one object and R.
struct Curve {
  std::string label;
  std::vector<std::pair<int, double>> points;  // (particles per iteration, fps)
};

/// Draws fps against particles per iteration with OpenCV; the red bands mark too low a frame
/// rate (< 30 fps, bottom) and too few particles (< 50, left), as in the paper's Fig. 10.
void drawFig10(const std::string& path, const std::vector<Curve>& curves,
               const std::string& title) {
  const int W = 900, H = 600, left = 80, right = 220, top = 50, bottom = 70;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  int max_n = 1;
  double max_fps = 30;
  for (const Curve& c : curves)
    for (const auto& [n, fps] : c.points) {
      max_n = std::max(max_n, n);
      max_fps = std::max(max_fps, fps);
    }
  const double y_max = std::ceil(max_fps * 1.1 / 50.0) * 50.0;
  auto px = [&](double n) { return left + static_cast<int>((W - left - right) * n / max_n); };
  auto py = [&](double fps) {
    return H - bottom - static_cast<int>((H - top - bottom) * fps / y_max);
  };
  cv::Mat band = img.clone();
  cv::rectangle(band, cv::Point(left, py(30)), cv::Point(W - right, H - bottom),
                cv::Scalar(200, 200, 255), cv::FILLED);
  cv::rectangle(band, cv::Point(left, top), cv::Point(px(50), H - bottom),
                cv::Scalar(200, 200, 255), cv::FILLED);
  cv::addWeighted(band, 0.6, img, 0.4, 0, img);
  const cv::Scalar black(0, 0, 0), grey(180, 180, 180);
  for (int k = 0; k <= 5; ++k) {
    const double fps = y_max * k / 5;
    cv::line(img, cv::Point(left, py(fps)), cv::Point(W - right, py(fps)), grey, 1);
    cv::putText(img, std::to_string(static_cast<int>(fps)), cv::Point(left - 50, py(fps) + 5),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  }
  for (int k = 0; k <= 6; ++k) {
    const int n = max_n * k / 6;
    cv::putText(img, std::to_string(n), cv::Point(px(n) - 12, H - bottom + 22),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, cv::Point(left, top), cv::Point(W - right, H - bottom), black, 1);
  cv::putText(img, "particles per iteration", cv::Point(left + 200, H - 20),
              cv::FONT_HERSHEY_SIMPLEX, 0.6, black, 1, cv::LINE_AA);
  cv::putText(img, "fps", cv::Point(left - 50, top - 12), cv::FONT_HERSHEY_SIMPLEX, 0.6, black, 1,
              cv::LINE_AA);
  cv::putText(img, title, cv::Point(left, 22), cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1,
              cv::LINE_AA);
  const cv::Scalar colours[] = {{200, 80, 0},  {0, 150, 0},   {0, 0, 200},
                                {150, 0, 150}, {0, 140, 200}, {90, 90, 90}};
  for (size_t i = 0; i < curves.size(); ++i) {
    const cv::Scalar colour = colours[i % 6];
    const auto& pts = curves[i].points;
    for (size_t k = 0; k < pts.size(); ++k) {
      const cv::Point p(px(pts[k].first), py(pts[k].second));
      cv::circle(img, p, 4, colour, cv::FILLED, cv::LINE_AA);
      if (k)
        cv::line(img, cv::Point(px(pts[k - 1].first), py(pts[k - 1].second)), p, colour, 2,
                 cv::LINE_AA);
    }
    const int ly = top + 20 + 25 * static_cast<int>(i);
    cv::line(img, cv::Point(W - right + 15, ly), cv::Point(W - right + 45, ly), colour, 2,
             cv::LINE_AA);
    cv::putText(img, curves[i].label, cv::Point(W - right + 52, ly + 5), cv::FONT_HERSHEY_SIMPLEX,
                0.5, black, 1, cv::LINE_AA);
  }
  if (!cv::imwrite(path, img)) throw Error(path + ": cannot write plot");
}

/// Resident memory per object and its drift over a long run (back and forth along the
/// sequence, so the motion stays continuous).
void runMemory(const BenchObject& object, const BenchSequence& seq, const TrackerConfig& config,
               int frames) {
  auto probe = gl::Context::create(gl::parseBackend(config.gl_backend));
  const double gpu_before = freeGpuMiB(*probe);
  const double rss_before = residentMiB();
  Tracker tracker(seq.truth.camera, config);
  const double rss_tracker = residentMiB();
  const int id = tracker.addModel(object.mesh);
  tracker.setPose(id, seq.truth.camera_T_object[0]);
  tracker.track(seq.frames[0]);
  const double rss_object = residentMiB();
  const double gpu_object = freeGpuMiB(*probe);
  const int n = static_cast<int>(seq.frames.size());
  double rss_warm = 0, rss_peak = 0;
  const int warm_frame = std::min(frames / 10, 1000);
  for (int i = 1; i < frames; ++i) {
    const int period = 2 * (n - 1);
    const int k = i % period;
    tracker.track(seq.frames[k < n ? k : period - k]);
    if (i == warm_frame) rss_warm = residentMiB();
    if (i >= warm_frame) rss_peak = std::max(rss_peak, residentMiB());
    if (i % 1000 == 0)
      std::fprintf(stderr, "  memory run: frame %d / %d, %.1f MiB resident\n", i, frames,
                   residentMiB());
  }
  const double rss_end = residentMiB();
  std::printf("\n### Memory (%s, %d frames)\n\n", object.name.c_str(), frames);
  std::printf("| measure | value |\n|---|---|\n");
  std::printf("| resident before the tracker | %.1f MiB |\n", rss_before);
  std::printf(
      "| one more tracker (GL context, backend; this process ran others before) | %.1f MiB |\n",
      rss_tracker - rss_before);
  std::printf("| per tracked object (model, particles, first frame) | %.1f MiB |\n",
              rss_object - rss_tracker);
  if (gpu_before >= 0)
    std::printf("| GPU memory per tracker + object | %.1f MiB |\n", gpu_before - gpu_object);
  else
    std::printf("| GPU memory | n/a (renderer has no GL_NVX_gpu_memory_info) |\n");
  std::printf("| resident at frame %d / at the end / peak after it | %.1f / %.1f / %.1f MiB |\n",
              warm_frame, rss_warm, rss_end, rss_peak);
  std::printf("| drift after warm-up | %+.2f%% |\n", 100 * (rss_end - rss_warm) / rss_warm);
}

/// Particle scheduling: three boxes side by side at 0.6 m, each moving (rotating 2.5 deg and
/// bobbing up to 4 mm per frame) in its own phase, tracked by one tracker with a frame budget.
/// Reports per phase the frame time against the budget and the particles each object got.
void runSchedule(const TrackerConfig& base, double budget_ms, int frames) {
  synth::SequenceSpec spec;
  spec.frames = frames;
  spec.validate();
  const Camera camera = spec.camera();
  const int objects = 3;
  auto moving = [&](int object, int frame) {
    const int phase = 4 * frame / frames;  // 0: all still, 1: box 0, 2: boxes 1 and 2, 3: still
    return (phase == 1 && object == 0) || (phase == 2 && object > 0);
  };
  std::vector<Mesh> meshes;
  std::vector<std::vector<Isometry3d>> truth(objects);
  for (int k = 0; k < objects; ++k) {
    const Eigen::Vector3f extents(0.09f, 0.06f, 0.04f);
    meshes.push_back(makeBox(extents, synth::makeBoxTexture(extents, 11 + k)));
    const Eigen::Vector3d axis = Eigen::Vector3d(0.3 * k - 0.3, 1.0, 0.4).normalized();
    double angle = 0, phase_time = 0;
    for (int i = 0; i < frames; ++i) {
      if (moving(k, i)) {
        angle += 2.5 * M_PI / 180;
        phase_time += 1;
      }
      const Eigen::Quaterniond tilt(
          Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, 0.4, 0).normalized()));
      const Eigen::Quaterniond spin(Eigen::AngleAxisd(angle, axis));
      const Eigen::Vector3d position(0.12 * (k - 1), 0.025 * std::sin(phase_time / 10.0), 0.6);
      truth[k].push_back(makeTransform(position, spin * tilt));
    }
  }
  std::fprintf(stderr, "bench: scheduling, rendering %d frames of 3 boxes\n", frames);
  std::vector<cv::Mat> video;
  {
    auto context = gl::Context::create(gl::parseBackend(base.gl_backend));
    std::vector<std::unique_ptr<synth::SequenceRenderer>> renderers;
    for (const Mesh& m : meshes)
      renderers.push_back(std::make_unique<synth::SequenceRenderer>(*context, m, spec));
    for (int i = 0; i < frames; ++i) {
      // Same spec and frame index: identical backgrounds, so alpha compositing is exact.
      cv::Mat frame;
      renderers[0]->renderFrame(i, truth[0][i]).convertTo(frame, CV_32FC3);
      for (int k = 1; k < objects; ++k) {
        cv::Mat layer;
        renderers[k]->renderFrame(i, truth[k][i]).convertTo(layer, CV_32FC3);
        cv::Mat alpha;
        cv::cvtColor(renderers[k]->lastFrameInfo().object_alpha, alpha, cv::COLOR_GRAY2BGR);
        frame = frame.mul(cv::Scalar::all(1.0) - alpha) + layer.mul(alpha);
      }
      frame.convertTo(frame, CV_8UC3);
      video.push_back(frame);
    }
  }
  TrackerConfig config = base;
  config.schedule.frame_budget_ms = budget_ms;
  Tracker tracker(camera, config);
  for (int k = 0; k < objects; ++k) tracker.setPose(tracker.addModel(meshes[k]), truth[k][0]);
  struct Phase {
    double ms = 0;
    int frames = 0, within = 0;
    double particles[3] = {0, 0, 0};
    int success[3] = {0, 0, 0};
  } phases[4];
  const int warm_up = 5;  // the cost model needs a few frames to be measured
  for (int i = 0; i < frames; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<ObjectEstimate> estimates = tracker.track(video[i]);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (i < warm_up) continue;
    Phase& p = phases[std::min(3, 4 * i / frames)];
    p.ms += ms;
    ++p.frames;
    p.within += std::abs(ms - budget_ms) <= 0.1 * budget_ms;
    for (int k = 0; k < objects; ++k) {
      p.particles[k] += estimates[k].particles;
      const PoseError e = poseError(estimates[k].camera_T_object, truth[k][i]);
      p.success[k] += e.translation_m <= 0.05 && e.rotation_rad <= 5 * M_PI / 180;
    }
  }
  std::printf("\n### Particle scheduling: frame budget %.1f ms, 3 boxes (R = %d)\n\n", budget_ms,
              config.filter.iterations);
  std::printf(
      "| phase | moving | mean ms/frame | vs budget | frames within 10%% | particles box 0 / 1 / 2 "
      "|"
      " success box 0 / 1 / 2 |\n|---|---|---|---|---|---|---|\n");
  const char* movers[4] = {"none", "box 0", "boxes 1, 2", "none"};
  for (int q = 0; q < 4; ++q) {
    const Phase& p = phases[q];
    if (!p.frames) continue;
    const double mean = p.ms / p.frames;
    std::printf(
        "| %d | %s | %.2f | %+.1f%% | %.0f%% | %.0f / %.0f / %.0f | %.0f%% / %.0f%% / %.0f%% |\n",
        q, movers[q], mean, 100 * (mean - budget_ms) / budget_ms, 100.0 * p.within / p.frames,
        p.particles[0] / p.frames, p.particles[1] / p.frames, p.particles[2] / p.frames,
        100.0 * p.success[0] / p.frames, 100.0 * p.success[1] / p.frames,
        100.0 * p.success[2] / p.frames);
  }
}

}  // namespace

int runBench(int argc, char** argv) {
  for (int i = 2; i < argc; ++i)
    if (std::string(argv[i]) == "--help") {
      std::printf("%s", kUsage);
      return 0;
    }
  const Args args(argc, argv, 2,
                  {"objects", "budgets", "frames", "csv", "plot", "plot-particles", "memory-frames",
                   "schedule", "recognition-frames", "config", "backend", "gl-backend"},
                  {});
  const int frames = args.integer("frames", 100);
  if (frames < 2) throw Error("--frames must be at least 2");
  const int memory_frames = args.integer("memory-frames", 0);
  if (memory_frames < 0) throw Error("--memory-frames must not be negative");
  const int recognition_frames = args.integer("recognition-frames", 10);
  if (recognition_frames < 0) throw Error("--recognition-frames must not be negative");
  TrackerConfig base;
  if (args.has("config")) base = TrackerConfig::load(args.get("config"));
  if (args.has("backend")) base.backend = args.get("backend");
  if (args.has("gl-backend")) base.gl_backend = args.get("gl-backend");
  base.validate();

  std::vector<std::string> budgets;
  for (const std::string& b : nonEmptyList(args.get("budgets", "2x50,3x100,4x300,default"))) {
    const std::string budget = b == "default" ? budgetOf(base.filter) : b;
    ParticleFilterConfig check;
    parseParticleBudget(budget, check);  // rejects bad budgets before any work
    if (std::find(budgets.begin(), budgets.end(), budget) == budgets.end())
      budgets.push_back(budget);
  }
  const std::vector<std::string> object_names =
      nonEmptyList(args.get("objects", "box,cylinder-low,cylinder-mid,cylinder-high,scene"));
  std::vector<BenchObject> objects;
  for (const std::string& name : object_names) objects.push_back(makeBenchObject(name, 1));

  std::vector<Cell> cells;
  std::vector<RecognitionCell> recognition;
  std::string renderer_name;
  for (const BenchObject& object : objects) {
    std::fprintf(stderr, "bench: %s (%zu faces): rendering %d frames\n", object.name.c_str(),
                 object.mesh.faceCount(), frames);
    const BenchSequence seq = renderSequence(object, frames, base.gl_backend);
    if (recognition_frames > 0) {
      std::fprintf(stderr, "  %s: learning and recognition in %d frames\n", object.name.c_str(),
                   recognition_frames);
      recognition.push_back(runRecognition(object, seq, recognition_frames, base.gl_backend));
    }
    for (const std::string& budget : budgets) {
      TrackerConfig config = base;
      parseParticleBudget(budget, config.filter);
      cells.push_back(runCell(object, seq, config, budget, renderer_name));
      std::fprintf(stderr, "  %s %s: %.2f ms/frame (%.1f fps)\n", object.name.c_str(),
                   budget.c_str(), cells.back().ms, 1000 / cells.back().ms);
    }
  }
  std::printf("renderer: %s\ncpu: %s (%s build)\n640x480, %d frames per object\n\n",
              renderer_name.c_str(), cpuModel().c_str(), buildType(), frames);
  printTableII(cells, object_names, budgets);
  printBreakdown(cells);
  if (!recognition.empty()) printRecognition(recognition);
  if (args.has("csv")) writeCsv(args.get("csv"), cells, renderer_name);

  if (args.has("plot")) {
    std::vector<int> counts;
    for (const std::string& s :
         nonEmptyList(args.get("plot-particles", "25,50,100,200,300,400,600"))) {
      ParticleFilterConfig check;
      parseParticleBudget("1x" + s, check);
      counts.push_back(check.particles);
    }
    std::vector<Curve> curves;
    for (const std::string& name : {std::string("box"), std::string("scene")}) {
      const BenchObject object = makeBenchObject(name, 1);
      const BenchSequence seq = renderSequence(object, std::min(frames, 60), base.gl_backend);
      for (int r : {2, 3, 4}) {
        Curve curve;
        curve.label = name + " R=" + std::to_string(r);
        for (int n : counts) {
          TrackerConfig config = base;
          config.filter.iterations = r;
          config.filter.particles = n;
          const Cell c = runCell(object, seq, config, std::to_string(r) + "x" + std::to_string(n),
                                 renderer_name);
          curve.points.emplace_back(n, 1000 / c.ms);
          std::fprintf(stderr, "  plot %s %dx%d: %.1f fps\n", name.c_str(), r, n, 1000 / c.ms);
        }
        curves.push_back(curve);
      }
    }
    drawFig10(args.get("plot"), curves, "blort: fps vs particles - " + renderer_name);
    std::printf("\nFig. 10 plot written to %s\n", args.get("plot").c_str());
  }
  if (args.has("schedule")) runSchedule(base, args.number("schedule", 30.0), std::max(frames, 80));
  if (memory_frames > 0) {
    const BenchObject box = makeBenchObject("box", 1);
    runMemory(box, renderSequence(box, frames, base.gl_backend), base, memory_frames);
  }
  return 0;
}

}  // namespace blort::cli
