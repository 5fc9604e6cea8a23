// blort_recognition_bench: recognition rate and time per object in the style of BLORT's
// Table I, plus the ViSP cube experiment (learn from frames 0-99, recognise 100-217).
//
//   blort_recognition_bench [--images N] [--objects N] [--no-visp] [--no-table] [--visp-dir D]
//                           [--verbose] [--cylinder-print distinct|repeated] [--config R.yaml]
//                           [--learn-config L.yaml] [--rematch R] [--rings E1,E2,...]
//
// --rings sets the elevations (degrees) of the Table I learning views, 8 around at each, plus
// top and bottom [25,-25].
//
// --learn-config loads the LearnConfig of both learnings (the Table I objects are learned from
// ground-truth views, so the tracker's keyframe rules do not apply there). --config loads a
// RecognizerConfig (YAML, as RecognizerConfig::save writes; the default
// configuration otherwise); --rematch then sets RecognizerConfig::rematch_ratio (0: no pose-guided
// re-matching).
//
// The cylinders carry distinct labels by default (synth::makeCylinderLabelTexture); `repeated`
// gives the tracking suites' label, whose band layout, stripes and logos repeat around the
// cylinder and across objects (the Table I figures before that change were measured with it).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/gl/context.h"
#include "blort/recognizer/learner.h"
#include "blort/recognizer/recognizer.h"
#include "blort/synth/sequence.h"
#include "blort/tracker/tracker.h"

using namespace blort;

namespace {

constexpr double kDeg = M_PI / 180;
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct Subject {
  std::string name;
  Mesh mesh;
};

/// Eight packaging-like objects with different shapes and textures.
std::vector<Subject> makeSubjects(int count, bool distinct_cylinder_print) {
  const Eigen::Vector3f boxes[4] = {
      {0.12f, 0.08f, 0.06f}, {0.16f, 0.10f, 0.05f}, {0.10f, 0.10f, 0.10f}, {0.14f, 0.09f, 0.04f}};
  const float cylinders[4][2] = {{0.035f, 0.12f}, {0.04f, 0.10f}, {0.03f, 0.14f}, {0.045f, 0.09f}};
  std::vector<Subject> out;
  for (int i = 0; i < 4; ++i) {
    out.push_back({"box" + std::to_string(i + 1),
                   makeBox(boxes[i], synth::makeBoxTexture(boxes[i], 100 + i))});
    out.push_back({"cylinder" + std::to_string(i + 1),
                   makeCylinder(cylinders[i][0], cylinders[i][1], 32,
                                distinct_cylinder_print ? synth::makeCylinderLabelTexture(200 + i)
                                                        : synth::makeCylinderTexture(200 + i))});
  }
  out.resize(std::min<size_t>(out.size(), count));
  return out;
}

synth::SequenceSpec spec(unsigned seed) {
  synth::SequenceSpec s;
  s.seed = seed;
  s.frames = 400;
  s.background_pan_px_per_frame = 0;
  return s;
}

/// Dim light: gain 0.35 plus sensor noise (sigma 3 grey levels), as a darker room would give.
cv::Mat dim(const cv::Mat& frame, unsigned seed) {
  cv::Mat out;
  frame.convertTo(out, CV_32FC3, 0.35);
  cv::Mat noise(frame.size(), CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 3);
  out += noise;
  out.convertTo(out, CV_8UC3);
  return out;
}

struct Cell {
  int images = 0, correct = 0, detected = 0, false_positives = 0;
  double ms_features = 0, ms_objects = 0;
};

void tableOne(int images, int count, bool distinct_cylinder_print, bool verbose,
              const RecognizerConfig& config, const LearnConfig& learn_config,
              const std::vector<double>& rings) {
  auto context = gl::Context::create();
  const std::vector<Subject> subjects = makeSubjects(count, distinct_cylinder_print);
  std::printf("Cylinder print: %s\n", distinct_cylinder_print
                                          ? "distinct labels (makeCylinderLabelTexture)"
                                          : "repeated band (makeCylinderTexture)");
  const Camera camera = spec(1).camera();
  Recognizer recognizer(camera, config);
  std::printf("Learning %zu objects from %zu rendered turntable views each (8 around at",
              subjects.size(), 8 * rings.size() + 2);
  for (double r : rings) std::printf(" %+.0f", r);
  std::printf(" deg elevation, top, bottom):\n");
  size_t total_samples = 0, total_entries = 0;
  for (size_t i = 0; i < subjects.size(); ++i) {
    const auto t0 = Clock::now();
    synth::SequenceRenderer renderer(*context, subjects[i].mesh,
                                     spec(10 + static_cast<unsigned>(i)));
    ObjectLearner learner(camera, subjects[i].mesh, learn_config);
    int index = 0;
    for (const Isometry3d& pose : turntablePoses(subjects[i].mesh, 0.45, 8, rings, true))
      learner.addView(renderer.renderFrame(index, pose), pose, index), ++index;
    const ObjectModel object = learner.finish(subjects[i].name, subjects[i].mesh, "turntable");
    recognizer.addObject(object);
    total_samples += object.codebook.sampleCount();
    total_entries += object.codebook.entryCount();
    std::printf("  %-10s %5zu features -> %5zu entries (%.2fx), learned in %.1f s\n",
                subjects[i].name.c_str(), object.codebook.sampleCount(),
                object.codebook.entryCount(), object.codebook.compression(), msSince(t0) / 1000);
  }
  std::printf("  all: %zu features -> %zu entries, compression %.2fx\n\n", total_samples,
              total_entries,
              static_cast<double>(total_samples) / std::max<size_t>(1, total_entries));

  const double distances[2] = {0.5, 1.0};
  const char* lights[2] = {"normal", "dim"};
  Cell cells[2][2];
  std::vector<std::vector<Cell>> per_object(subjects.size(), std::vector<Cell>(4));
  for (size_t i = 0; i < subjects.size(); ++i) {
    synth::SequenceRenderer renderer(*context, subjects[i].mesh,
                                     spec(500 + static_cast<unsigned>(i)));
    std::mt19937 rng(1000 + static_cast<unsigned>(i));
    std::uniform_real_distribution<double> az(0, 360), el(-50, 50), roll(-180, 180), off(-1, 1);
    for (int d = 0; d < 2; ++d)
      for (int l = 0; l < 2; ++l)
        for (int k = 0; k < images; ++k) {
          const double distance = distances[d] * (0.95 + 0.1 * (off(rng) + 1) / 2);
          // Image position: anywhere the object stays inside the view (offset scales with
          // distance).
          const Eigen::Vector2d offset(0.12 * distance * off(rng), 0.08 * distance * off(rng));
          const double view_az = az(rng), view_el = el(rng);
          const Isometry3d truth =
              viewPose(subjects[i].mesh, view_az, view_el, roll(rng), distance, offset);
          cv::Mat frame = renderer.renderFrame(40 * d + 20 * l + k, truth);
          if (l == 1) frame = dim(frame, 7 * k + 1);
          const std::vector<Detection> found = recognizer.recognize(frame);
          Cell& c = cells[d][l];
          Cell& o = per_object[i][2 * d + l];
          ++c.images, ++o.images;
          c.ms_features += recognizer.lastTimes().features_ms;
          for (double ms : recognizer.lastTimes().object_ms) c.ms_objects += ms;
          bool got = false, exact = false;
          for (const Detection& det : found) {
            if (det.object != static_cast<int>(i)) {
              ++c.false_positives;
              if (verbose)
                std::printf(
                    "    FP: %s in image of %s: %d inliers / %d matches / %d detected (c=%.2f, "
                    "outline %.2f)\n",
                    det.name.c_str(), subjects[i].name.c_str(), det.inliers, det.matches,
                    det.detected, det.confidence, det.outline_support);
              continue;
            }
            if (got) continue;  // best detection of the shown object only
            got = true;
            const double te = (det.camera_T_object.translation() - truth.translation()).norm();
            const double re = rotationDistance(det.camera_T_object, truth);
            exact = te < 0.01 && re < 5 * kDeg;
            if (verbose)
              std::printf(
                  "    %s d=%.1f %s: %d inliers / %d matches / %d detected (c=%.2f, outline %.2f, "
                  "%d iterations) err %.1f mm %.1f deg\n",
                  subjects[i].name.c_str(), distances[d], lights[l], det.inliers, det.matches,
                  det.detected, det.confidence, det.outline_support, det.iterations, te * 1e3,
                  re / kDeg);
            if (verbose)
              for (const Isometry3d& alt : det.alternatives)
                std::printf("      alternative: err %.1f mm %.1f deg\n",
                            1e3 * (alt.translation() - truth.translation()).norm(),
                            rotationDistance(alt, truth) / kDeg);
          }
          if (verbose && !exact)
            std::printf("    %s d=%.1f %s: %s at azimuth %.0f, elevation %.0f deg\n",
                        subjects[i].name.c_str(), distances[d], lights[l],
                        got ? "wrong pose" : "not found", view_az, view_el);
          c.detected += got, o.detected += got;
          c.correct += exact, o.correct += exact;
        }
  }
  std::printf(
      "Recognition (Table I style): %d images per object and condition, %zu objects in the "
      "database;\n"
      "correct = shown object found with pose within 1 cm / 5 deg; FP = detections of objects not "
      "shown\n\n",
      images, subjects.size());
  std::printf("%-8s %-7s %9s %9s %5s %12s %14s\n", "distance", "light", "correct", "found", "FP",
              "SIFT ms/img", "ms per object");
  for (int d = 0; d < 2; ++d)
    for (int l = 0; l < 2; ++l) {
      const Cell& c = cells[d][l];
      std::printf("%-8.2f %-7s %8.1f%% %8.1f%% %5d %12.1f %14.1f\n", distances[d], lights[l],
                  100.0 * c.correct / std::max(1, c.images),
                  100.0 * c.detected / std::max(1, c.images), c.false_positives,
                  c.ms_features / std::max(1, c.images),
                  (c.ms_features / subjects.size() + c.ms_objects / subjects.size()) /
                      std::max(1, c.images));
    }
  std::printf("\nPer object (correct of %d: near/normal near/dim far/normal far/dim):\n", images);
  for (size_t i = 0; i < subjects.size(); ++i)
    std::printf("  %-10s %2d %2d %2d %2d\n", subjects[i].name.c_str(), per_object[i][0].correct,
                per_object[i][1].correct, per_object[i][2].correct, per_object[i][3].correct);
  std::printf("(ms per object = (SIFT + matching/RANSAC of all objects) / objects, per image)\n\n");
}

void vispCube(const std::filesystem::path& visp, const RecognizerConfig& config,
              const LearnConfig& learn_config, bool verbose) {
  const auto mbt = visp / "mbt";
  if (!std::filesystem::exists(mbt / "cube.cao")) {
    std::printf("ViSP cube: %s not found, skipped\n", (mbt / "cube.cao").c_str());
    return;
  }
  const Camera camera = Camera::fromVispXml((mbt / "cube.xml").string(), 640, 480);
  const Mesh cube = loadCao((mbt / "cube.cao").string());
  const Isometry3d initial = readVispPos((mbt / "cube.0.pos").string());
  auto frame = [&](int i) {
    char name[64];
    std::snprintf(name, sizeof(name), "image%04d.pgm", i);
    const cv::Mat img = cv::imread((mbt / "cube" / name).string(), cv::IMREAD_GRAYSCALE);
    if (img.empty()) throw Error(std::string(name) + ": cannot read");
    return img;
  };
  // Learning by showing: the tracker follows the cube through frames 0-99 (texture captured),
  // keyframes are automatic.
  const TrackerConfig tracker_config;
  VideoLearner learner(camera, cube, initial, tracker_config, learn_config);
  double min_c = 1, max_c = 0;
  for (int i = 0; i < 100; ++i) {
    const LearnFrameStatus s = learner.process(frame(i));
    min_c = std::min(min_c, s.estimate.confidence);
    max_c = std::max(max_c, s.estimate.confidence);
  }
  std::printf("ViSP cube: tracker confidence over frames 0-99 in [%.2f, %.2f]\n", min_c, max_c);
  const ObjectModel object = learner.finish("cube", "ViSP mbt/cube frames 0-99");
  std::printf("ViSP cube: learned from frames 0-99: %zu keyframes (", object.info.keyframes.size());
  for (const auto& k : object.info.keyframes) std::printf(" %d", k.frame);
  std::printf(" ), %zu features -> %zu entries\n", object.codebook.sampleCount(),
              object.codebook.entryCount());
  if (verbose)
    for (const auto& k : object.info.keyframes) {
      const Eigen::Vector3d t = k.camera_T_object.translation();
      std::printf("    keyframe %d: %d features, t = (%.4f, %.4f, %.4f)\n", k.frame, k.features,
                  t.x(), t.y(), t.z());
    }
  // The tracker goes on through 100-217 (reference); recognition runs on each of those frames.
  Recognizer recognizer(camera, config);
  recognizer.addObject(object);
  int frames = 0, found = 0, agree = 0;
  double ms = 0;
  std::vector<double> dt, dr;
  for (int i = 100; i < 218; ++i) {
    const cv::Mat img = frame(i);
    const ObjectEstimate tracked = learner.tracker().track(img).at(0);
    const auto t0 = Clock::now();
    const std::vector<Detection> d = recognizer.recognize(img);
    ms += msSince(t0);
    ++frames;
    if (d.empty()) continue;
    ++found;
    const double t =
        (d[0].camera_T_object.translation() - tracked.camera_T_object.translation()).norm();
    const double r = rotationDistance(d[0].camera_T_object, tracked.camera_T_object) / kDeg;
    dt.push_back(t * 1e3);
    dr.push_back(r);
    agree += t < 0.01 && r < 5;
    if (verbose)
      std::printf(
          "    frame %d: %d inliers / %d matches / %d detected (c=%.2f), vs tracker %.1f mm "
          "%.2f deg\n",
          i, d[0].inliers, d[0].matches, d[0].detected, d[0].confidence, t * 1e3, r);
  }
  auto median = [](std::vector<double> v) {
    if (v.empty()) return std::nan("");
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  std::printf(
      "ViSP cube: recognised in %d of %d frames 100-217 (%.1f%%), %.1f ms/frame; vs the tracker: "
      "median\n"
      "  %.1f mm / %.2f deg, %d frames within 1 cm / 5 deg\n",
      found, frames, 100.0 * found / frames, ms / frames, median(dt), median(dr), agree);
}

}  // namespace

int main(int argc, char** argv) {
  int images = 10, objects = 8;
  bool visp = true, table = true, verbose = false, distinct_cylinder_print = true;
  RecognizerConfig config;
  LearnConfig learn_config;
  std::string config_path, learn_config_path;
  double rematch = -1;  // --rematch, applied over --config
  std::vector<double> rings = {25.0, -25.0};
  std::filesystem::path visp_dir = "/usr/share/visp-images-data/ViSP-images";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--images" && i + 1 < argc)
      images = std::atoi(argv[++i]);
    else if (a == "--objects" && i + 1 < argc)
      objects = std::atoi(argv[++i]);
    else if (a == "--no-visp")
      visp = false;
    else if (a == "--no-table")
      table = false;
    else if (a == "--rings" && i + 1 < argc) {
      rings.clear();
      for (char* s = std::strtok(argv[++i], ","); s; s = std::strtok(nullptr, ","))
        rings.push_back(std::atof(s));
    } else if (a == "--cylinder-print" && i + 1 < argc && std::string(argv[i + 1]) == "repeated")
      distinct_cylinder_print = false, ++i;
    else if (a == "--cylinder-print" && i + 1 < argc && std::string(argv[i + 1]) == "distinct")
      distinct_cylinder_print = true, ++i;
    else if (a == "--verbose")
      verbose = true;
    else if (a == "--config" && i + 1 < argc)
      config_path = argv[++i];
    else if (a == "--learn-config" && i + 1 < argc)
      learn_config_path = argv[++i];
    else if (a == "--rematch" && i + 1 < argc)
      rematch = std::atof(argv[++i]);
    else if (a == "--visp-dir" && i + 1 < argc)
      visp_dir = argv[++i];
    else {
      std::fprintf(
          stderr,
          "usage: blort_recognition_bench [--images N] [--objects N] [--no-visp] [--no-table] "
          "[--rings E1,E2,...] "
          "[--cylinder-print distinct|repeated] [--config R.yaml] [--learn-config L.yaml] "
          "[--rematch R] "
          "[--visp-dir D] [--verbose]\n");
      return 2;
    }
  }
  for (double r : rings)
    if (!(std::abs(r) < 90)) {
      std::fprintf(stderr, "blort_recognition_bench: --rings elevations must be in (-90, 90)\n");
      return 2;
    }
  if (rings.empty()) {
    std::fprintf(stderr, "blort_recognition_bench: --rings needs at least one elevation\n");
    return 2;
  }
  if (images < 1 || objects < 1 || objects > 8) {
    std::fprintf(stderr, "blort_recognition_bench: --images >= 1, --objects in 1..8\n");
    return 2;
  }
  cv::setNumThreads(1);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress lines appear while it runs
  try {
    if (!config_path.empty()) config = RecognizerConfig::load(config_path);
    if (!learn_config_path.empty()) learn_config = LearnConfig::load(learn_config_path);
    if (rematch >= 0) config.rematch_ratio = rematch;
    config.validate();
    if (table)
      tableOne(images, objects, distinct_cylinder_print, verbose, config, learn_config, rings);
    if (visp) vispCube(visp_dir, config, learn_config, verbose);
  } catch (const Error& e) {
    std::fprintf(stderr, "blort_recognition_bench: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
