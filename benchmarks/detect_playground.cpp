// blort_detect_bench: the shape detector on generated "playground" scenes (cubes, boxes and
// cylinders, textured and plain, on a textured cluttered ground, seen from a moving camera at
// known height and tilt). Prints true/false positives and false negatives at processing
// budgets in the form of Table 1 of the BLORT paper, the 3D lifting errors of the true
// positives, and writes the detection-rate-over-time curve as a PNG plot and a CSV.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "blort/core/error.h"
#include "blort/core/math_constants.h"
#include "blort/detector/detector.h"
#include "support/playground.h"

namespace {

using namespace blort;

struct Match {
  bool matched = false;
  double pos_err = 0, size_err = 0;
};

/// Which grouping produced a detection: full cuboid, flap (two faces), one-face cuboid,
/// two-rim cylinder, one-rim cylinder, cone, outline (hexagon), folded outline (quad), rim-only
/// cylinder.
constexpr int kVariants = 9;
const char* const kVariantNames[kVariants] = {
    "cuboid (3 faces)",  "cuboid (flap, 2 faces)",  "cuboid (1 face + edge)",
    "cylinder (2 rims)", "cylinder (1 rim)",        "cone",
    "cuboid (outline)",  "cuboid (folded outline)", "cylinder (rim only)"};
/// Diagnosis (BLORT_DEBUG_RECT=x0,y0,x1,y1): the lines with an end, the non-T junctions and the
/// ellipses centred inside the rectangle, and the quads with all corners inside it, on stderr.
void printGroupingInRect(const detector::Grouper& g, const char* rect) {
  double x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  std::sscanf(rect, "%lf,%lf,%lf,%lf", &x0, &y0, &x1, &y1);
  auto in = [&](const Eigen::Vector2d& p) {
    return p.x() >= x0 && p.x() <= x1 && p.y() >= y0 && p.y() <= y1;
  };
  for (size_t li = 0; li < g.primitives().lines.size(); ++li) {
    const auto& L = g.primitives().lines[li];
    if (in(L.a) || in(L.b))
      std::fprintf(stderr, "  line %zu (%.0f,%.0f)-(%.0f,%.0f)\n", li, L.a.x(), L.a.y(), L.b.x(),
                   L.b.y());
  }
  for (const auto& J : g.junctions())
    if (in(J.point) && J.type != detector::JunctionType::T)
      std::fprintf(stderr, "  junction %d %d/%d %d/%d at (%.0f,%.0f) gap %.1f%s\n", int(J.type),
                   J.a, J.ea, J.b, J.eb, J.point.x(), J.point.y(), J.gap, J.split ? " bend" : "");
  for (size_t e = 0; e < g.ellipses().size(); ++e) {
    const auto& E = g.ellipses()[e];
    if (in(E.centre))
      std::fprintf(stderr, "  ellipse %zu c (%.0f,%.0f) axes %.1f %.1f cov %.2f sig %.3f\n", e,
                   E.centre.x(), E.centre.y(), E.major, E.minor, E.coverage, E.significance);
  }
  for (const auto& q : g.quads()) {
    bool all = true;
    for (const auto& p : q.corners) all = all && in(p);
    if (all)
      std::fprintf(stderr, "  quad (%.0f,%.0f) (%.0f,%.0f) (%.0f,%.0f) (%.0f,%.0f) sig %.3f\n",
                   q.corners[0].x(), q.corners[0].y(), q.corners[1].x(), q.corners[1].y(),
                   q.corners[2].x(), q.corners[2].y(), q.corners[3].x(), q.corners[3].y(),
                   q.significance);
  }
}

int variantOf(const detector::DetectedShape& d) {
  const detector::Shape2D& s = d.image_shape;
  switch (d.type) {
    case detector::ShapeType::Cuboid:
      return s.face_count == 3   ? 0
             : s.face_count == 2 ? 1
             : s.face_count == 1 ? 2
                                 : (s.outline_corners < 6 ? 7 : 6);
    case detector::ShapeType::Cylinder:
      return s.ellipses[1] >= 0 ? 3 : s.rim_only ? 8 : 4;
    default:
      return 5;
  }
}

/// Why a detection is false (kTrue: it is a true positive).
enum FalseKind { kOtherKind = 0, kWrongSize = 1, kBackground = 2, kTrue = -1 };
const char* const kFalseKindNames[3] = {"other kind", "wrong size", "background"};

/// Whether a detection is of the object's kind (cuboid, cylinder, cone).
bool sameKind(const test::PlayObject& o, const detector::DetectedShape& d) {
  switch (o.shape) {
    case test::PlayShape::Cuboid:
      return d.type == detector::ShapeType::Cuboid;
    case test::PlayShape::Cylinder:
      return d.type == detector::ShapeType::Cylinder;
    case test::PlayShape::Cone:
      return d.type == detector::ShapeType::Cone;
  }
  return false;
}

/// Greedy one-to-one matching (detections are ranked): same kind, centre within 40% of the
/// object's smaller footprint size. Returns, per detection, why it is false (kTrue if matched).
std::vector<int> matchDetections(const std::vector<detector::DetectedShape>& dets,
                                 const std::vector<test::PlayObject>& gt, int& tp, int& fp, int& fn,
                                 std::vector<Match>* gt_matches,
                                 std::vector<int>* det_to_gt = nullptr) {
  std::vector<bool> used(gt.size(), false);
  if (det_to_gt) det_to_gt->assign(dets.size(), -1);
  std::vector<int> false_kind(dets.size(), kTrue);
  tp = fp = 0;
  for (size_t det_index = 0; det_index < dets.size(); ++det_index) {
    const detector::DetectedShape& d = dets[det_index];
    int best = -1;
    double best_dist = 1e9;
    for (size_t k = 0; k < gt.size(); ++k) {
      if (used[k]) continue;
      if (!sameKind(gt[k], d)) continue;
      const double foot = gt[k].shape == test::PlayShape::Cuboid
                              ? std::min(gt[k].dimensions.x(), gt[k].dimensions.y())
                              : 2 * gt[k].dimensions.x();
      const double dist =
          (d.world_T_object.translation() - gt[k].world_T_object.translation()).head<2>().norm();
      if (dist < 0.4 * foot && dist < best_dist) best = int(k), best_dist = dist;
    }
    if (best < 0) {
      ++fp;
      // Why it is false: on an object of the other kind, on an already matched object of its
      // kind (a duplicate), or on the background (ground texture, distractors).
      int kind = kBackground;
      for (size_t k = 0; k < gt.size(); ++k) {
        const double r = gt[k].shape == test::PlayShape::Cuboid
                             ? 0.5 * gt[k].dimensions.head<2>().norm()
                             : gt[k].dimensions.x();
        const double dist =
            (d.world_T_object.translation() - gt[k].world_T_object.translation()).head<2>().norm();
        if (dist > r + 0.01) continue;
        kind = std::min(kind, sameKind(gt[k], d) ? int(kWrongSize) : int(kOtherKind));
      }
      false_kind[det_index] = kind;
      continue;
    }
    used[size_t(best)] = true;
    ++tp;
    if (det_to_gt) (*det_to_gt)[det_index] = best;
    if (gt_matches) {
      Match& m = (*gt_matches)[size_t(best)];
      m.matched = true;
      m.pos_err =
          (d.world_T_object.translation() - gt[size_t(best)].world_T_object.translation()).norm();
      m.size_err = test::relativeSizeError(d.dimensions, gt[size_t(best)]);
    }
  }
  fn = int(gt.size()) - tp;
  return false_kind;
}

/// Where the pipeline lost a missed object (the miss funnel at 400 ms): no image primitive of
/// its top (rim ellipse / top quad) was grouped, the top was grouped but no hypothesis using it
/// lifted to 3D, every lifted one was masked by a more significant shape, or an unmasked one
/// was dropped later (footprint overlap) or lifted too far from the truth.
constexpr int kTypes = 4;
const char* const kTypeNames[kTypes] = {"cube", "box", "cylinder", "cone"};
constexpr int kMissStages = 4;
const char* const kMissStageNames[kMissStages] = {"top not grouped", "no lifted hypothesis",
                                                  "masked", "unmasked, footprint or misplaced"};

/// For a cylinder whose top rim was not grouped: 0 when edgels cover less than 35% of the
/// projected rim (within 2 px), 1 when edgels do but arcs do not, 2 when arcs do (the
/// ellipse fit or the arc grouping rejected them).
int rimEvidence(const detector::Primitives& prim, const std::vector<cv::Point2f>& rim) {
  cv::Mat dist;
  cv::distanceTransform(255 - prim.edges, dist, cv::DIST_L2, 3);
  cv::Mat arc_mask = cv::Mat::zeros(prim.edges.size(), CV_8U);
  for (const auto& arc : prim.arcs)
    for (const auto& p : arc.points)
      arc_mask.at<uchar>(cv::Point(int(std::lround(p.x())), int(std::lround(p.y())))) = 255;
  cv::Mat arc_dist;
  cv::distanceTransform(255 - arc_mask, arc_dist, cv::DIST_L2, 3);
  int edge_hits = 0, arc_hits = 0, inside = 0;
  for (const auto& p : rim) {
    const cv::Point q(int(std::lround(p.x)), int(std::lround(p.y)));
    if (q.x < 0 || q.y < 0 || q.x >= dist.cols || q.y >= dist.rows) continue;
    ++inside;
    edge_hits += dist.at<float>(q) <= 2;
    arc_hits += arc_dist.at<float>(q) <= 2;
  }
  if (edge_hits < 0.35 * std::max(1, inside)) return 0;
  return arc_hits < 0.35 * std::max(1, inside) ? 1 : 2;
}

int missStage(const detector::DetectionSession& session, const test::PlayObject& o,
              const Camera& camera, const Isometry3d& world_T_camera, int* rim_detail) {
  const Isometry3d camera_T_object = world_T_camera.inverse() * o.world_T_object;
  const detector::Grouper& g = session.grouper();
  const std::vector<detector::Shape2D> ranked = g.rankedShapes();
  std::vector<bool> hyp(ranked.size(), false);
  if (o.shape != test::PlayShape::Cuboid) {
    // A cylinder's top rim, a cone's base rim.
    const double rim_z = (o.shape == test::PlayShape::Cone ? -0.5 : 0.5) * o.dimensions.y();
    std::vector<cv::Point2f> rim;
    for (int k = 0; k < 36; ++k) {
      const double t = 2 * kPi * k / 36;
      const Eigen::Vector2d p =
          camera.project(camera_T_object * Eigen::Vector3d(o.dimensions.x() * std::cos(t),
                                                           o.dimensions.x() * std::sin(t), rim_z));
      rim.emplace_back(float(p.x()), float(p.y()));
    }
    const cv::RotatedRect r = cv::fitEllipse(rim);
    const double major = 0.5 * std::max(r.size.width, r.size.height);
    std::vector<int> tops;
    for (size_t e = 0; e < g.ellipses().size(); ++e) {
      const detector::Ellipse& E = g.ellipses()[e];
      if ((E.centre - Eigen::Vector2d(r.center.x, r.center.y)).norm() < 0.15 * major + 2 &&
          std::fabs(E.major - major) < 0.2 * major)
        tops.push_back(int(e));
    }
    if (tops.empty()) {
      if (rim_detail && o.shape == test::PlayShape::Cylinder)
        *rim_detail = rimEvidence(session.primitives(), rim);
      return 0;
    }
    for (size_t k = 0; k < ranked.size(); ++k)
      for (int e : ranked[k].ellipses)
        hyp[k] = hyp[k] || (ranked[k].type != detector::ShapeType::Cuboid &&
                            std::find(tops.begin(), tops.end(), e) != tops.end());
  } else {
    std::array<Eigen::Vector2d, 4> top;
    for (int k = 0; k < 4; ++k)
      top[size_t(k)] = camera.project(
          camera_T_object * Eigen::Vector3d(((k == 1 || k == 2) ? 0.5 : -0.5) * o.dimensions.x(),
                                            (k >= 2 ? 0.5 : -0.5) * o.dimensions.y(),
                                            0.5 * o.dimensions.z()));
    const double tol = std::max(4.0, 0.1 * (top[0] - top[2]).norm());
    auto isTop = [&](const detector::Quad& q) {
      for (const auto& c : top) {
        double best = 1e9;
        for (const auto& d : q.corners) best = std::min(best, (c - d).norm());
        if (best > tol) return false;
      }
      return true;
    };
    bool grouped = false;
    for (const auto& q : g.quads()) grouped = grouped || isTop(q);
    if (!grouped) return 0;
    for (size_t k = 0; k < ranked.size(); ++k)
      for (int f = 0; f < ranked[k].face_count && ranked[k].type == detector::ShapeType::Cuboid;
           ++f)
        hyp[k] = hyp[k] || isTop(ranked[k].faces[size_t(f)]);
  }
  bool lifted = false, unmasked = false;
  for (size_t k = 0; k < ranked.size(); ++k) {
    lifted = lifted || (hyp[k] && ranked[k].user_index >= 0);
    unmasked = unmasked || (hyp[k] && ranked[k].user_index >= 0 && !ranked[k].masked);
  }
  return unmasked ? 3 : (lifted ? 2 : 1);
}

void usage() {
  std::printf(
      "usage: blort_detect_bench [--scenes N] [--first-scene K] [--frames F] [--objects K]\n"
      "                          [--seed S] [--plot rate.png] [--csv rate.csv]\n"
      "                          [--overlays DIR] [--config det.yaml]\n"
      "                          [--plain per-face|one-colour] [--cones]\n"
      "  Generates N scenes x F camera poses (default 37 x 4 = 148 images, 3 objects each),\n"
      "  scenes K .. K+N-1 (--first-scene, 0 by default, to look at one scene alone),\n"
      "  detects at budgets 50..600 ms and prints TP/FP/FN at 150/200/300/400/600 ms.\n"
      "  --plain: plain objects with a grey per face (default, the README's tables) or in\n"
      "  one colour, their faces differing only by shading (harder).\n"
      "  --cones: one-colour cones among the objects too (other scenes than without).\n");
}

}  // namespace

int main(int argc, char** argv) {
  int scenes = 37, first_scene = 0, frames = 4, objects = 3;
  unsigned seed = 1;
  bool one_colour_plain = false, cones = false;
  std::string plot = "detect_rate.png", csv = "detect_rate.csv", overlays, config_path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "blort_detect_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--scenes")
      scenes = std::atoi(next().c_str());
    else if (a == "--first-scene")
      first_scene = std::atoi(next().c_str());
    else if (a == "--frames")
      frames = std::atoi(next().c_str());
    else if (a == "--objects")
      objects = std::atoi(next().c_str());
    else if (a == "--seed")
      seed = unsigned(std::atoi(next().c_str()));
    else if (a == "--config")
      config_path = next();
    else if (a == "--plot")
      plot = next();
    else if (a == "--csv")
      csv = next();
    else if (a == "--overlays")
      overlays = next();
    else if (a == "--plain") {
      const std::string v = next();
      if (v != "per-face" && v != "one-colour") {
        std::fprintf(stderr, "blort_detect_bench: --plain must be per-face or one-colour\n");
        return 2;
      }
      one_colour_plain = v == "one-colour";
    } else if (a == "--cones")
      cones = true;
    else if (a == "--help" || a == "-h")
      return usage(), 0;
    else {
      std::fprintf(stderr, "blort_detect_bench: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (scenes < 1 || first_scene < 0 || frames < 1 || objects < 1) {
    std::fprintf(stderr, "blort_detect_bench: counts must be positive\n");
    return 2;
  }
  try {
    if (!overlays.empty()) std::filesystem::create_directories(overlays);
    const detector::DetectorConfig config = config_path.empty()
                                                ? detector::DetectorConfig{}
                                                : detector::DetectorConfig::load(config_path);
    auto context = gl::Context::create();
    std::vector<double> checkpoints;
    for (double t = 50; t <= 600.5; t += 50) checkpoints.push_back(t);
    const size_t C = checkpoints.size();
    std::vector<long long> TP(C, 0), FP(C, 0), FN(C, 0);
    long long total_gt = 0, images = 0, cubes = 0, boxes = 0, cylinders = 0, cone_objects = 0;
    std::vector<double> pos_err, size_err;
    double worst_overrun_ms = 0;
    long long late_checkpoints = 0, all_checkpoints = 0;
    // Per-type breakdown at 400 ms: [cube, box, cylinder] x [plain, textured] views and TPs.
    long long type_views[kTypes][2] = {}, type_tp[kTypes][2] = {};
    std::array<long long, 3> fp_kinds{};  // at 400 ms: wrong kind, duplicate, background
    // At 400 ms, per grouping (variantOf): true positives, false positives, and true positives
    // within 1 cm and 10% size.
    std::array<std::array<long long, 3>, kVariants> by_variant{};
    // At 400 ms, per object type (cube, box, cylinder): missed views by miss-funnel stage.
    long long miss_stage[kTypes][kMissStages] = {};
    long long rim_detail[2][3] = {};  // [plain, textured] x rimEvidence
    auto typeOf = [](const test::PlayObject& o) {
      if (o.shape == test::PlayShape::Cylinder) return 2;
      if (o.shape == test::PlayShape::Cone) return 3;
      return o.dimensions.x() == o.dimensions.y() && o.dimensions.y() == o.dimensions.z() ? 0 : 1;
    };
    for (int sc = first_scene; sc < first_scene + scenes; ++sc) {
      test::PlaygroundSpec spec;
      spec.seed = seed * 1000 + unsigned(sc);
      spec.one_colour_plain = one_colour_plain;
      spec.cones = cones;
      spec.frames = frames;
      spec.objects = objects;
      const test::PlaygroundScene scene = test::makePlayground(spec);
      const detector::Detector det(scene.camera, config);
      if (std::getenv("BLORT_DETECT_VERBOSE"))
        for (const auto& o : scene.objects)
          std::fprintf(stderr, "scene %d object %s%s %.3f x %.3f x %.3f m at %.3f %.3f\n", sc,
                       o.shape == test::PlayShape::Cylinder ? "cylinder"
                       : o.shape == test::PlayShape::Cone   ? "cone"
                                                            : "cuboid",
                       o.textured ? " textured" : "", o.dimensions.x(), o.dimensions.y(),
                       o.dimensions.z(), o.world_T_object.translation().x(),
                       o.world_T_object.translation().y());
      for (const auto& o : scene.objects) {
        if (o.shape == test::PlayShape::Cylinder)
          ++cylinders;
        else if (o.shape == test::PlayShape::Cone)
          ++cone_objects;
        else if (o.dimensions.x() == o.dimensions.y() && o.dimensions.y() == o.dimensions.z())
          ++cubes;
        else
          ++boxes;
      }
      for (int f = 0; f < frames; ++f) {
        const cv::Mat image = test::renderPlayground(*context, scene, f, spec.seed);
        detector::DetectionSession session = det.start(image, scene.world_T_camera[size_t(f)]);
        for (size_t c = 0; c < C; ++c) {
          session.runUntil(checkpoints[c]);
          // Anytime: how far past the asked-for moment the search returned (a step that does
          // not yield in time shows here, not in the detection counts).
          const double overrun = session.elapsedMs() - checkpoints[c];
          if (overrun > worst_overrun_ms) worst_overrun_ms = overrun;
          late_checkpoints += overrun > 20;
          if (overrun > 20 && std::getenv("BLORT_DETECT_VERBOSE"))
            std::fprintf(stderr, "scene %d frame %d: checkpoint %.0f ms returned %.0f ms late\n",
                         sc, f, checkpoints[c], overrun);
          ++all_checkpoints;
          const detector::DetectionResult r = session.result();
          if (const char* rect = std::getenv("BLORT_DEBUG_RECT"); rect && c + 1 == C)
            printGroupingInRect(session.grouper(), rect);
          int tp, fp, fn;
          std::vector<Match> m(scene.objects.size());
          std::vector<int> det_to_gt;
          const std::vector<int> false_kind =
              matchDetections(r.shapes, scene.objects, tp, fp, fn, &m, &det_to_gt);
          for (size_t k = 0; checkpoints[c] == 400 && k < r.shapes.size(); ++k) {
            const detector::DetectedShape& d = r.shapes[k];
            ++by_variant[size_t(variantOf(d))][false_kind[k] == kTrue ? 0 : 1];
            if (false_kind[k] == kTrue) {
              const Match& mm = m[size_t(det_to_gt[k])];
              const bool accurate = mm.pos_err <= 0.01 && mm.size_err <= 0.1;
              by_variant[size_t(variantOf(d))][2] += accurate;
              const test::PlayObject& g = scene.objects[size_t(det_to_gt[k])];
              if (std::getenv("BLORT_DETECT_TP"))
                std::fprintf(stderr,
                             "scene %d frame %d: TP #%zu %s %.3f x %.3f x %.3f m (true %.3f x "
                             "%.3f x %.3f%s), score %.3f, %.2f px, error %.1f mm %.1f%%%s\n",
                             sc, f, k, kVariantNames[variantOf(d)], d.dimensions.x(),
                             d.dimensions.y(), d.dimensions.z(), g.dimensions.x(), g.dimensions.y(),
                             g.dimensions.z(), g.textured ? " textured" : "", d.score,
                             d.reprojection_px, 1000 * mm.pos_err, 100 * mm.size_err,
                             accurate ? "" : " INACCURATE");
            }
            if (false_kind[k] == kTrue) continue;
            ++fp_kinds[size_t(false_kind[k])];
            if (std::getenv("BLORT_DETECT_VERBOSE"))
              std::fprintf(stderr,
                           "scene %d frame %d: FP #%zu (%s) %s %.3f x %.3f x %.3f m, score %.3f, "
                           "%.2f px\n",
                           sc, f, k, kFalseKindNames[false_kind[k]], kVariantNames[variantOf(d)],
                           d.dimensions.x(), d.dimensions.y(), d.dimensions.z(), d.score,
                           d.reprojection_px);
          }
          TP[c] += tp, FP[c] += fp, FN[c] += fn;
          if (std::getenv("BLORT_DETECT_VERBOSE") && c + 1 == C)
            std::fprintf(stderr,
                         "scene %d frame %d: %.0f ms, %lld steps, %zu lines, %zu arcs, %zu "
                         "junctions, %zu quads, %zu ellipses, %zu hypotheses, %zu shapes, tp %d\n",
                         sc, f, r.elapsed_ms, r.search_steps, r.lines, r.arcs, r.junctions, r.quads,
                         r.ellipses, r.hypotheses, r.shapes.size(), tp);
          if (checkpoints[c] == 400) {
            for (const auto& mm : m)
              if (mm.matched) pos_err.push_back(mm.pos_err), size_err.push_back(mm.size_err);
            for (size_t k = 0; k < m.size(); ++k) {
              const int t = typeOf(scene.objects[k]), tex = scene.objects[k].textured ? 1 : 0;
              ++type_views[t][tex];
              type_tp[t][tex] += m[k].matched;
              int detail = -1;
              if (!m[k].matched) {
                const int stage = missStage(session, scene.objects[k], scene.camera,
                                            scene.world_T_camera[size_t(f)], &detail);
                ++miss_stage[t][stage];
                if (std::getenv("BLORT_DETECT_VERBOSE"))
                  std::fprintf(stderr, "scene %d frame %d: missed object %zu (%s): %s\n", sc, f, k,
                               kTypeNames[t], kMissStageNames[stage]);
              }
              if (detail >= 0) ++rim_detail[tex][detail];
            }
            if (!overlays.empty()) {
              cv::Mat overlay =
                  detector::drawDetections(image, scene.camera, r, &session.primitives());
              // The truth's silhouettes in white, to see which way a lift is off.
              const Isometry3d camera_T_world = scene.world_T_camera[size_t(f)].inverse();
              for (const auto& o : scene.objects) {
                if (o.shape == test::PlayShape::Cuboid) {
                  // All twelve edges, the hidden ones too: where the top's front edge is.
                  const std::vector<Eigen::Vector3d> corners = test::outlinePoints(o);
                  auto corner = [&](int k) {
                    const Eigen::Vector2d u =
                        scene.camera.project(camera_T_world * corners[size_t(k)]);
                    return cv::Point2d(u.x(), u.y());
                  };
                  for (int a = 0; a < 8; ++a)
                    for (int bit = 1; bit < 8; bit <<= 1)
                      if (!(a & bit))
                        cv::line(overlay, corner(a), corner(a | bit), cv::Scalar(255, 255, 255), 1,
                                 cv::LINE_AA);
                  continue;
                }
                std::vector<cv::Point> hull;
                for (const cv::Point2f& q : detector::imageSilhouette(
                         o.mesh, camera_T_world * o.world_T_object, scene.camera))
                  hull.emplace_back(cvRound(q.x), cvRound(q.y));
                if (!hull.empty())
                  cv::polylines(overlay, hull, true, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
              }
              cv::imwrite(overlays + cv::format("/scene%03d_%d.png", sc, f), overlay);
            }
            if (!overlays.empty() && std::getenv("BLORT_DETECT_RAW"))
              cv::imwrite(overlays + cv::format("/scene%03d_%d_raw.png", sc, f), image);
            if (!overlays.empty() && std::getenv("BLORT_DETECT_EDGES"))
              cv::imwrite(overlays + cv::format("/scene%03d_%d_edges.png", sc, f),
                          session.primitives().edges);
          }
        }
        total_gt += long(scene.objects.size());
        ++images;
      }
      std::fprintf(stderr, "\rscene %d/%d", sc + 1 - first_scene, scenes);
    }
    std::fprintf(stderr, "\n");
    std::printf(
        "playground: %lld images, %lld object views (distinct objects: %lld cubes, %lld boxes, "
        "%lld cylinders%s)\n",
        images, total_gt, cubes, boxes, cylinders,
        cones ? cv::format(", %lld cones", cone_objects).c_str() : "");
    std::printf("%-10s %6s %6s %6s %8s %9s\n", "budget ms", "TP", "FP", "FN", "TP rate",
                "precision");
    for (size_t c = 0; c < C; ++c) {
      const double t = checkpoints[c];
      if (t != 150 && t != 200 && t != 300 && t != 400 && t != 600) continue;
      std::printf("%-10.0f %6lld %6lld %6lld %7.1f%% %8.1f%%\n", t, TP[c], FP[c], FN[c],
                  100.0 * TP[c] / total_gt, 100.0 * TP[c] / std::max(1LL, TP[c] + FP[c]));
    }
    std::printf(
        "budget kept: %lld of %lld checkpoints (50..600 ms) returned more than 20 ms late, the "
        "latest by %.0f ms\n",
        late_checkpoints, all_checkpoints, worst_overrun_ms);
    std::printf("detected at 400 ms by type (TP / views):\n");
    const char* const* type_names = kTypeNames;
    for (int t = 0; t < kTypes; ++t)
      for (int tex = 0; tex < 2; ++tex)
        if (t < 3 || type_views[t][tex] > 0)  // cones only where the scenes have them
          std::printf("  %-8s %-8s %4lld / %4lld  %5.1f%%\n", type_names[t],
                      tex ? "textured" : "plain", type_tp[t][tex], type_views[t][tex],
                      100.0 * type_tp[t][tex] / std::max(1LL, type_views[t][tex]));
    std::printf("misses at 400 ms by where they were lost (cube / box / cylinder%s):\n",
                cones ? " / cone" : "");
    for (int st = 0; st < kMissStages; ++st) {
      std::printf("  %-34s %4lld / %4lld / %4lld", kMissStageNames[st], miss_stage[0][st],
                  miss_stage[1][st], miss_stage[2][st]);
      if (cones) std::printf(" / %4lld", miss_stage[3][st]);
      std::printf("\n");
    }
    std::printf(
        "  cylinders whose top rim was not grouped (plain / textured): edgels on < 35%% of the "
        "rim %lld / %lld, edgels but no arcs %lld / %lld, arcs but no ellipse %lld / %lld\n",
        rim_detail[0][0], rim_detail[1][0], rim_detail[0][1], rim_detail[1][1], rim_detail[0][2],
        rim_detail[1][2]);
    std::printf(
        "false positives at 400 ms: %lld on an object of the other kind, %lld duplicates "
        "or wrong-size copies of an object, %lld on the background\n",
        fp_kinds[0], fp_kinds[1], fp_kinds[2]);
    std::printf("detections at 400 ms by grouping (TP / FP, TPs within 1 cm and 10%% size):\n");
    for (int v = 0; v < kVariants; ++v)
      std::printf("  %-24s %4lld / %4lld  %4lld\n", kVariantNames[v], by_variant[size_t(v)][0],
                  by_variant[size_t(v)][1], by_variant[size_t(v)][2]);
    auto stats = [](std::vector<double> v, const char* name, double scale, const char* unit) {
      if (v.empty()) return;
      std::sort(v.begin(), v.end());
      std::printf("%s of true positives at 400 ms: median %.2f %s, 90%% %.2f %s, max %.2f %s\n",
                  name, scale * v[v.size() / 2], unit, scale * v[v.size() * 9 / 10], unit,
                  scale * v.back(), unit);
    };
    stats(pos_err, "3D position error", 1000, "mm");
    stats(size_err, "relative size error", 100, "%");
    long long within = 0;
    for (size_t k = 0; k < pos_err.size(); ++k) within += pos_err[k] < 0.01 && size_err[k] < 0.10;
    if (!pos_err.empty())
      std::printf("within 1 cm and 10%% size: %lld of %zu true positives\n", within,
                  pos_err.size());

    std::ofstream out(csv);
    out << "budget_ms,tp,fp,fn,tp_rate\n";
    for (size_t c = 0; c < C; ++c)
      out << checkpoints[c] << ',' << TP[c] << ',' << FP[c] << ',' << FN[c] << ','
          << double(TP[c]) / total_gt << '\n';
    // Plot: detection rate (TP / objects) and false positives per image over the budget.
    const int W = 640, H = 400, L = 60, R = 20, T = 30, B = 50;
    cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
    auto px = [&](double t, double v) {
      return cv::Point(cvRound(L + (W - L - R) * t / 600.0), cvRound(H - B - (H - T - B) * v));
    };
    cv::line(img, px(0, 0), px(600, 0), cv::Scalar(0, 0, 0), 1);
    cv::line(img, px(0, 0), px(0, 1), cv::Scalar(0, 0, 0), 1);
    for (int k = 0; k <= 10; ++k) {
      cv::line(img, px(0, k / 10.0), px(600, k / 10.0), cv::Scalar(225, 225, 225), 1);
      cv::putText(img, cv::format("%d%%", k * 10), px(0, k / 10.0) + cv::Point(-45, 4),
                  cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
    for (int t = 0; t <= 600; t += 100)
      cv::putText(img, std::to_string(t), px(t, 0) + cv::Point(-10, 18), cv::FONT_HERSHEY_SIMPLEX,
                  0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    for (size_t c = 0; c + 1 < C; ++c) {
      cv::line(img, px(checkpoints[c], double(TP[c]) / total_gt),
               px(checkpoints[c + 1], double(TP[c + 1]) / total_gt), cv::Scalar(0, 150, 0), 2,
               cv::LINE_AA);
      cv::line(img, px(checkpoints[c], double(FP[c]) / total_gt),
               px(checkpoints[c + 1], double(FP[c + 1]) / total_gt), cv::Scalar(0, 0, 220), 2,
               cv::LINE_AA);
    }
    cv::putText(img, "processing budget (ms)", {W / 2 - 80, H - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img,
                cv::format("true positives / objects (green), false positives / objects (red); "
                           "%lld images, %lld objects",
                           images, total_gt),
                {10, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::imwrite(plot, img);
    std::printf("wrote %s and %s\n", plot.c_str(), csv.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "blort_detect_bench: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
