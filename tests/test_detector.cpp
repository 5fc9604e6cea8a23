// Shape detector: primitives, lifting math (exact on synthetic projections), detection of
// rendered cuboids and cylinders on the ground plane, the real ViSP cube, tracking started from a
// detection (DetectAndTrack), bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "blort/core/error.h"
#include "blort/core/math_constants.h"
#include "blort/core/pose_io.h"
#include "blort/detector/detect_and_track.h"
#include "blort/detector/detector.h"
#include "blort/detector/grouping.h"
#include "blort/detector/lifting.h"
#include "blort/detector/primitives.h"
#include "blort/synth/sequence.h"
#include "support/playground.h"
#include "support/test_util.h"

namespace {

using namespace blort;
using namespace blort::detector;

Camera testCamera() {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = 600;
  K(0, 2) = 319.5;
  K(1, 2) = 239.5;
  return Camera(640, 480, K);
}

Isometry3d lookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d f = (target - position).normalized();
  const Eigen::Vector3d x = f.cross(Eigen::Vector3d::UnitZ()).normalized();
  Isometry3d T = Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = f.cross(x);
  T.linear().col(2) = f;
  T.translation() = position;
  return T;
}

Eigen::Vector2d projectWorld(const Camera& cam, const Isometry3d& world_T_camera,
                             const Eigen::Vector3d& p) {
  return cam.project(world_T_camera.inverse() * p);
}

test::PlayObject makeObject(test::PlayShape shape, const Eigen::Vector3d& dims, double x, double y,
                            double yaw, bool textured) {
  test::PlayObject o;
  o.shape = shape;
  o.dimensions = dims;
  o.textured = textured;
  const double zc = shape == test::PlayShape::Cuboid ? dims.z() / 2 : dims.y() / 2;
  o.world_T_object.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  o.world_T_object.translation() = Eigen::Vector3d(x, y, zc);
  o.mesh = shape == test::PlayShape::Cuboid ? makeBox(dims.cast<float>())
           : shape == test::PlayShape::Cone ? makeCone(float(dims.x()), float(dims.y()), 48)
                                            : makeCylinder(float(dims.x()), float(dims.y()), 48);
  return o;
}

/// A 9 x 6 x 5 cm box on the ground, turned 0.3 rad, seen from (-0.45, -0.35, 0.5) m: the
/// camera sees its top and its -x and -y sides.
struct SyntheticBox {
  Camera cam = testCamera();
  Isometry3d world_T_camera = lookAt({-0.45, -0.35, 0.5}, {0.0, 0.0, 0});
  Eigen::Vector3d extents{0.09, 0.06, 0.05};
  Isometry3d world_T_object = Isometry3d::Identity();
  SyntheticBox() {
    world_T_object.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    world_T_object.translation() = Eigen::Vector3d(0.02, -0.01, extents.z() / 2);
  }
  /// The camera centre in the box's frame (origin at its centre).
  Eigen::Vector3d eyeInObject() const {
    return (world_T_object.inverse() * world_T_camera).translation();
  }
  /// Its vertical faces the camera sees (faceSeen): (axis, sign) in the box's frame.
  std::vector<std::pair<int, double>> seenSides() const {
    std::vector<std::pair<int, double>> sides;
    for (int axis = 0; axis < 2; ++axis)
      for (const double sign : {-1.0, 1.0})
        if (faceSeen(extents / 2, eyeInObject(), axis, sign)) sides.push_back({axis, sign});
    return sides;
  }
  /// The box as a lifted shape that is exactly right.
  LiftedShape exactLift() const {
    LiftedShape l;
    l.type = ShapeType::Cuboid;
    l.dimensions = extents;
    l.world_T_object = world_T_object;
    l.camera_T_object = world_T_camera.inverse() * world_T_object;
    return l;
  }
};

/// Turns object 0 so that the camera of frame 0 sees two sides well (a generic view).
void faceCamera(test::PlaygroundScene& scene, double offset_rad) {
  const Eigen::Vector3d view = scene.world_T_camera[0].linear().col(2);
  const double azimuth = std::atan2(view.y(), view.x());
  scene.objects[0].world_T_object.linear() =
      Eigen::AngleAxisd(azimuth + offset_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

/// The first detected cylinder within 1.5 cm of `gt` (world centre) and within 10% of the
/// radius and height in `dims`, or nullptr.
const DetectedShape* matchingCylinder(const DetectionResult& r, const Eigen::Vector3d& gt,
                                      const Eigen::Vector3d& dims) {
  for (const DetectedShape& d : r.shapes)
    if (d.type == ShapeType::Cylinder && (d.world_T_object.translation() - gt).norm() <= 0.015 &&
        std::fabs(d.dimensions.x() - dims.x()) <= 0.1 * dims.x() &&
        std::fabs(d.dimensions.y() - dims.y()) <= 0.1 * dims.y())
      return &d;
  return nullptr;
}

/// A playground scene of one image and what the detector found in it.
struct GroundDetection {
  test::PlaygroundScene scene;
  DetectionResult result;
};

/// Detections on one rendered playground image (ground `seed`) with `objects` only.
GroundDetection detectOnGround(gl::Context& context, const std::vector<test::PlayObject>& objects,
                               unsigned seed, const DetectorConfig& config) {
  test::PlaygroundSpec spec;
  spec.frames = 1;
  spec.seed = seed;
  test::PlaygroundScene scene = test::makePlaygroundWith(spec, objects);
  const cv::Mat image = test::renderPlayground(context, scene, 0);
  DetectionResult result = Detector(scene.camera, config).detect(image, scene.world_T_camera[0]);
  return {std::move(scene), std::move(result)};
}

/// A detector whose budget is `steps` search steps, the same on any machine (the wall-clock
/// budget only a safety cap).
DetectorConfig stepBudgetConfig(int steps) {
  DetectorConfig c;
  c.max_search_steps = steps;
  c.budget_ms = 60000;
  return c;
}

/// Shapes detected in a bench view's image (or `image`, another version of it).
DetectionResult detectIn(const test::BenchView& view, const DetectorConfig& config,
                         const cv::Mat& image = cv::Mat()) {
  return Detector(view.scene.camera, config)
      .detect(image.empty() ? view.image : image, view.worldTCamera());
}

/// Counts the shapes of `r` that lie within 1 cm and 10% size of an object of their kind in
/// `scene` (accurate) and the others.
void countAccurate(const DetectionResult& r, const test::PlaygroundScene& scene, int& accurate,
                   int& others) {
  accurate = others = 0;
  for (const DetectedShape& d : r.shapes) {
    bool matches = false;
    for (const test::PlayObject& o : scene.objects)
      matches |= (o.shape == test::PlayShape::Cuboid) == (d.type == ShapeType::Cuboid) &&
                 (d.world_T_object.translation() - o.world_T_object.translation()).norm() < 0.01 &&
                 test::relativeSizeError(d.dimensions, o) < 0.1;
    (matches ? accurate : others) += 1;
  }
}

/// Expects that a filter (switched by set(config, on)) drops at least one reported shape of a
/// bench view that matches no object within 1 cm and 10%, and keeps every one that does.
template <typename Set>
void expectDropsOnlyWrongShapes(const test::BenchView& view, Set&& set) {
  int accurate[2] = {0, 0}, others[2] = {0, 0};
  for (const int on : {0, 1}) {
    DetectorConfig config = stepBudgetConfig(150000);
    set(config, on == 1);
    countAccurate(detectIn(view, config), view.scene, accurate[on], others[on]);
  }
  EXPECT_LT(others[1], others[0]) << view.name();  // the case the filter is for
  EXPECT_EQ(accurate[1], accurate[0]) << view.name();
}

/// Calls check(view) for each blort_detect_bench view {scene, frame}.
template <typename Check>
void forEachBenchView(std::initializer_list<std::pair<int, int>> views, Check&& check) {
  auto context = gl::Context::create();
  for (const auto& [scene, frame] : views) check(test::benchView(*context, scene, frame));
}

/// Detector that stops at the first shape (deterministic); the budget is only a safety cap.
DetectorConfig firstShapeConfig() {
  DetectorConfig c;
  c.target_shapes = 1;
  c.budget_ms = 60000;
  return c;
}

/// Detector that stops at the first `n` shapes (deterministic); the budget is only a safety cap.
DetectorConfig firstShapesConfig(int n) {
  DetectorConfig c = firstShapeConfig();
  c.target_shapes = n;
  return c;
}

/// An image segment (pixels).
using Segment = std::pair<Eigen::Vector2d, Eigen::Vector2d>;

/// Distance of `u` from the segment `s` (pixels).
double segmentDistance(const Segment& s, const Eigen::Vector2d& u) {
  const Eigen::Vector2d ab = s.second - s.first;
  const double t = std::clamp((u - s.first).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (s.first + t * ab - u).norm();
}

/// An image whose only edges are `edges`: an outline point pairs with the nearest point of the
/// first of them that runs within 15 degrees of its direction within max_px.
EdgelLookup segmentLookup(const std::vector<Segment>& edges) {
  return [edges](const Eigen::Vector2d& u, const Eigen::Vector2d& dir, double max_px,
                 Eigen::Vector2d& edgel) {
    for (const Segment& s : edges) {
      const Eigen::Vector2d ab = s.second - s.first;
      if (!(std::fabs(ab.normalized().dot(dir)) > std::cos(15 * kPi / 180)) ||
          segmentDistance(s, u) > max_px)
        continue;
      edgel = s.first + std::clamp((u - s.first).dot(ab) / ab.squaredNorm(), 0.0, 1.0) * ab;
      return true;
    }
    return false;
  };
}

/// The image segments of the edges of `box` that a camera sees (visibleBoxEdges).
std::vector<Segment> visibleEdgeSegments(const LiftedShape& box, const Camera& cam) {
  const Eigen::Vector3d half = box.dimensions / 2;
  std::vector<Segment> edges;
  for (const BoxEdge& e : visibleBoxEdges(half, box.camera_T_object.inverse().translation()))
    edges.emplace_back(cam.project(box.camera_T_object * e.from.cwiseProduct(half)),
                       cam.project(box.camera_T_object * e.to.cwiseProduct(half)));
  return edges;
}

/// Per object of the view's scene, the nearest cuboid `config` reports for a cuboid: position
/// error (m; infinity when none) and relative size error.
std::vector<std::pair<double, double>> nearestCuboids(const test::BenchView& view,
                                                      const DetectorConfig& config) {
  const DetectionResult r = detectIn(view, config);
  std::vector<std::pair<double, double>> out;
  for (const test::PlayObject& o : view.scene.objects) {
    std::pair<double, double> m{INFINITY, 0};
    for (const DetectedShape& d : r.shapes) {
      const double e = (d.world_T_object.translation() - o.world_T_object.translation()).norm();
      if (d.type == ShapeType::Cuboid && o.shape == test::PlayShape::Cuboid && e < m.first)
        m = {e, test::relativeSizeError(d.dimensions, o)};
    }
    out.push_back(m);
  }
  return out;
}

/// Checks a mend of lifted cuboids on a playground view, switched off and on by the
/// DetectorConfig field `mend` at `steps` search steps: every cuboid lifted within 1 cm and
/// 10% of its object stays so, every one lifted within 3 cm but more than `broken_size` off in
/// size is mended to within 1 cm and 10%, and there is at least one such broken lift. The field
/// `held_off`, if given, is 0 in both runs (another mend, so that this one is seen alone).
void expectLiftsMended(const test::BenchView& view, int DetectorConfig::*mend, int steps,
                       double broken_size, int DetectorConfig::*held_off = nullptr) {
  auto matches = [&](bool on) {
    DetectorConfig config = stepBudgetConfig(steps);
    config.*mend = on;
    if (held_off) config.*held_off = 0;
    return nearestCuboids(view, config);
  };
  const auto lifted = matches(false), mended = matches(true);
  const std::string what = view.name();
  int broken_lifts = 0;
  for (size_t k = 0; k < lifted.size(); ++k) {
    const bool accurate = lifted[k].first < 0.01 && lifted[k].second < 0.1;
    const bool broken = lifted[k].first < 0.03 && lifted[k].second > broken_size;
    broken_lifts += broken;
    if (!accurate && !broken) continue;
    EXPECT_LT(mended[k].first, 0.01) << what << " object " << k;
    EXPECT_LT(mended[k].second, 0.1) << what << " object " << k;
  }
  EXPECT_GE(broken_lifts, 1) << what;  // the lift the mend is for
}

}  // namespace

TEST(Detector, GroundIntersectionIsExact) {
  const Camera cam = testCamera();
  const Isometry3d w_T_c = lookAt({-0.5, -0.3, 0.6}, {0.05, 0.02, 0});
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.1, 0.05, 0), Eigen::Vector3d(-0.07, 0.2, 0.03)}) {
    Eigen::Vector3d q;
    ASSERT_TRUE(intersectGround(cam, w_T_c, projectWorld(cam, w_T_c, p), p.z(), q));
    EXPECT_LT((q - p).norm(), 1e-9);
  }
  // A ray above the horizon never meets the ground.
  Eigen::Vector3d q;
  const Eigen::Vector2d up = projectWorld(cam, w_T_c, {5, 3, 2});
  EXPECT_FALSE(intersectGround(cam, w_T_c, up, 0, q));
}

TEST(Detector, CuboidLiftingIsExactOnSyntheticProjection) {
  const SyntheticBox box;
  const Camera& cam = box.cam;
  const Isometry3d& w_T_c = box.world_T_camera;
  const Eigen::Vector3d& ext = box.extents;
  const Isometry3d& w_T_o = box.world_T_object;
  auto corner = [&](double sx, double sy, double sz) {
    return projectWorld(
        cam, w_T_c, w_T_o * Eigen::Vector3d(sx * ext.x() / 2, sy * ext.y() / 2, sz * ext.z() / 2));
  };
  // The camera is at -x, -y: it sees the top, the -x and the -y faces; the shared vertex is
  // the top corner (-,-,+). Faces in contour order starting at the shared vertex.
  Shape2D s;
  s.type = ShapeType::Cuboid;
  s.faces[0].corners = {corner(-1, -1, 1), corner(1, -1, 1), corner(1, 1, 1), corner(-1, 1, 1)};
  s.faces[1].corners = {corner(-1, -1, 1), corner(-1, 1, 1), corner(-1, 1, -1), corner(-1, -1, -1)};
  s.faces[2].corners = {corner(-1, -1, 1), corner(-1, -1, -1), corner(1, -1, -1), corner(1, -1, 1)};
  LiftedShape l;
  ASSERT_TRUE(liftCuboid(s, cam, w_T_c, l));
  EXPECT_LT(l.reprojection_rms_px, 1e-4);
  EXPECT_LT((l.world_T_object.translation() - w_T_o.translation()).norm(), 1e-6);
  double a[2] = {l.dimensions.x(), l.dimensions.y()};
  std::sort(a, a + 2);
  EXPECT_NEAR(a[0], 0.06, 1e-6);
  EXPECT_NEAR(a[1], 0.09, 1e-6);
  EXPECT_NEAR(l.dimensions.z(), 0.05, 1e-6);
  // camera_T_object maps the object centre to where the true centre is in the camera frame.
  EXPECT_LT((l.camera_T_object.translation() - (w_T_c.inverse() * w_T_o).translation()).norm(),
            1e-6);
}

TEST(Detector, CuboidPolishConvergesOnTheEdgesOfTheTrueBox) {
  // A lift 7-10% off in every extent, 4 mm and 2 deg off in place, polished on the exact
  // image edges of the true box (the lookup returns the nearest point of a projected visible
  // edge running the same way): the polish must land on the true box.
  const SyntheticBox box;
  const Camera& cam = box.cam;
  const Isometry3d& w_T_c = box.world_T_camera;
  // The true box's visible edges in the image (at least one adjacent face towards the camera).
  const Eigen::Vector3d eye = box.eyeInObject();
  const Eigen::Vector3d half = box.extents / 2;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> edges;
  for (const BoxEdge& e : visibleBoxEdges(half, eye))
    edges.emplace_back(projectWorld(cam, w_T_c, box.world_T_object * e.from.cwiseProduct(half)),
                       projectWorld(cam, w_T_c, box.world_T_object * e.to.cwiseProduct(half)));
  ASSERT_EQ(edges.size(), 9u);  // top, and two sides: 3 + 3 + 3 edges
  const EdgelLookup lookup = [&](const Eigen::Vector2d& u, const Eigen::Vector2d& dir,
                                 double max_px, Eigen::Vector2d& edgel) {
    double best = max_px;
    bool found = false;
    for (const auto& [a, b] : edges) {
      const Eigen::Vector2d ab = b - a;
      if (std::fabs(ab.normalized().dot(dir)) < std::cos(15 * kPi / 180)) continue;
      const double t = std::clamp((u - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      const double d = (a + t * ab - u).norm();
      if (d <= best) best = d, edgel = a + t * ab, found = true;
    }
    return found;
  };
  LiftedShape l;
  l.type = ShapeType::Cuboid;
  l.dimensions =
      Eigen::Vector3d(box.extents.x() * 1.08, box.extents.y() * 0.93, box.extents.z() * 1.1);
  l.world_T_object.linear() =
      Eigen::AngleAxisd(0.3 + 2 * kPi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  l.world_T_object.translation() =
      Eigen::Vector3d(0.02 + 0.003, -0.01 - 0.0026, l.dimensions.z() / 2);
  l.camera_T_object = w_T_c.inverse() * l.world_T_object;
  l.reprojection_rms_px = 0.5;
  LiftedShape polished = l;
  EXPECT_GT(polishCuboidOnEdges(polished, cam, w_T_c, lookup), 50);
  EXPECT_LT((polished.world_T_object.translation() - box.world_T_object.translation()).norm(),
            0.001);
  EXPECT_LT((polished.dimensions - box.extents).cwiseQuotient(box.extents).cwiseAbs().maxCoeff(),
            0.02);
  EXPECT_LT(
      (polished.camera_T_object.matrix() - (w_T_c.inverse() * polished.world_T_object).matrix())
          .norm(),
      1e-9);
  EXPECT_EQ(polished.reprojection_rms_px, 0.5);  // the lift's own fit is still reported
  // Without image edges there is nothing to polish on: the lift stays as it was.
  LiftedShape unpaired = l;
  const EdgelLookup none = [](const Eigen::Vector2d&, const Eigen::Vector2d&, double,
                              Eigen::Vector2d&) { return false; };
  EXPECT_EQ(polishCuboidOnEdges(unpaired, cam, w_T_c, none), 0);
  EXPECT_EQ(unpaired.dimensions, l.dimensions);
  EXPECT_TRUE(unpaired.world_T_object.isApprox(l.world_T_object, 0));
}

TEST(Detector, OutlineCuboidLiftingIsExactOnSyntheticProjection) {
  // A box whose inner edges show no contrast is only its silhouette: a hexagon with three
  // bottom corners (two sides and the top seen) or two (one side and the top). The lifting
  // must find the labelling itself, from any start corner and either contour direction.
  const Camera cam = testCamera();
  const Eigen::Vector3d ext(0.09, 0.06, 0.05);
  Isometry3d w_T_o = Isometry3d::Identity();
  w_T_o.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  w_T_o.translation() = Eigen::Vector3d(0.02, -0.01, ext.z() / 2);
  struct View {
    Eigen::Vector3d eye;
    std::array<Eigen::Vector3d, 6> outline;  // corner signs in contour order
  };
  const Eigen::Vector3d front_of_minus_y =
      w_T_o * Eigen::Vector3d(0, -0.45, 0.3) - Eigen::Vector3d(0, 0, ext.z() / 2);
  const View views[2] = {
      // From -x, -y: the top and the -x and -y sides; the inner top corner (-,-,+) is hidden.
      {{-0.45, -0.35, 0.5},
       {{{-1, 1, -1}, {-1, -1, -1}, {1, -1, -1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}}}},
      // Straight in front of the -y side: the top and that side only.
      {front_of_minus_y,
       {{{-1, -1, -1}, {1, -1, -1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}, {-1, -1, 1}}}}};
  for (int v = 0; v < 2; ++v) {
    const Isometry3d w_T_c = lookAt(views[v].eye, w_T_o.translation());
    for (int start : {0, 2, 5})
      for (int step : {1, 5}) {
        Shape2D s;
        s.type = ShapeType::Cuboid;
        s.face_count = 0;
        for (int k = 0; k < 6; ++k) {
          const Eigen::Vector3d& c = views[v].outline[size_t((start + step * k) % 6)];
          s.outline[size_t(k)] = projectWorld(cam, w_T_c, w_T_o * ext.cwiseProduct(c / 2));
        }
        LiftedShape l;
        ASSERT_TRUE(liftCuboid(s, cam, w_T_c, l)) << "view " << v << " start " << start;
        EXPECT_LT(l.reprojection_rms_px, 1e-4) << "view " << v << " start " << start;
        EXPECT_LT((l.world_T_object.translation() - w_T_o.translation()).norm(), 1e-6)
            << "view " << v << " start " << start << " step " << step;
        double a[2] = {l.dimensions.x(), l.dimensions.y()};
        std::sort(a, a + 2);
        EXPECT_NEAR(a[0], 0.06, 1e-6);
        EXPECT_NEAR(a[1], 0.09, 1e-6);
        EXPECT_NEAR(l.dimensions.z(), 0.05, 1e-6);
      }
  }
}

namespace {

/// A box standing on the ground seen squarely in front of its -y side (the top and that side
/// only), for the folded-outline tests: its silhouette corners in contour order from the front
/// bottom left (object corner signs; z -1 is the bottom): BFL, BFR, TFR, TBR, TBL, TFL.
struct FoldedView {
  Camera cam = testCamera();
  Eigen::Vector3d ext{0.09, 0.06, 0.05};
  Isometry3d world_T_object = Isometry3d::Identity();
  Isometry3d world_T_camera = Isometry3d::Identity();
  std::array<Eigen::Vector2d, 6> silhouette;

  FoldedView() {
    world_T_object.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    world_T_object.translation() = Eigen::Vector3d(0.02, -0.01, ext.z() / 2);
    // Low and far enough that the silhouette bends by less than a corner where it crosses from
    // the side's vertical edges to the top's receding sides.
    const Eigen::Vector3d eye = world_T_object * Eigen::Vector3d(0.0, -0.75, 0.35);
    world_T_camera = lookAt(eye, world_T_object.translation());
    const Eigen::Vector3d signs[6] = {{-1, -1, -1}, {1, -1, -1}, {1, -1, 1},
                                      {1, 1, 1},    {-1, 1, 1},  {-1, -1, 1}};
    for (int k = 0; k < 6; ++k)
      silhouette[size_t(k)] =
          projectWorld(cam, world_T_camera, world_T_object * ext.cwiseProduct(signs[k] / 2));
  }
  /// Turning angle (degrees) of the silhouette at corner k.
  double bendDeg(int k) const {
    const Eigen::Vector2d a = silhouette[size_t((k + 5) % 6)], b = silhouette[size_t(k)],
                          c = silhouette[size_t((k + 1) % 6)];
    const Eigen::Vector2d u = (b - a).normalized(), v = (c - b).normalized();
    return std::acos(std::clamp(u.dot(v), -1.0, 1.0)) * 180 / M_PI;
  }
  /// Points along the silhouette (ends and midpoints of its six sides).
  std::vector<Eigen::Vector2d> silhouettePoints() const {
    std::vector<Eigen::Vector2d> points;
    for (int k = 0; k < 6; ++k) {
      const Eigen::Vector2d a = silhouette[size_t(k)], b = silhouette[size_t((k + 1) % 6)];
      points.insert(points.end(), {a, (a + b) / 2});
    }
    return points;
  }
};

void expectLiftedBox(const LiftedShape& l, const FoldedView& v, double tol_m,
                     const std::string& what) {
  EXPECT_LT((l.world_T_object.translation() - v.world_T_object.translation()).norm(), tol_m)
      << what;
  double a[2] = {l.dimensions.x(), l.dimensions.y()};
  std::sort(a, a + 2);
  EXPECT_NEAR(a[0], 0.06, tol_m) << what;
  EXPECT_NEAR(a[1], 0.09, tol_m) << what;
  EXPECT_NEAR(l.dimensions.z(), 0.05, tol_m) << what;
}

}  // namespace

TEST(Detector, FoldedOutlineLiftingIsExactOnSyntheticProjection) {
  // A plain box whose top and seen side have one shade shows only their joint silhouette, and
  // where it crosses from the side to the top it bends too little for a corner: a quad (both
  // folds hidden) or a pentagon (one made a corner). The lift must find the labelling itself
  // and put the silhouette points on the box.
  const FoldedView v;
  EXPECT_LT(v.bendDeg(2), 25);  // TFR and TFL: below GroupingOptions::min_corner_angle_deg
  EXPECT_LT(v.bendDeg(5), 25);
  const std::vector<std::vector<int>> closures = {{0, 1, 3, 4}, {0, 1, 2, 3, 4}};
  for (const std::vector<int>& corners : closures)
    for (size_t start = 0; start < corners.size(); ++start)
      for (bool reversed : {false, true}) {
        Shape2D s;
        s.type = ShapeType::Cuboid;
        s.face_count = 0;
        s.outline_corners = int(corners.size());
        for (size_t k = 0; k < corners.size(); ++k) {
          const size_t i = (start + (reversed ? corners.size() - k : k)) % corners.size();
          s.outline[k] = v.silhouette[size_t(corners[i])];
        }
        s.outline_points = v.silhouettePoints();
        const std::string what = std::to_string(corners.size()) + " corners, start " +
                                 std::to_string(start) + (reversed ? " reversed" : "");
        LiftedShape l;
        ASSERT_TRUE(liftCuboid(s, v.cam, v.world_T_camera, l)) << what;
        EXPECT_LT(l.reprojection_rms_px, 1e-3) << what;
        expectLiftedBox(l, v, 1e-5, what);
      }
  // A rectangle printed on the ground has the same four corners in the image as a box of no
  // height: nothing to lift.
  Shape2D flat;
  flat.type = ShapeType::Cuboid;
  flat.face_count = 0;
  flat.outline_corners = 4;
  const Eigen::Vector3d sheet[4] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}};
  for (int k = 0; k < 4; ++k)
    flat.outline[size_t(k)] =
        projectWorld(v.cam, v.world_T_camera, v.world_T_object * v.ext.cwiseProduct(sheet[k] / 2));
  LiftedShape l;
  EXPECT_TRUE(!liftCuboid(flat, v.cam, v.world_T_camera, l) || l.dimensions.z() < 1e-3);
}

TEST(Detector, ABentSilhouetteClosesAsAFoldedOutline) {
  // The same silhouette as line segments, each side of the front split where it bends onto the
  // top (two pieces of one edgel chain meeting at the fold). Their tangential search lines
  // start at the same point and run apart, so without the chain's own junction no closure
  // passes the folds; with it the whole silhouette closes (six lines, four corners) and lifts
  // to the box.
  const FoldedView v;
  const auto& p = v.silhouette;
  auto piece = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    LineSegment l;
    l.a = a, l.b = b;
    return l;
  };
  Primitives prim;
  prim.edges = cv::Mat::zeros(480, 640, CV_8U);
  prim.lines = {piece(p[0], p[1]), piece(p[1], p[2]), piece(p[2], p[3]),
                piece(p[3], p[4]), piece(p[4], p[5]), piece(p[5], p[0])};
  prim.chain_neighbours = {{1, 2}, {4, 5}};  // each bent side is one edgel chain
  struct Found {
    size_t lines;
    LiftedShape lifted;
  };
  auto folded = [&](bool join) {
    GroupingOptions options;
    options.join_split_pieces = join;
    std::vector<LiftedShape> lifted;
    Grouper grouper(prim, 640, 480, options, [&](Shape2D& s) {
      LiftedShape l;
      if (!liftCuboid(s, v.cam, v.world_T_camera, l) || !(l.reprojection_rms_px < 1.25))
        return false;
      s.user_index = int(lifted.size());
      lifted.push_back(l);
      return true;
    });
    grouper.run(std::chrono::steady_clock::now() + std::chrono::seconds(10));
    std::vector<Found> out;
    for (const Shape2D& s : grouper.rankedShapes())
      if (s.face_count == 0 && s.outline_corners < 6)
        out.push_back({s.lines.size(), lifted[size_t(s.user_index)]});
    return out;
  };
  const std::vector<Found> joined = folded(true);
  ASSERT_FALSE(joined.empty());
  EXPECT_EQ(joined.front().lines, 6u);  // the best-ranked one is the whole silhouette
  EXPECT_LT(joined.front().lifted.reprojection_rms_px, 0.01);
  expectLiftedBox(joined.front().lifted, v, 1e-3, "folded outline");
  for (const Found& f : folded(false)) EXPECT_LT(f.lines, 6u);
}

TEST(Detector, CylinderLiftingIsExactOnSyntheticProjection) {
  const Camera cam = testCamera();
  const Isometry3d w_T_c = lookAt({-0.4, 0.3, 0.45}, {0.0, 0.0, 0});
  const double r = 0.035, h = 0.1, cx = 0.03, cy = 0.01;
  Primitives prim;
  std::vector<Ellipse> ellipses;
  for (double z : {0.0, h}) {
    Arc arc;
    std::vector<cv::Point2f> pts;
    for (int k = 0; k < 90; ++k) {
      const double t = 2 * M_PI * k / 90;
      const Eigen::Vector2d uv =
          projectWorld(cam, w_T_c, {cx + r * std::cos(t), cy + r * std::sin(t), z});
      arc.points.push_back(uv);
      pts.emplace_back(float(uv.x()), float(uv.y()));
    }
    prim.arcs.push_back(arc);
    const cv::RotatedRect e = cv::fitEllipse(pts);
    Ellipse el;
    el.centre = {e.center.x, e.center.y};
    const double a = e.size.width / 2, b = e.size.height / 2, ang = e.angle * M_PI / 180;
    el.major = std::max(a, b);
    el.minor = std::min(a, b);
    el.major_dir = a >= b ? Eigen::Vector2d(std::cos(ang), std::sin(ang))
                          : Eigen::Vector2d(-std::sin(ang), std::cos(ang));
    el.arcs = {int(prim.arcs.size()) - 1};
    ellipses.push_back(el);
  }
  Shape2D s;
  s.type = ShapeType::Cylinder;
  s.ellipses = {1, 0};  // order must not matter
  LiftedShape l;
  ASSERT_TRUE(liftCylinder(s, ellipses, prim, cam, w_T_c, l));
  EXPECT_LT((l.world_T_object.translation() - Eigen::Vector3d(cx, cy, h / 2)).norm(), 2e-4);
  EXPECT_NEAR(l.dimensions.x(), r, 2e-4);
  EXPECT_NEAR(l.dimensions.y(), h, 5e-4);
  const Mesh m = shapeMesh(l);
  EXPECT_NO_THROW(m.validate());
}

TEST(Detector, ConeMeshIsClosed) {
  const Mesh m = makeCone(0.04f, 0.1f, 24);
  EXPECT_NO_THROW(m.validate());
  // Closed: every undirected edge is used by exactly two triangles.
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = t[k], b = t[(k + 1) % 3];
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  for (const auto& e : edges) EXPECT_EQ(e.second, 2);
  EXPECT_THROW(makeCone(-1, 0.1f, 24), Error);
}

TEST(Detector, RenderedCubeOnTheGroundIsDetectedAndLifted) {
  auto context = gl::Context::create();
  for (bool textured : {false, true}) {
    test::PlaygroundSpec spec;
    spec.frames = 1;
    spec.seed = textured ? 5 : 3;
    const Eigen::Vector3d dims(0.07, 0.07, 0.07);
    test::PlayObject cube = makeObject(test::PlayShape::Cuboid, dims, 0.0, 0.0, 0, false);
    if (textured)
      cube.mesh = makeBox(dims.cast<float>(), synth::makeBoxTexture(dims.cast<float>(), 4));
    auto scene = test::makePlaygroundWith(spec, {cube});
    faceCamera(scene, 0.6);
    const cv::Mat image = test::renderPlayground(*context, scene, 0);
    const Detector det(scene.camera, firstShapeConfig());
    const DetectionResult r = det.detect(image, scene.world_T_camera[0]);
    ASSERT_GE(r.shapes.size(), 1u) << "textured " << textured;
    const DetectedShape& d = r.shapes[0];
    EXPECT_EQ(d.type, ShapeType::Cuboid);
    const Eigen::Vector3d gt = scene.objects[0].world_T_object.translation();
    // Plain: within 1 cm and 10%. Textured: the print makes other quads compete with the true
    // faces. Here the first hypothesis (and the best of a full run as well) is a flap whose top
    // takes in the yellow upper band of a side, which has the top's colour: 65 x 83 x 59 mm as
    // lifted, 65 x 85 x 57 mm polished on its edges (docs/detector.md: false and
    // inaccurate lifts), hence 12 mm and 23% for it.
    EXPECT_LT((d.world_T_object.translation() - gt).norm(), textured ? 0.012 : 0.01)
        << "textured " << textured;
    const double tol = textured ? 0.016 : 0.007;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(d.dimensions[k], 0.07, tol) << "textured " << textured;
    // camera_T_object and world_T_object agree with the ground pose.
    const Isometry3d c_T_o = scene.world_T_camera[0].inverse() * d.world_T_object;
    EXPECT_LT((c_T_o.matrix() - d.camera_T_object.matrix()).norm(), 1e-9);
    EXPECT_NO_THROW(d.mesh.validate());
  }
}

TEST(Detector, ACubeWithASideSeenEdgeOnIsNotDroppedForItsOwnEdge) {
  // Playground scene 12 (blort_detect_bench), frame 0: a plain 59 mm cube whose right side is
  // seen nearly edge-on. That side's bottom edge then points, in the image, almost along its
  // vertical silhouette edge (15 deg apart), and the test for image edges running on beyond a
  // bottom edge's end (an occluder hiding the real bottom) found the cube's own silhouette
  // edge there: its correct two-face lift (0.12 px, 59 x 59 x 59 mm) was dropped, and nothing
  // else lifted. (Frames 1 and 2 still miss it: there the vertical continuation below a foot
  // runs along a bottom edge, and leaving that out too let sheets through as low boxes.)
  auto context = gl::Context::create();
  const test::BenchView view = test::benchView(*context, 12, 0);
  const test::PlaygroundScene& scene = view.scene;
  ASSERT_EQ(scene.objects.size(), 3u);
  const test::PlayObject& cube = scene.objects[2];
  ASSERT_EQ(cube.shape, test::PlayShape::Cuboid);
  ASSERT_FALSE(cube.textured);
  const DetectionResult r = detectIn(view, stepBudgetConfig(150000));
  const Eigen::Vector3d gt = cube.world_T_object.translation();
  bool found = false;
  for (const DetectedShape& d : r.shapes)
    found = found ||
            (d.type == ShapeType::Cuboid && (d.world_T_object.translation() - gt).norm() < 0.01 &&
             (d.dimensions - cube.dimensions).cwiseAbs().maxCoeff() < 0.1 * cube.dimensions.x());
  EXPECT_TRUE(found);
}

TEST(Detector, PolishedFlapsAreWithin1cmAnd10PercentOfTheTruth) {
  // Playground scenes 6 and 19 (blort_detect_bench), textured boxes seen as top + one side.
  // The lift fits only the six grouped corners, and its unseen depth and height came out
  // 10.5-12.5% off (4.6-7.0 mm); polished on all the box's visible edges they are within 6%
  // and 4 mm.
  forEachBenchView({{6, 0}, {19, 2}}, [](const test::BenchView& view) {
    const test::PlaygroundScene& scene = view.scene;
    // Position (m) and largest relative extent error of the flap nearest an object of the scene.
    auto flapError = [&](bool polish, double& position, double& size) {
      DetectorConfig config = stepBudgetConfig(150000);
      config.polish_on_edges = polish;
      config.base_from_colour = 0;              // the edge polish alone
      config.primitives.colour_supplement = 0;  // on the grey edges its views were chosen on
      const DetectionResult r = detectIn(view, config);
      position = INFINITY;
      for (const DetectedShape& d : r.shapes)
        for (const test::PlayObject& o : scene.objects) {
          if (d.type != ShapeType::Cuboid || d.image_shape.face_count != 2 ||
              o.shape != test::PlayShape::Cuboid)
            continue;
          const double e = (d.world_T_object.translation() - o.world_T_object.translation()).norm();
          if (e >= position) continue;
          position = e;
          size = test::relativeSizeError(d.dimensions, o);
        }
    };
    double lift_position = 0, lift_size = 0, position = 0, size = 0;
    flapError(false, lift_position, lift_size);
    flapError(true, position, size);
    const std::string what = view.name();
    EXPECT_GT(lift_size, 0.1) << what;  // the case the polish is for
    EXPECT_LT(position, 0.01) << what;
    EXPECT_LT(size, 0.1) << what;
  });
}

TEST(Detector, TheFoldFamilyKeepsTheFrontsBaseAndTheTopsFarEdge) {
  // Every box of the family has the same front bottom edge (on the ground) and its top's far
  // edge on the same image line; only the fold between top and front moves.
  const SyntheticBox box;
  const Camera& cam = box.cam;
  const Isometry3d& w_T_c = box.world_T_camera;
  const LiftedShape l = box.exactLift();
  const auto sides = box.seenSides();
  EXPECT_EQ(sides.size(), 2u);  // the generic view sees two sides
  for (const auto& side : sides) {
    const int axis = side.first;  // plain locals: the lambda below captures them
    const double sign = side.second;
    // Ends of the front's bottom edge and of the top's far edge, in the object frame of `c`.
    auto ends = [&](const LiftedShape& c, bool far_top) {
      const Eigen::Vector3d h = c.dimensions / 2;
      Eigen::Vector3d a(0, 0, far_top ? h.z() : -h.z());
      a[axis] = (far_top ? -sign : sign) * h[axis];
      Eigen::Vector3d b = a;
      a[1 - axis] = -h[1 - axis];
      b[1 - axis] = h[1 - axis];
      return std::pair{c.world_T_object * a, c.world_T_object * b};
    };
    for (const double f : {0.6, 1.0, 1.7}) {
      LiftedShape c;
      ASSERT_TRUE(cuboidWithFoldAt(l, cam, w_T_c, axis, sign, f * box.extents.z(), c));
      EXPECT_NEAR(c.dimensions.z(), f * box.extents.z(), 1e-12);
      EXPECT_NEAR(c.dimensions[1 - axis], box.extents[1 - axis], 1e-12);
      EXPECT_NEAR(c.world_T_object.translation().z(), c.dimensions.z() / 2, 1e-12);
      EXPECT_LT((c.camera_T_object.matrix() - (w_T_c.inverse() * c.world_T_object).matrix()).norm(),
                1e-9);
      const auto [b0, b1] = ends(l, false);
      const auto [c0, c1] = ends(c, false);
      EXPECT_LT((c0 - b0).norm() + (c1 - b1).norm(), 1e-9) << f;  // the same bottom edge
      const auto [t0, t1] = ends(l, true);
      const auto [u0, u1] = ends(c, true);
      // The far top edge on the image line where it was (a box of this yaw and width cannot
      // keep its ends too: they slide along it).
      const Eigen::Vector2d p0 = projectWorld(cam, w_T_c, t0), p1 = projectWorld(cam, w_T_c, t1);
      const Eigen::Vector2d n = Eigen::Vector2d(p0.y() - p1.y(), p1.x() - p0.x()).normalized();
      for (const Eigen::Vector3d& u : {u0, u1})
        EXPECT_LT(std::fabs(n.dot(projectWorld(cam, w_T_c, u) - p0)), 1e-6) << f;
      if (f == 1.0) {
        EXPECT_LT((c.dimensions - l.dimensions).norm(), 1e-9);
      }
    }
    // Far above the camera's reach the far edge's view ray never gets that high.
    LiftedShape c;
    EXPECT_FALSE(cuboidWithFoldAt(l, cam, w_T_c, axis, sign, 5.0, c));
  }
}

TEST(Detector, TheFoldMovesToTheEdgedLineOfPureShading) {
  // The true box's visible edges and a print band across its front face at 60% of its height
  // are the image edges; the band reads as a colour edge, the true fold as pure shading. A
  // lift closed at the band (the fold family at 0.6 x the height) moves to the true fold;
  // it stays where it is when the band is no strong colour edge, or when no edged line of the
  // family reads as shading.
  const SyntheticBox box;
  const Camera& cam = box.cam;
  const Isometry3d& w_T_c = box.world_T_camera;
  const LiftedShape truth = box.exactLift();
  const Eigen::Vector3d eye = box.eyeInObject(), half = box.extents / 2;
  const int axis = 0;
  const double sign = eye.x() > half.x() ? 1 : -1;
  ASSERT_GT(sign * eye.x(), half.x());  // that face is seen
  // The fold between the top and the face, at `height` up the face of the box `c`.
  auto foldAt = [&](const LiftedShape& c, double height) {
    const Eigen::Vector3d h = c.dimensions / 2;
    const Eigen::Vector3d a(sign * h.x(), -h.y(), height - h.z()), b(sign * h.x(), h.y(), a.z());
    return Segment{cam.project(c.camera_T_object * a), cam.project(c.camera_T_object * b)};
  };
  std::vector<Segment> edges = visibleEdgeSegments(truth, cam);
  const Segment band = foldAt(truth, 0.6 * box.extents.z());
  const Segment fold = foldAt(truth, box.extents.z());
  edges.push_back(band);
  const EdgelLookup lookup = segmentLookup(edges);
  auto contrastWith = [&](double at_band, double at_fold) {
    return ContactContrast([&, at_band, at_fold](const Eigen::Vector2d& u, const Eigen::Vector2d&) {
      if (segmentDistance(band, u) < 2) return at_band;
      if (segmentDistance(fold, u) < 2) return at_fold;
      return 0.5;  // print
    });
  };
  LiftedShape lifted;
  ASSERT_TRUE(cuboidWithFoldAt(truth, cam, w_T_c, axis, sign, 0.6 * box.extents.z(), lifted));
  lifted.reprojection_rms_px = 0.7;
  LiftedShape moved = lifted;
  ASSERT_TRUE(polishFoldOnColour(moved, cam, w_T_c, lookup, contrastWith(1.2, 0.05), 0.015));
  // On the true fold's line to within the 2 px its contrast reads over (the edge polish that
  // follows in the detector takes it the rest of the way), lifted 40% too low before.
  const Segment moved_fold = foldAt(moved, moved.dimensions.z());
  EXPECT_LT(segmentDistance(fold, moved_fold.first), 2.0);
  EXPECT_LT(segmentDistance(fold, moved_fold.second), 2.0);
  EXPECT_NEAR(moved.dimensions.z(), box.extents.z(), 0.05 * box.extents.z());
  EXPECT_NEAR(moved.dimensions.x(), box.extents.x(), 0.05 * box.extents.x());
  EXPECT_NEAR(moved.dimensions.y(), box.extents.y(), 1e-9);  // the face's width is kept
  EXPECT_EQ(moved.reprojection_rms_px, 0.7);
  for (const auto& [at_band, at_fold] : {std::pair{0.6, 0.05}, std::pair{1.2, 0.5}}) {
    LiftedShape kept = lifted;
    EXPECT_FALSE(
        polishFoldOnColour(kept, cam, w_T_c, lookup, contrastWith(at_band, at_fold), 0.015))
        << at_band << " " << at_fold;
    EXPECT_EQ(kept.dimensions, lifted.dimensions);
  }
}

TEST(Detector, TheExtentFamilyKeepsItsFace) {
  // The kept face's four corners stay where they are in the world; the opposite face moves by
  // the change of extent along the axis; the other extents, yaw and the ground stay.
  const SyntheticBox box;
  const LiftedShape l = box.exactLift();
  const Eigen::Vector3d half = box.extents / 2;
  for (int axis = 0; axis < 2; ++axis)
    for (const double sign : {-1.0, 1.0}) {
      LiftedShape c;
      ASSERT_TRUE(
          cuboidWithExtentAt(l, box.world_T_camera, axis, sign, 0.7 * box.extents[axis], c));
      const Eigen::Vector3d c_half = c.dimensions / 2;
      for (const double s1 : {-1.0, 1.0})
        for (const double s2 : {-1.0, 1.0}) {
          Eigen::Vector3d corner, c_corner;
          corner[axis] = sign * half[axis], c_corner[axis] = sign * c_half[axis];
          corner[1 - axis] = s1 * half[1 - axis], c_corner[1 - axis] = s1 * c_half[1 - axis];
          corner.z() = s2 * half.z(), c_corner.z() = s2 * c_half.z();
          EXPECT_LT((c.world_T_object * c_corner - l.world_T_object * corner).norm(), 1e-12);
          Eigen::Vector3d back = corner, c_back = c_corner;
          back[axis] = -back[axis], c_back[axis] = -c_back[axis];
          const Eigen::Vector3d moved = c.world_T_object * c_back - l.world_T_object * back;
          EXPECT_NEAR(moved.norm(), 0.3 * box.extents[axis], 1e-12);
        }
      EXPECT_NEAR(c.dimensions[axis], 0.7 * box.extents[axis], 1e-15);
      EXPECT_EQ(c.dimensions[1 - axis], l.dimensions[1 - axis]);
      EXPECT_EQ(c.dimensions.z(), l.dimensions.z());
      EXPECT_TRUE(c.world_T_object.linear().isApprox(l.world_T_object.linear()));
      EXPECT_TRUE(c.camera_T_object.isApprox(box.world_T_camera.inverse() * c.world_T_object));
    }
  LiftedShape c;
  EXPECT_FALSE(cuboidWithExtentAt(l, box.world_T_camera, 2, 1.0, 0.05, c));
  EXPECT_FALSE(cuboidWithExtentAt(l, box.world_T_camera, 0, 0.5, 0.05, c));
  EXPECT_FALSE(cuboidWithExtentAt(l, box.world_T_camera, 0, 1.0, NAN, c));
  EXPECT_FALSE(cuboidWithExtentAt(l, box.world_T_camera, 0, 1.0, 0.0, c));
}

TEST(Detector, AnUnsupportedCuboidIsResizedToTheBoxItsEdgesShow) {
  // The true box's visible edges are the image. A lift whose top closed at a line beyond the
  // box (its depth 1.6 x along a seen face, as when a side of the top's shade merged with the
  // top) or at a band across a seen face (the fold family at 0.7 x the height) has edges the
  // image does not show, and is moved back to the box; the true box, and a wrong one with no
  // better-supported box in its families, stay as they are.
  const SyntheticBox box;
  const Camera& cam = box.cam;
  const Isometry3d& w_T_c = box.world_T_camera;
  const LiftedShape truth = box.exactLift();
  const EdgelLookup lookup = segmentLookup(visibleEdgeSegments(truth, cam));
  LiftedShape same = truth;
  EXPECT_FALSE(resizeCuboidOnEdgeSupport(same, cam, w_T_c, lookup, 0.015));
  EXPECT_EQ(same.dimensions, truth.dimensions);
  int cases = 0;
  for (const auto& [axis, sign] : box.seenSides()) {
    LiftedShape deep, low;
    ASSERT_TRUE(cuboidWithExtentAt(truth, w_T_c, axis, sign, 1.6 * box.extents[axis], deep));
    ASSERT_TRUE(cuboidWithFoldAt(truth, cam, w_T_c, axis, sign, 0.7 * box.extents.z(), low));
    for (LiftedShape lifted : {deep, low}) {
      ++cases;
      lifted.reprojection_rms_px = 0.7;
      const std::string what = "axis " + std::to_string(axis) + " " +
                               (lifted.dimensions.z() < box.extents.z() ? "fold" : "depth");
      ASSERT_TRUE(resizeCuboidOnEdgeSupport(lifted, cam, w_T_c, lookup, 0.015)) << what;
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(lifted.dimensions[k], box.extents[k], 0.04 * box.extents[k]) << what;
      EXPECT_LT((lifted.world_T_object.translation() - box.world_T_object.translation()).norm(),
                0.003)
          << what;
      EXPECT_EQ(lifted.reprojection_rms_px, 0.7);
    }
  }
  EXPECT_EQ(cases, 4);  // the generic view sees two sides
  // Without any edge in the image no box of the families is better supported than the lift.
  LiftedShape unseen = truth;
  unseen.dimensions.x() *= 1.6;
  const EdgelLookup blank = segmentLookup({});
  EXPECT_FALSE(resizeCuboidOnEdgeSupport(unseen, cam, w_T_c, blank, 0.015));
}

TEST(Detector, AFoldClosedAtAPrintedBandIsReReadAtItsShadingEdge) {
  // Playground scenes 8 and 13 (blort_detect_bench): textured boxes seen nearly face-on as
  // top + front, whose top closed at the lower edge of the front's print band. Every fold
  // height gives the same outline there, so the lift came out too deep and too low (a 66 mm
  // cube as 66 x 107 x 40 mm). Across the band the colour changes; across the true fold only
  // the shading does, and the fold is re-read there: within 1 cm and 10%. Shapes lifted right
  // stay right.
  forEachBenchView({{8, 0}, {13, 1}}, [](const test::BenchView& view) {
    expectLiftsMended(view, &DetectorConfig::fold_from_colour, 60000, 0.2,
                      &DetectorConfig::cuboid_from_support);
  });
}

TEST(Detector, AFlapWhoseTopOvershootsIsResizedOnItsEdges) {
  // Playground scenes 0 and 16 (blort_detect_bench): plain cubes whose top merged in the image
  // with a side of nearly its shade, lifted as top + one side with the top 70-80% too deep (a
  // 51 mm cube as 51 x 88 x 52 mm). The overshooting outline has no edgels along it; among the
  // boxes keeping the seen side, the one whose edges the image shows is within 1 cm and 10%.
  // Shapes lifted right stay right.
  forEachBenchView({{0, 2}, {16, 3}}, [](const test::BenchView& view) {
    expectLiftsMended(view, &DetectorConfig::cuboid_from_support, 150000, 0.3,
                      &DetectorConfig::fold_from_colour);
  });
}

TEST(Detector, HeightsAreReadAtTheColourEdgeOfTheBase) {
  // Playground scenes 35, 23 and 7 (blort_detect_bench): two textured cylinders lifted from
  // their top rims alone, a plain one from a rim and its sides, and a plain cube seen as top +
  // one side. Their contact shadows continue the silhouettes below the bases, and the lifts
  // came out 16-28% too tall. Re-read where the base differs from the ground in colour, not
  // only in brightness, they are within 10% and 1 cm. A grey image has no colour to read, and
  // the lift is kept as it is.
  forEachBenchView({{35, 0}, {23, 0}, {7, 1}}, [](const test::BenchView& view) {
    const test::PlaygroundScene& scene = view.scene;
    const std::string what = view.name();
    // Per object of the scene, the nearest reported shape of its kind: position (m), relative
    // size error and dimensions; position infinity when none was reported.
    struct Match {
      double position = INFINITY, size = 0;
      Eigen::Vector3d dimensions = Eigen::Vector3d::Zero();
    };
    auto matches = [&](bool from_colour, const cv::Mat& image) {
      DetectorConfig config = stepBudgetConfig(150000);
      config.base_from_colour = from_colour ? 3 : 0;
      const DetectionResult r = detectIn(view, config, image);
      std::vector<Match> out;
      for (const test::PlayObject& o : scene.objects) {
        const ShapeType type =
            o.shape == test::PlayShape::Cuboid ? ShapeType::Cuboid : ShapeType::Cylinder;
        Match m;
        for (const DetectedShape& d : r.shapes) {
          const double e = (d.world_T_object.translation() - o.world_T_object.translation()).norm();
          if (d.type != type || e >= m.position) continue;
          m = {e, test::relativeSizeError(d.dimensions, o), d.dimensions};
        }
        out.push_back(m);
      }
      return out;
    };
    const std::vector<Match> lifted = matches(false, view.image);
    const std::vector<Match> polished = matches(true, view.image);
    ASSERT_EQ(lifted.size(), polished.size()) << what;
    int cases_for_the_polish = 0;
    for (size_t k = 0; k < lifted.size(); ++k) {
      const bool accurate = lifted[k].position < 0.01 && lifted[k].size < 0.1;
      // A too tall lift (the polish's case), 15-30% off; a grossly wrong one (in scene 7 a
      // cube lifted from a wrong face, 47% off) lies outside the heights its top allows.
      const bool too_tall = lifted[k].size > 0.15 && lifted[k].size < 0.3;
      if (!accurate && !too_tall) continue;
      cases_for_the_polish += too_tall;
      EXPECT_LT(polished[k].position, 0.01) << what << " object " << k;
      EXPECT_LT(polished[k].size, 0.1) << what << " object " << k;
    }
    EXPECT_GE(cases_for_the_polish, 1) << what;  // the lifts the polish is for
    if (view.index == 35) {
      cv::Mat grey;
      cv::cvtColor(view.image, grey, cv::COLOR_BGR2GRAY);
      // Grey input has no colour to read: the polish leaves its lifts as they are.
      const std::vector<Match> from_grey = matches(true, grey);
      const std::vector<Match> lifted_grey = matches(false, grey);
      ASSERT_EQ(from_grey.size(), lifted_grey.size());
      for (size_t k = 0; k < lifted_grey.size(); ++k)
        EXPECT_EQ(from_grey[k].dimensions, lifted_grey[k].dimensions) << what << " object " << k;
    }
  });
}

TEST(Detector, APrintedRingOnACansCapIsNotTakenForItsRim) {
  // Single textured cans (r 35 mm, h 100 mm) on the ground. In view 4 the top rim grouped is a
  // printed ring of the cap, and the can is lifted 17% too narrow; re-read at the colour edge
  // of its silhouette it is within 10% and 1 cm. Views 5, 7 and 11 are lifted right, and their
  // radius stays (their silhouettes' plateaus lie 7-9% out: the re-read must not grow them).
  auto context = gl::Context::create();
  const Eigen::Vector3d dims(0.035, 0.1, 0);
  for (const int view : {4, 5, 7, 11}) {
    test::PlaygroundSpec spec;
    spec.frames = 1;
    spec.orbit_deg = 16;
    spec.camera_height_m = view % 2 ? 0.55 : 0.4;
    spec.seed = unsigned(100 + view);
    test::PlayObject can = makeObject(test::PlayShape::Cylinder, dims, 0.0, 0.0, 0, true);
    can.mesh = makeCylinder(float(dims.x()), float(dims.y()), 48,
                            synth::makeCylinderTexture(unsigned(view)));
    const auto scene = test::makePlaygroundWith(spec, {can});
    const cv::Mat image = test::renderPlayground(*context, scene, 0, 7);
    // The reported cylinder nearest the can: centre error (m) and radius (m).
    auto lift = [&](int base_from_colour, double& error, double& radius, double& size) {
      DetectorConfig config = stepBudgetConfig(150000);
      config.base_from_colour = base_from_colour;
      const DetectionResult r =
          Detector(scene.camera, config).detect(image, scene.world_T_camera[0]);
      error = INFINITY;
      for (const DetectedShape& d : r.shapes) {
        const double e =
            (d.world_T_object.translation() - scene.objects[0].world_T_object.translation()).norm();
        if (d.type != ShapeType::Cylinder || e >= error) continue;
        error = e, radius = d.dimensions.x();
        size = test::relativeSizeError(d.dimensions, scene.objects[0]);
      }
    };
    double error = 0, radius = 0, size = 0;
    lift(3, error, radius, size);
    const std::string what = "view " + std::to_string(view);
    EXPECT_LT(error, 0.01) << what;
    EXPECT_LT(size, view == 4 ? 0.1 : 0.05) << what;  // the right lifts within 1% before
    if (view == 4) {
      double lifted_error = 0, lifted_radius = 0, lifted_size = 0;
      lift(0, lifted_error, lifted_radius, lifted_size);
      EXPECT_LT(lifted_radius, 0.88 * dims.x()) << what;  // the case the re-read is for
    }
  }
}

TEST(Detector, ShapeWithTopAtKeepsTheTopsImage) {
  // The one-parameter family a top face leaves open: every member projects its top (a
  // cylinder's rim, a cuboid's face) onto the same image outline and stands on the ground.
  const Camera camera = testCamera();
  const Isometry3d world_T_camera = lookAt({-0.35, -0.3, 0.45}, {0.0, 0.0, 0});
  for (const ShapeType type : {ShapeType::Cylinder, ShapeType::Cuboid}) {
    const bool cuboid = type == ShapeType::Cuboid;
    LiftedShape shape;
    shape.type = type;
    shape.dimensions = cuboid ? Eigen::Vector3d(0.08, 0.05, 0.09) : Eigen::Vector3d(0.04, 0.09, 0);
    shape.world_T_object.linear() =
        Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    shape.world_T_object.translation() = Eigen::Vector3d(0.03, 0.01, 0.045);
    shape.camera_T_object = world_T_camera.inverse() * shape.world_T_object;
    // Points of the top outline: the rim at 8 angles, or the face's 4 corners.
    auto top = [&](const LiftedShape& l) {
      std::vector<Eigen::Vector2d> points;
      const Eigen::Vector3d& d = l.dimensions;
      const double z = 0.5 * (cuboid ? d.z() : d.y());
      for (int k = 0; k < (cuboid ? 4 : 8); ++k) {
        const double t = 2 * kPi * k / 8;
        const Eigen::Vector3d p =
            cuboid ? Eigen::Vector3d((k & 1 ? 0.5 : -0.5) * d.x(), (k & 2 ? 0.5 : -0.5) * d.y(), z)
                   : Eigen::Vector3d(d.x() * std::cos(t), d.x() * std::sin(t), z);
        points.push_back(camera.project(l.camera_T_object * p));
      }
      return points;
    };
    for (const double height : {0.06, 0.09, 0.13}) {
      LiftedShape other;
      ASSERT_TRUE(shapeWithTopAt(shape, world_T_camera, height, other));
      EXPECT_NEAR(cuboid ? other.dimensions.z() : other.dimensions.y(), height, 1e-12);
      EXPECT_NEAR((other.world_T_object * Eigen::Vector3d(0, 0, -0.5 * height)).z(), 0, 1e-12);
      EXPECT_TRUE(other.world_T_object.linear().isApprox(shape.world_T_object.linear()));
      const std::vector<Eigen::Vector2d> a = top(shape), b = top(other);
      for (size_t k = 0; k < a.size(); ++k) EXPECT_LT((a[k] - b[k]).norm(), 1e-9) << height;
    }
    LiftedShape above_camera;
    EXPECT_FALSE(shapeWithTopAt(shape, world_T_camera, 0.5, above_camera));
  }
}

TEST(Detector, ShapesWithoutABaseOfTheirOwnColourAreNotReported) {
  // Playground scenes 26 and 30 (blort_detect_bench): a one-face cuboid of 86 x 86 x 38 mm
  // from a cube's top and a line of the ground below it, and a cylinder of r 95 mm and h 18 mm
  // from a rim printed on the ground. At no height their tops allow do their bases differ from
  // the ground in colour (median log-chromaticity contrast 0.01; every true positive of the
  // bench 0.07 or more), so below min_base_contrast they are dropped; the shapes that match an
  // object of the same images stay.
  forEachBenchView({{26, 1}, {30, 2}}, [](const test::BenchView& view) {
    expectDropsOnlyWrongShapes(view, [](DetectorConfig& config, bool on) {
      config.primitives.colour_supplement = 0;  // the grey edges its views were chosen on
      if (!on) config.min_base_contrast = 0;
    });
  });
}

TEST(Detector, ShapesWhoseBaseIsNotOnTheGroundAreNotReported) {
  // Playground scenes 21 and 31 (blort_detect_bench): a 76 mm cube read as a flap of
  // 76 x 80 x 27 mm (its side closed at a printed band) and a flap of 99 x 120 x 35 mm on a
  // mat. Just outside their bases lies more of the cube, or the mat, not the ground's colour
  // (log-chromaticity distance 0.96 and 0.70; the bench's true positives within 1 cm and 10%
  // reach 0.50), so above max_ground_difference they are dropped; the shapes that match an
  // object of the same images stay.
  forEachBenchView({{21, 1}, {31, 0}}, [](const test::BenchView& view) {
    expectDropsOnlyWrongShapes(view, [](DetectorConfig& config, bool on) {
      config.primitives.colour_supplement = 0;  // the grey edges its views were chosen on
      if (!on) config.max_ground_difference = 0;
    });
  });
}

TEST(Detector, ASideOfTheGroundsLuminanceKeepsItsOutline) {
  // Playground scene 26 (blort_detect_bench): a plain 79 mm cube on a green ground whose grey
  // level equals that of the cube's shaded sides, so grey edges show only its top. With grey
  // edges supplemented by colour (colour_supplement) it is found and lifted within 1 cm and
  // 10%; nothing found with grey edges alone is lost.
  forEachBenchView({{26, 0}, {26, 2}}, [](const test::BenchView& view) {
    int accurate[2] = {0, 0}, others[2] = {0, 0};
    bool cube_found[2] = {false, false};
    for (const int on : {0, 1}) {
      DetectorConfig config = stepBudgetConfig(150000);
      if (!on) config.primitives.colour_supplement = 0;
      const DetectionResult r = detectIn(view, config);
      countAccurate(r, view.scene, accurate[on], others[on]);
      const test::PlayObject& cube = view.scene.objects[2];
      for (const DetectedShape& d : r.shapes)
        cube_found[on] |=
            d.type == ShapeType::Cuboid &&
            (d.world_T_object.translation() - cube.world_T_object.translation()).norm() < 0.01 &&
            test::relativeSizeError(d.dimensions, cube) < 0.1;
    }
    EXPECT_FALSE(cube_found[0]) << view.name();  // the case the supplement is for
    EXPECT_TRUE(cube_found[1]) << view.name();
    EXPECT_GE(accurate[1], accurate[0]) << view.name();
    EXPECT_LE(others[1], others[0]) << view.name();
  });
}

TEST(Detector, WeakExplanationsAreNotReported) {
  // Playground scenes 12, 19 and 33 (blort_detect_bench): a disc printed on the ground lifted
  // as a cylinder of r 154 mm and h 19 mm (score 0.099), a cone from a rim and two stray lines
  // (0.086), and a one-face cuboid of 27 x 26 x 25 mm from a sheet's corner and a line (0.217),
  // each 10-60 cm from any object. Below min_round_score (0.12) and min_top_edge_score (0.25)
  // they are dropped; the true objects of the same images stay.
  forEachBenchView({{12, 0}, {19, 2}, {33, 3}}, [](const test::BenchView& view) {
    const test::PlaygroundScene& scene = view.scene;
    const std::string what = view.name();
    // Shapes reported farther than 5 cm from every object / near one, with the floors or not.
    auto shapes = [&](bool floors, int& false_ones, int& true_ones) {
      DetectorConfig config = stepBudgetConfig(100000);
      if (!floors) config.min_round_score = config.min_top_edge_score = 0;
      config.min_base_contrast = 0;  // the score floors alone (it drops two of these, too)
      const DetectionResult r = detectIn(view, config);
      false_ones = true_ones = 0;
      for (const DetectedShape& d : r.shapes) {
        double nearest = INFINITY;
        for (const test::PlayObject& o : scene.objects)
          nearest = std::min(
              nearest,
              (d.world_T_object.translation() - o.world_T_object.translation()).head<2>().norm());
        false_ones += nearest > 0.05;
        true_ones += nearest <= 0.025;
      }
    };
    int false_without = 0, true_without = 0, false_with = 0, true_with = 0;
    shapes(false, false_without, true_without);
    shapes(true, false_with, true_with);
    EXPECT_GE(false_without, 1) << what;  // the case the floor is for
    EXPECT_EQ(false_with, 0) << what;
    EXPECT_EQ(true_with, true_without) << what;
  });
}

TEST(Detector, APlainCubeWithEquallyLitSidesIsDetectedFromItsOutline) {
  // A one-colour cube turned so that its two visible sides face the playground's light at the
  // same angle: Lambert shading gives them one shade and the vertical edge between them vanishes,
  // so no side quad closes. The silhouette hexagon still lifts to the cube.
  auto context = gl::Context::create();
  const Eigen::Vector3d dims(0.07, 0.07, 0.07);
  const double light_azimuth = std::atan2(-0.3, -0.4);  // renderPlayground's light, seen from above
  auto detect = [&](unsigned seed, bool outlines, bool& from_outline) {
    test::PlaygroundSpec spec;
    spec.frames = 1;
    spec.seed = seed;
    test::PlayObject cube = makeObject(test::PlayShape::Cuboid, dims, 0.0, 0.0, 0, false);
    // One grey for all faces (untextured faces get a grey per face), shaded by the light.
    cube.mesh = makeBox(dims.cast<float>(), cv::Mat(256, 384, CV_8UC3, cv::Scalar(150, 150, 150)));
    auto scene = test::makePlaygroundWith(spec, {cube});
    // Put the camera on the light's side (turn it about the cube's vertical axis), then turn
    // the cube so that the bisector of its two visible sides points at the camera and light.
    Isometry3d& w_T_c = scene.world_T_camera[0];
    const Eigen::Vector3d eye = w_T_c.translation();
    const double turn = light_azimuth - std::atan2(eye.y(), eye.x());
    w_T_c = Isometry3d(Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ())) * w_T_c;
    scene.objects[0].world_T_object.linear() =
        Eigen::AngleAxisd(light_azimuth - blort::kPi / 4, Eigen::Vector3d::UnitZ())
            .toRotationMatrix();
    const cv::Mat image = test::renderPlayground(*context, scene, 0);
    DetectorConfig config = firstShapeConfig();
    config.target_shapes = 0;
    config.max_search_steps = 150000;  // deterministic budget
    config.grouping.outline_cuboids = outlines;
    const DetectionResult r = Detector(scene.camera, config).detect(image, w_T_c);
    const Eigen::Vector3d gt = scene.objects[0].world_T_object.translation();
    for (const DetectedShape& d : r.shapes) {
      if (d.type != ShapeType::Cuboid || (d.world_T_object.translation() - gt).norm() > 0.01)
        continue;
      if ((d.dimensions - dims).cwiseAbs().maxCoeff() > 0.1 * dims.x()) continue;
      from_outline = d.image_shape.face_count == 0;
      return true;
    }
    return false;
  };
  int found = 0, found_from_outline = 0, found_without = 0;
  for (unsigned seed : {3u, 5u, 9u, 14u}) {
    bool from_outline = false, unused = false;
    found += detect(seed, true, from_outline);
    found_from_outline += from_outline;
    found_without += detect(seed, false, unused);
  }
  std::printf("found %d of 4 (%d from the outline), without outlines %d\n", found,
              found_from_outline, found_without);
  EXPECT_GE(found, 3);
  // Measured: 3 of 4, one from the outline and two from the top with a vertical silhouette
  // edge hanging from it (before that grouping accepted edges continuing the top's sides, the
  // outline found 3); without outlines 2.
  EXPECT_GE(found_from_outline, 1);
  EXPECT_LT(found_without, found);
}

TEST(Detector, RenderedCylindersOnTheGroundAreDetectedAndLifted) {
  // Plain and textured cylinders seen from above on six playground grounds. The top rim is a
  // closed ellipse that the edgel chain follows for more than half its turn; before, the
  // ellipse grouping's convexity test rejected every such arc and cv::fitEllipse's fits of
  // short pieces stopped rims from growing into arcs, so almost no cylinder was found.
  auto context = gl::Context::create();
  DetectorConfig config = stepBudgetConfig(150000);
  const Eigen::Vector3d dims(0.035, 0.10, 0);  // radius, height
  for (bool textured : {false, true}) {
    int found = 0;
    double error_sum = 0;
    for (unsigned seed : {3u, 8u, 11u, 17u, 23u, 31u}) {
      test::PlayObject cylinder =
          makeObject(test::PlayShape::Cylinder, dims, 0.0, 0.0, 0, textured);
      if (textured)
        cylinder.mesh = makeCylinder(0.035f, 0.10f, 48, synth::makeCylinderTexture(seed));
      const GroundDetection g = detectOnGround(*context, {cylinder}, seed, config);
      const Eigen::Vector3d gt = g.scene.objects[0].world_T_object.translation();
      if (const DetectedShape* d = matchingCylinder(g.result, gt, dims)) {
        EXPECT_NO_THROW(d->mesh.validate());
        ++found;
        error_sum += (d->world_T_object.translation() - gt).norm();
      }
    }
    if (!textured) {
      EXPECT_EQ(found, 6);
      EXPECT_LT(error_sum / std::max(1, found), 0.01);
    } else {
      // The lid's printed rings can stand in for the rim (a smaller cylinder, 2-4 cm off).
      EXPECT_GE(found, 3);
    }
  }
}

TEST(Detector, RenderedConesOnTheGroundAreDetectedAndLifted) {
  // One-colour cones, a tall one (r 40, h 100 mm) and a squat one (r 45, h 70 mm), on six
  // playground grounds: the base rim's visible part is one arc of 180-230 deg, the two
  // silhouette generators meet at the apex. They touch the base ellipse tangentially, not at
  // its major axis' ends where a cylinder's sides meet their rims, so the squat cone was found
  // only once its apex junction looked for the ellipse its sides are tangent to (0 of 6
  // before). A cone of facets each in its own grey is not found: every facet border branches
  // the rim's edgel chain, and its pieces form no arc.
  auto context = gl::Context::create();
  const DetectorConfig config = stepBudgetConfig(40000);  // one object on the ground: found early
  for (const Eigen::Vector3d& dims :
       {Eigen::Vector3d(0.04, 0.10, 0), Eigen::Vector3d(0.045, 0.07, 0)}) {
    int found = 0, found_without_apex = 0;
    for (unsigned seed : {3u, 8u, 11u, 17u, 23u, 31u}) {
      test::PlayObject cone = makeObject(test::PlayShape::Cone, dims, 0.0, 0.0, 0, false);
      cone.mesh.texture = cv::Mat(64, 64, CV_8UC3, cv::Scalar(60, 120, 220));  // orange
      cone.mesh.face_textured.assign(cone.mesh.face_textured.size(), true);
      // The cone reported nearest the object, per view (its error checked), and whether one
      // is reported without the apex grouping.
      auto nearestCone = [&](const DetectorConfig& c, double& position, double& size) {
        const GroundDetection g = detectOnGround(*context, {cone}, seed, c);
        const test::PlayObject& truth = g.scene.objects[0];
        position = INFINITY;
        for (const DetectedShape& d : g.result.shapes) {
          const double e =
              (d.world_T_object.translation() - truth.world_T_object.translation()).norm();
          if (d.type != ShapeType::Cone || e >= position) continue;
          EXPECT_NO_THROW(d.mesh.validate());
          position = e;
          size = test::relativeSizeError(d.dimensions, truth);
        }
        return position < 0.02;
      };
      double position = 0, size = 0;
      if (nearestCone(config, position, size)) {
        ++found;
        EXPECT_LT(position, 0.01) << "ground " << seed << " height " << dims.y();
        EXPECT_LT(size, 0.1) << "ground " << seed << " height " << dims.y();
      }
      DetectorConfig without = config;
      without.grouping.apex_cones = false;
      found_without_apex += nearestCone(without, position, size);
    }
    EXPECT_GE(found, 5) << "height " << dims.y();
    if (dims.y() < 0.09) {
      EXPECT_LT(found_without_apex, found);  // the squat cone needs the apex grouping
    }
  }
}

TEST(Detector, ACylinderWhoseSidesFormNoLinesIsFoundFromItsRim) {
  // A label of narrow horizontal stripes: every stripe boundary meets the side silhouette,
  // branching its edgel chain into pieces too short for lines, so no side line joins the top
  // rim. From the rim alone (rim-only cylinder) the height is searched along the silhouette:
  // each stripe boundary is also an ellipse arc below the rim, and the search must neither stop
  // at one (the silhouette runs on below it) nor run on into the ground texture.
  auto context = gl::Context::create();
  const Eigen::Vector3d dims(0.035, 0.10, 0);  // radius, height
  cv::Mat label(512, 512, CV_8UC3, cv::Scalar(200, 200, 200));
  constexpr int kStripes = 16;
  for (int k = 0; k < kStripes; k += 2)
    label(cv::Rect(0, k * 256 / kStripes, 512, 256 / kStripes)).setTo(cv::Scalar(40, 60, 170));
  test::PlayObject cylinder = makeObject(test::PlayShape::Cylinder, dims, 0.0, 0.0, 0, true);
  cylinder.mesh = makeCylinder(0.035f, 0.10f, 48, label);
  double error_sum = 0;
  auto count = [&](bool rim_only, int& from_rim) {
    DetectorConfig config = stepBudgetConfig(150000);
    config.grouping.rim_only_cylinders = rim_only;
    int found = 0;
    from_rim = 0;
    for (unsigned seed : {3u, 8u, 11u, 17u, 23u, 31u}) {
      const GroundDetection g = detectOnGround(*context, {cylinder}, seed, config);
      const Eigen::Vector3d gt = g.scene.objects[0].world_T_object.translation();
      if (const DetectedShape* d = matchingCylinder(g.result, gt, dims)) {
        ++found;
        from_rim += d->image_shape.rim_only;
        error_sum += (d->world_T_object.translation() - gt).norm();
      }
    }
    return found;
  };
  int from_rim_off = 0, from_rim_on = 0;
  const int off = count(false, from_rim_off);
  error_sum = 0;
  const int on = count(true, from_rim_on);
  std::printf(
      "striped cylinder found on 6 grounds: %d without rim-only cylinders, %d with (%d "
      "from the rim alone), mean centre error %.1f mm\n",
      off, on, from_rim_on, 1000 * error_sum / std::max(1, on));
  EXPECT_LE(off, 2);
  EXPECT_EQ(on, 6);
  EXPECT_GE(from_rim_on, 4);
  EXPECT_LT(error_sum / std::max(1, on), 0.01);
}

TEST(Detector, ABoxWithAPrintedBandIsNotCutAtTheBand) {
  // A tall box whose sides are light above and dark below 55% of their height: a two-face
  // hypothesis can close its side at the band, lifting to a box 45% too short standing behind
  // the real one. Its vertical silhouette edges run on below its "ground" corners, so the
  // edge-continuation test rejects it, and where it outranks the full-height box with the same
  // top, that one is reported instead (taller_min_ratio).
  auto context = gl::Context::create();
  const Eigen::Vector3d dims(0.06, 0.06, 0.14);
  // 3x2 atlas (makeBox): cells 0-3 are the sides with image-down = -z, cells 4, 5 top/bottom.
  cv::Mat atlas(256, 384, CV_8UC3, cv::Scalar(215, 215, 215));
  for (int cell = 0; cell < 4; ++cell) {
    const cv::Rect r((cell % 3) * 128, (cell / 3) * 128, 128, 128);
    atlas(cv::Rect(r.x, r.y + 58, r.width, r.height - 58)).setTo(cv::Scalar(70, 60, 150));
  }
  test::PlayObject box = makeObject(test::PlayShape::Cuboid, dims, 0.0, 0.0, 0, true);
  box.mesh = makeBox(dims.cast<float>(), atlas);
  auto height_errors = [&](const DetectorConfig& config, int& near_box,
                           std::vector<unsigned> seeds = {4u, 7u}) {
    std::vector<double> errors;
    near_box = 0;
    for (unsigned seed : seeds) {
      test::PlaygroundSpec spec;
      spec.frames = 1;
      spec.seed = seed;
      auto scene = test::makePlaygroundWith(spec, {box});
      faceCamera(scene, 0.6);
      const cv::Mat image = test::renderPlayground(*context, scene, 0);
      const DetectionResult r =
          Detector(scene.camera, config).detect(image, scene.world_T_camera[0]);
      const Eigen::Vector3d gt = scene.objects[0].world_T_object.translation();
      for (const DetectedShape& d : r.shapes) {
        if (d.type != ShapeType::Cuboid) continue;
        if ((d.world_T_object.translation() - gt).head<2>().norm() > 0.08) continue;
        ++near_box;
        errors.push_back(std::fabs(d.dimensions.z() - dims.z()) / dims.z());
        std::printf("seed %u: cuboid %.3f x %.3f x %.3f m, %lld steps\n", seed, d.dimensions.x(),
                    d.dimensions.y(), d.dimensions.z(), r.search_steps);
      }
    }
    return errors;
  };
  // Machine-independent budget; the wall-clock budget is only a safety cap. 90 000 to 150 000
  // steps give the same detections in every pass, but with three quads per junction this
  // image's search costs 1.8 s (Release) at 100 000 steps, 5.8 s at 120 000 and 32 s at
  // 150 000 (the hypotheses multiply late in the search), so the test stays at 100 000.
  DetectorConfig config = firstShapesConfig(3);
  config.max_search_steps = 100000;
  // Grey edges, on which the band case was found (with the colour supplement the band
  // hypothesis no longer forms here even without the tests below).
  config.primitives.colour_supplement = 0;
  int near_box = 0;
  for (double e : height_errors(config, near_box)) EXPECT_LT(e, 0.15) << "a box cut at the band";
  EXPECT_GE(near_box, 1);
  // Without the test the band hypothesis is found (so the check above is not vacuous). Nor
  // does it win when missing outline edges count only where the image shows contrast (the
  // full box's dark lower half over its dark shadow), so that is off here as well.
  config.max_edge_continuation = 1;
  config.max_single_edge_continuation = 1;
  config.max_closed_side_continuation = 1;
  config.min_outline_contrast = 0;
  int near_without = 0;
  const std::vector<double> without = height_errors(config, near_without);
  EXPECT_TRUE(std::any_of(without.begin(), without.end(), [](double e) { return e > 0.3; }));
  // The taller-explanation rule on its own (continuation tests still off): where the band
  // hypothesis outranks the full side (seed 7), the masked full-height box with the same top
  // is reported instead; without the rule no detection there has the right height.
  auto right_height = [](const std::vector<double>& errors) {
    return std::count_if(errors.begin(), errors.end(), [](double e) { return e < 0.15; });
  };
  EXPECT_GE(right_height(without), 1);
  config.taller_min_support = 2;
  EXPECT_EQ(right_height(height_errors(config, near_without, {7u})), 0);
}

TEST(Detector, AnytimeSessionOnlyGrows) {
  auto context = gl::Context::create();
  test::PlaygroundSpec spec;
  spec.seed = 11;
  spec.frames = 1;
  const auto scene = test::makePlayground(spec);
  const cv::Mat image = test::renderPlayground(*context, scene, 0);
  DetectorConfig cfg;
  const Detector det(scene.camera, cfg);
  auto session = det.start(image, scene.world_T_camera[0]);
  size_t junctions = 0, hypotheses = 0;
  long long steps = 0;
  for (double t : {30.0, 60.0, 120.0}) {
    session.runUntil(t);
    const DetectionResult r = session.result();
    EXPECT_GE(r.search_steps, steps);
    EXPECT_GE(r.junctions, junctions);
    EXPECT_GE(r.hypotheses, hypotheses);
    for (const auto& s : r.shapes) EXPECT_FALSE(s.image_shape.masked);
    steps = r.search_steps, junctions = r.junctions, hypotheses = r.hypotheses;
  }
}

TEST(Detector, RealVispCubeIsDetectedAsAn84mmCuboid) {
  const auto root = test::vispImagesDir();
  if (root.empty()) GTEST_SKIP() << "visp-images-data not installed";
  const cv::Mat image =
      cv::imread((root / "mbt/cube/image0000.pgm").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  const Camera cam = Camera::fromVispXml((root / "mbt/cube.xml").string(), image.cols, image.rows);
  // The table is the plane z = 0 of the cube's frame (the cube spans x in [-84, 0] mm,
  // y and z in [0, 84] mm), so world_T_camera is the inverse of the initial pose.
  const Isometry3d c_T_cube = readVispPos((root / "mbt/cube.0.pos").string());
  const Isometry3d w_T_c = c_T_cube.inverse();
  // The more significant of the first two shapes: the first one formed can be a two-face
  // box among the printed squares on the cube's sides (it ranks below the cube).
  const Detector det(cam, firstShapesConfig(2));
  const DetectionResult r = det.detect(image, w_T_c);
  ASSERT_GE(r.shapes.size(), 1u);
  const DetectedShape& d = r.shapes[0];
  EXPECT_EQ(d.type, ShapeType::Cuboid);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(d.dimensions[k], 0.084, 0.084 * 0.08);  // 8%
  // Centre within 1 cm of the true centre (-42, 42, 42) mm.
  EXPECT_LT((d.world_T_object.translation() - Eigen::Vector3d(-0.042, 0.042, 0.042)).norm(), 0.01);
}

/// Smallest rotation angle between R and Q * Rz(k pi/2) over k: the detector cannot tell a
/// cube's sides apart, so its object frame may be any quarter turn of the true one about z.
double cubeRotationError(const Eigen::Matrix3d& R, const Eigen::Matrix3d& Q) {
  double best = 1e9;
  for (int k = 0; k < 4; ++k)
    best = std::min(
        best,
        rotationDistance(
            Eigen::Quaterniond(R),
            Eigen::Quaterniond(
                Q * Eigen::AngleAxisd(k * M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix())));
  return best;
}

TEST(DetectAndTrack, TracksTheDetectedCubeFromAMovingCamera) {
  auto context = gl::Context::create();
  test::PlaygroundSpec spec;
  spec.frames = 20;
  spec.orbit_deg = 16;         // ~0.8 deg of orbit (about 6 mm of camera travel) per frame
  spec.camera_height_m = 0.4;  // the cube is about 0.57 m away, 75 px wide
  spec.seed = 5;
  const Eigen::Vector3d dims(0.07, 0.07, 0.07);
  test::PlayObject cube = makeObject(test::PlayShape::Cuboid, dims, 0.0, 0.0, 0, true);
  cube.mesh = makeBox(dims.cast<float>(), synth::makeBoxTexture(dims.cast<float>(), 4));
  auto scene = test::makePlaygroundWith(spec, {cube});
  faceCamera(scene, 0.6);
  const Isometry3d& w_T_o = scene.objects[0].world_T_object;

  DetectAndTrackConfig cfg;
  cfg.detector = firstShapeConfig();
  // Re-detect every 10 frames on the ground pose derived from the track: the cube is found
  // again and must not become a second object.
  cfg.detect_every = 10;
  cfg.redetect_budget_ms = 60000;
  cfg.camera_moves = true;
  DetectAndTrack dt(scene.camera, scene.world_T_camera[0], cfg);
  // Errors split into the component along the viewing ray (depth, which an edge tracker
  // observes only through the object's image scale) and the one across it (lateral).
  double max_lateral = 0, max_depth = 0, sum_t = 0, max_r = 0;
  int detections = 0;
  for (int f = 0; f < spec.frames; ++f) {
    const cv::Mat frame = test::renderPlayground(*context, scene, f, 7);
    const DetectAndTrackFrame r = dt.process(frame);
    detections += r.detected;
    ASSERT_EQ(r.estimates.size(), 1u) << "frame " << f;
    if (f == 0) {
      ASSERT_EQ(r.new_ids.size(), 1u);
      EXPECT_EQ(dt.objects()[0].detection.type, ShapeType::Cuboid);
    }
    if (f == 10) {  // the cube is detected again and recognised as the tracked one
      EXPECT_TRUE(r.detected);
      EXPECT_GE(r.detections, 1u);
      EXPECT_TRUE(r.new_ids.empty());
    }
    const Isometry3d truth = scene.world_T_camera[size_t(f)].inverse() * w_T_o;
    const ObjectEstimate& e = r.estimates[0];
    const Eigen::Vector3d err = e.camera_T_object.translation() - truth.translation();
    const Eigen::Vector3d ray = truth.translation().normalized();
    const double depth = std::fabs(err.dot(ray));
    const double lateral = (err - err.dot(ray) * ray).norm();
    const double dr = cubeRotationError(e.camera_T_object.linear(), truth.linear());
    max_lateral = std::max(max_lateral, lateral), max_depth = std::max(max_depth, depth);
    max_r = std::max(max_r, dr), sum_t += err.norm();
    EXPECT_NE(e.state, TrackState::Lost) << "frame " << f;
  }
  EXPECT_EQ(detections, 2);
  EXPECT_EQ(dt.objects().size(), 1u) << "re-detection duplicated the tracked cube";
  // Measured (Release, this seed): lateral max 2.4 mm, depth max 14.9 mm, mean 7.1 mm,
  // rotation max 3.2 deg. The depth jitter is mostly the tracker's own: initialised at the true
  // pose with the true textured mesh it reaches 12 mm on the same frames.
  EXPECT_LT(max_lateral, 0.005);
  EXPECT_LT(sum_t / spec.frames, 0.01);
  EXPECT_LT(max_depth, 0.025);
  EXPECT_LT(max_r * 180 / M_PI, 5.0);
  std::printf(
      "tracked from detection: lateral max %.1f mm, depth max %.1f mm, mean %.1f mm, "
      "rotation max %.2f deg\n",
      1000 * max_lateral, 1000 * max_depth, 1000 * sum_t / spec.frames, max_r * 180 / M_PI);
}

TEST(DetectAndTrack, TracksTheDetectedCylinderFromAMovingCamera) {
  // A textured can of r 35 mm and h 100 mm on its contact shadow: detected (its height read at
  // the colour edge of its base), its label captured as texture at detection, then tracked
  // while the camera orbits and re-detected without becoming a second object. Measured
  // (Release): translation max 5.9 mm, mean 2.1 mm, tilt max 0.8 deg. The view is one the
  // detector gets right: over 24 single-can views (two camera heights, 24 labels) it found 20
  // cans, 19 within 1 cm and 10% (18 before the radius re-read); the misses of size took a
  // printed ring of the cap for the top rim (r 22-29 mm), and a tracker started on such a can
  // follows it 2-5 cm off in depth.
  auto context = gl::Context::create();
  test::PlaygroundSpec spec;
  spec.frames = 20;
  spec.orbit_deg = 16;
  spec.camera_height_m = 0.4;
  spec.seed = 102;
  const Eigen::Vector3d dims(0.035, 0.1, 0);  // radius, height
  test::PlayObject can = makeObject(test::PlayShape::Cylinder, dims, 0.0, 0.0, 0, true);
  can.mesh = makeCylinder(float(dims.x()), float(dims.y()), 48, synth::makeCylinderTexture(2));
  auto scene = test::makePlaygroundWith(spec, {can});
  const Isometry3d& w_T_o = scene.objects[0].world_T_object;

  DetectAndTrackConfig cfg;
  cfg.detector = stepBudgetConfig(150000);
  cfg.detect_every = 10;
  cfg.redetect_budget_ms = 60000;
  cfg.camera_moves = true;
  DetectAndTrack dt(scene.camera, scene.world_T_camera[0], cfg);
  double max_t = 0, sum_t = 0, max_tilt = 0;
  for (int f = 0; f < spec.frames; ++f) {
    const cv::Mat frame = test::renderPlayground(*context, scene, f, 7);
    const DetectAndTrackFrame r = dt.process(frame);
    ASSERT_EQ(r.estimates.size(), 1u) << "frame " << f;
    if (f == 0) {
      ASSERT_EQ(r.new_ids.size(), 1u);
      const DetectedShape& d = dt.objects()[0].detection;
      EXPECT_EQ(d.type, ShapeType::Cylinder);
      EXPECT_NEAR(d.dimensions.x(), dims.x(), 0.1 * dims.x());
      EXPECT_NEAR(d.dimensions.y(), dims.y(), 0.1 * dims.y());
    }
    const Isometry3d truth = scene.world_T_camera[size_t(f)].inverse() * w_T_o;
    const ObjectEstimate& e = r.estimates[0];
    const double t = (e.camera_T_object.translation() - truth.translation()).norm();
    // The axis' tilt (the spin about the axis is the label's business, not checked here).
    const double tilt = std::acos(
        std::clamp(e.camera_T_object.linear().col(2).dot(truth.linear().col(2)), -1.0, 1.0));
    max_t = std::max(max_t, t), sum_t += t, max_tilt = std::max(max_tilt, tilt);
    EXPECT_NE(e.state, TrackState::Lost) << "frame " << f;
  }
  EXPECT_EQ(dt.objects().size(), 1u) << "re-detection duplicated the tracked can";
  EXPECT_LT(sum_t / spec.frames, 0.01);
  EXPECT_LT(max_t, 0.025);
  EXPECT_LT(max_tilt * 180 / M_PI, 5.0);
  std::printf(
      "tracked can from detection: translation max %.1f mm, mean %.1f mm, tilt max %.2f deg\n",
      1000 * max_t, 1000 * sum_t / spec.frames, max_tilt * 180 / M_PI);
}

TEST(DetectAndTrack, BadConfigIsReported) {
  const Camera cam = testCamera();
  const Isometry3d w_T_c = lookAt({-0.4, 0, 0.5}, {0, 0, 0});
  DetectAndTrackConfig bad;
  bad.detect_every = -1;
  EXPECT_THROW(DetectAndTrack(cam, w_T_c, bad), Error);
  bad = {};
  bad.duplicate_fraction = 0;
  EXPECT_THROW(DetectAndTrack(cam, w_T_c, bad), Error);
  Isometry3d nan = w_T_c;
  nan.translation().y() = NAN;
  EXPECT_THROW(DetectAndTrack(cam, nan), Error);
  DetectAndTrack ok(cam, w_T_c);
  EXPECT_THROW(ok.process(cv::Mat()), Error);
  EXPECT_THROW(ok.process(cv::Mat(100, 100, CV_8UC3, cv::Scalar(0, 0, 0))), Error);
}

TEST(Detector, BadInputIsReported) {
  const Camera cam = testCamera();
  const Detector det(cam);
  const Isometry3d w_T_c = lookAt({-0.4, 0, 0.5}, {0, 0, 0});
  EXPECT_THROW(det.detect(cv::Mat(), w_T_c), Error);
  EXPECT_THROW(det.detect(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), w_T_c), Error);
  EXPECT_THROW(det.detect(cv::Mat(480, 640, CV_32F, cv::Scalar(0)), w_T_c), Error);
  Isometry3d nan = w_T_c;
  nan.translation().x() = NAN;
  EXPECT_THROW(det.detect(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), nan), Error);
  DetectorConfig bad;
  bad.budget_ms = -1;
  EXPECT_THROW(Detector(cam, bad), Error);

  const auto dir = test::freshTempDir("detector_bad_input");
  EXPECT_THROW(loadWorldTCamera((dir / "missing.yaml").string()), Error);
  { std::ofstream((dir / "nokey.yaml").string()) << "%YAML:1.0\n---\nfoo: 1\n"; }
  EXPECT_THROW(loadWorldTCamera((dir / "nokey.yaml").string()), Error);
  { std::ofstream((dir / "garbage.yaml").string()) << "\x01\x02 not yaml {{{"; }
  EXPECT_THROW(loadWorldTCamera((dir / "garbage.yaml").string()), Error);
  Isometry3d skew = w_T_c;
  skew.matrix()(0, 1) += 0.3;
  saveWorldTCamera((dir / "skew.yaml").string(), skew);
  EXPECT_THROW(loadWorldTCamera((dir / "skew.yaml").string()), Error);
  Isometry3d below = w_T_c;
  below.translation().z() = -0.3;
  saveWorldTCamera((dir / "below.yaml").string(), below);
  EXPECT_THROW(loadWorldTCamera((dir / "below.yaml").string()), Error);
  saveWorldTCamera((dir / "ok.yaml").string(), w_T_c);
  EXPECT_LT((loadWorldTCamera((dir / "ok.yaml").string()).matrix() - w_T_c.matrix()).norm(), 1e-9);
  try {
    loadWorldTCamera((dir / "nokey.yaml").string());
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nokey.yaml"), std::string::npos);
  }
}

namespace {

/// Top-and-edge hypotheses (face_count 1) that the grouping forms from `lines` alone, with
/// their base points.
std::vector<Eigen::Vector2d> hangingBases(const std::vector<LineSegment>& lines) {
  Primitives prim;
  prim.edges = cv::Mat::zeros(240, 320, CV_8U);
  prim.lines = lines;
  Grouper grouper(prim, 320, 240, GroupingOptions{});
  grouper.run(std::chrono::steady_clock::now() + std::chrono::seconds(10));
  std::vector<Eigen::Vector2d> bases;
  for (const Shape2D& s : grouper.rankedShapes())
    if (s.type == ShapeType::Cuboid && s.face_count == 1) bases.push_back(s.base[0]);
  return bases;
}

bool hasBaseNear(const std::vector<Eigen::Vector2d>& bases, const Eigen::Vector2d& p) {
  return std::any_of(bases.begin(), bases.end(),
                     [&](const Eigen::Vector2d& b) { return (b - p).norm() < 1.5; });
}

LineSegment segment(double ax, double ay, double bx, double by) {
  LineSegment l;
  l.a = {ax, ay};
  l.b = {bx, by};
  return l;
}

}  // namespace

TEST(Detector, TopAndHangingEdgeHypothesesFollowTheVerticalEdge) {
  // A top face seen from above (corners A B C D) and below its front-left corner A a
  // vertical silhouette edge down to the ground at G, in three forms: its own line; a line
  // collinear with the top's left side D-A (the camera's azimuth can line the two up in the
  // image); and split into two collinear pieces where the side's shading changes.
  const Eigen::Vector2d A(100, 120), B(180, 110), C(170, 70), D(95, 75), G(104, 180);
  std::vector<LineSegment> top{
      segment(A.x(), A.y(), B.x(), B.y()), segment(B.x(), B.y(), C.x(), C.y()),
      segment(C.x(), C.y(), D.x(), D.y()), segment(D.x(), D.y(), A.x(), A.y())};
  std::vector<LineSegment> own_line = top;
  own_line.push_back(segment(A.x(), A.y(), G.x(), G.y()));
  EXPECT_TRUE(hasBaseNear(hangingBases(own_line), G));

  std::vector<LineSegment> collinear = top;
  const Eigen::Vector2d G2 = A + (A - D).normalized() * 60;
  collinear.push_back(segment(A.x(), A.y() + 2, G2.x(), G2.y()));
  EXPECT_TRUE(hasBaseNear(hangingBases(collinear), G2));

  std::vector<LineSegment> split = top;
  const Eigen::Vector2d mid = A + 0.45 * (G - A);
  split.push_back(segment(A.x(), A.y(), mid.x(), mid.y()));
  split.push_back(segment(mid.x() + 0.5, mid.y() + 1, G.x(), G.y()));
  EXPECT_TRUE(hasBaseNear(hangingBases(split), G));

  // Starting 8 px below the corner, where the edge detector lost its first edgels to the
  // corner's other edges.
  std::vector<LineSegment> gap = top;
  const Eigen::Vector2d start = A + 8 * (G - A).normalized();
  gap.push_back(segment(start.x(), start.y(), G.x(), G.y()));
  EXPECT_TRUE(hasBaseNear(hangingBases(gap), G));

  // No hanging edge: no such hypothesis.
  EXPECT_TRUE(hangingBases(top).empty());
}

TEST(Detector, ClosureSearchTriesSeveralQuadsPerJunction) {
  // A box side from y = 100 to 200 with a printed band edge at y = 150: its vertical edges are
  // split there and the band's line meets them at both ends, so the same corners close the two
  // half-height quads and the whole side over several line sets.
  const std::vector<LineSegment> lines{
      segment(100, 100, 200, 100),                               // top
      segment(100, 100, 100, 150), segment(100, 150, 100, 200),  // left, split at the band
      segment(200, 100, 200, 150), segment(200, 150, 200, 200),  // right, split at the band
      segment(100, 150, 200, 150),                               // band edge
      segment(100, 200, 200, 200),                               // bottom
  };
  auto quadLineSets = [&](int quads_per_junction) {
    Primitives prim;
    prim.edges = cv::Mat::zeros(240, 320, CV_8U);
    prim.lines = lines;
    GroupingOptions options;
    options.max_quads_per_junction = quads_per_junction;
    Grouper grouper(prim, 320, 240, options);
    grouper.run(std::chrono::steady_clock::now() + std::chrono::seconds(10));
    std::set<std::vector<int>> sets;
    int whole = 0, halves = 0;
    for (const Quad& q : grouper.quads()) {
      std::vector<int> key = q.lines;
      std::sort(key.begin(), key.end());
      sets.insert(key);
      int on_whole = 0;
      for (const Eigen::Vector2d& c : q.corners)
        on_whole += std::abs(c.y() - 100) < 2 || std::abs(c.y() - 200) < 2;
      whole += on_whole == 4;
      halves += on_whole == 2;
    }
    EXPECT_GE(whole, 1) << quads_per_junction << " quads per junction";
    EXPECT_EQ(halves, 2) << quads_per_junction << " quads per junction";
    return sets;
  };
  const auto shortest_only = quadLineSets(1);
  const auto several = quadLineSets(GroupingOptions{}.max_quads_per_junction);
  // Going on past the shortest closure only adds closures.
  EXPECT_TRUE(
      std::includes(several.begin(), several.end(), shortest_only.begin(), shortest_only.end()));
  EXPECT_GT(several.size(), shortest_only.size());
  DetectorConfig config;
  config.grouping.max_quads_per_junction = 0;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.grouping.folded_min_closeness = 1.5;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.min_cuboid_score = -0.1;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.min_round_score = 1.5;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.min_top_edge_score = -1;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.rim_only_orientation_deg = 0;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.rim_only_min_support = 1.2;
  EXPECT_THROW(config.validate(), Error);
  config = DetectorConfig{};
  config.rim_only_reprojection_factor = 0;
  EXPECT_THROW(config.validate(), Error);
}

TEST(Detector, ARunCutByItsDeadlineLosesNoHypothesis) {
  // The line drawing of a cube (top, front-left and front-right faces around the inner vertex
  // C): its faces close within the first search steps and raise cuboid hypotheses.
  const Eigen::Vector2d T0(160, 60), T1(220, 90), C(160, 120), T3(100, 90), L(100, 160),
      R(220, 160), F(160, 190);
  const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> edges{
      {T0, T1}, {T1, C}, {C, T3}, {T3, T0}, {T3, L}, {L, F}, {C, F}, {T1, R}, {R, F}};
  Primitives prim;
  prim.edges = cv::Mat::zeros(240, 320, CV_8U);
  for (const auto& [a, b] : edges) prim.lines.push_back(segment(a.x(), a.y(), b.x(), b.y()));
  using Clock = std::chrono::steady_clock;
  auto shapesOf = [](const Grouper& g) {
    std::vector<std::pair<std::vector<int>, double>> out;
    for (const Shape2D& s : g.rankedShapes()) out.push_back({s.lines, s.significance});
    std::sort(out.begin(), out.end());
    return out;
  };
  int judged = 0;
  auto acceptAll = [&judged](Shape2D&) { return ++judged > 0; };
  Grouper whole(prim, 320, 240, GroupingOptions{}, acceptAll);
  whole.run(Clock::now() + std::chrono::seconds(30));
  const auto reference = shapesOf(whole);
  ASSERT_FALSE(reference.empty());

  // Past its deadline from the start, a run still draws its first steps but judges nothing:
  // the hypotheses those steps raise wait, and the next run judges them before growing on.
  judged = 0;
  Grouper cut(prim, 320, 240, GroupingOptions{}, acceptAll);
  EXPECT_TRUE(cut.run(Clock::now() - std::chrono::seconds(1)));
  EXPECT_GT(cut.steps(), 0);
  EXPECT_EQ(judged, 0);
  EXPECT_TRUE(cut.rankedShapes().empty());
  cut.run(Clock::now() + std::chrono::seconds(30));
  EXPECT_EQ(shapesOf(cut), reference);
}

TEST(Detector, AShapeHiddenBehindANearerOneIsNotReported) {
  const Camera cam = testCamera();
  auto at = [](double x, double y, double z) {
    Isometry3d camera_T_object = Isometry3d::Identity();
    camera_T_object.translation() = Eigen::Vector3d(x, y, z);
    return camera_T_object;
  };
  auto silhouette = [&](const Eigen::Vector3f& size, const Isometry3d& camera_T_object) {
    return Silhouette{imageSilhouette(makeBox(size), camera_T_object, cam),
                      camera_T_object.translation().norm()};
  };
  const Silhouette front = silhouette({0.1f, 0.1f, 0.1f}, at(0, 0, 0.5));
  ASSERT_GE(front.hull.size(), 4u);
  // Behind it, along the same rays: could not have been seen.
  const Silhouette behind = silhouette({0.1f, 0.1f, 0.1f}, at(0.01, 0.01, 0.9));
  EXPECT_TRUE(hiddenBehind(behind, front));
  // In front of it: seen, whatever it covers.
  const Silhouette small_in_front = silhouette({0.04f, 0.04f, 0.04f}, at(0.0, 0.0, 0.3));
  EXPECT_FALSE(hiddenBehind(small_in_front, front));
  // Behind it but mostly beside it in the image.
  const Silhouette beside = silhouette({0.1f, 0.1f, 0.1f}, at(0.15, 0.0, 0.7));
  EXPECT_FALSE(hiddenBehind(beside, front));
  EXPECT_FALSE(hiddenBehind(behind, behind));  // nothing nearer
}

TEST(Detector, ARimCutByShadingStripesIsStillAnArc) {
  // The top of a plain faceted cylinder seen from above: a bright lid (an ellipse) over a side
  // whose facets are shaded in alternating stripes that run up to the rim. The stripes' edges
  // break the rim's edgel chain into short pieces; its upper half must still become arcs
  // (before, the direct ellipse fit of the first two or three short pieces was too poorly
  // conditioned to accept them, and no rim of such a cylinder was ever grouped).
  cv::Mat image(240, 320, CV_8UC3, cv::Scalar(70, 70, 70));
  const cv::Point centre(160, 90);
  const cv::Size axes(44, 26);
  for (int x = centre.x - axes.width, k = 0; x < centre.x + axes.width; x += 6, ++k)
    cv::rectangle(image, cv::Rect(x, centre.y, 6, 110), cv::Scalar::all(k % 2 ? 120 : 150),
                  cv::FILLED);
  cv::ellipse(image, centre, axes, 0, 0, 360, cv::Scalar::all(225), cv::FILLED, cv::LINE_AA);
  const Primitives prim = extractPrimitives(image);
  // Share of the rim's upper half (every 5 deg) within 2 px of an arc point.
  int covered = 0, samples = 0;
  for (int deg = 185; deg <= 355; deg += 5, ++samples) {
    const double t = deg * kPi / 180;
    const Eigen::Vector2d p(centre.x + axes.width * std::cos(t),
                            centre.y + axes.height * std::sin(t));
    bool near = false;
    for (const Arc& arc : prim.arcs)
      for (const Eigen::Vector2d& q : arc.points) near = near || (q - p).norm() < 2.0;
    covered += near;
  }
  EXPECT_GE(covered, 0.8 * samples)
      << covered << " of " << samples << ", " << prim.arcs.size() << " arcs";
}

TEST(Detector, ColourEdgesSeparateEqualLuminances) {
  // A grey square on a green ground of the same luminance (Y = 113): no grey-level edge, but a
  // strong one in the red and blue channels.
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar(60, 150, 60));
  image(cv::Rect(50, 30, 60, 60)).setTo(cv::Scalar(113, 113, 113));
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  ASSERT_LE(std::abs(int(grey.at<uint8_t>(10, 10)) - int(grey.at<uint8_t>(60, 80))), 1);
  PrimitiveOptions options;
  options.colour_edges = false;
  options.colour_supplement = 0;
  EXPECT_TRUE(extractPrimitives(image, options).lines.empty());
  // The strongest channel everywhere, and (the default) grey edges supplemented by colour.
  PrimitiveOptions supplemented;
  ASSERT_GT(supplemented.colour_supplement, 0);
  options.colour_edges = true;
  for (const PrimitiveOptions& o : {options, supplemented}) {
    const Primitives colour = extractPrimitives(image, o);
    EXPECT_GE(colour.lines.size(), 4u);
    for (const LineSegment& l : colour.lines) {
      // Every line lies on the square's border.
      const Eigen::Vector2d m = (l.a + l.b) / 2;
      const double to_border = std::min({std::fabs(m.x() - 49.5), std::fabs(m.x() - 109.5),
                                         std::fabs(m.y() - 29.5), std::fabs(m.y() - 89.5)});
      EXPECT_LT(to_border, 2.0);
    }
  }
}

TEST(Detector, ColourSupplementAddsNoLinesWhereGreyShowsTheEdge) {
  // Print whose colours differ in luminance too: the supplement keeps the grey gradients there
  // and the grey image's thresholds, so it finds the same lines as grey alone (colour_edges,
  // the strongest channel everywhere, is what tripled the lines on textured boxes).
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar(40, 40, 200));
  image(cv::Rect(50, 30, 60, 60)).setTo(cv::Scalar(200, 220, 60));
  image(cv::Rect(65, 45, 30, 30)).setTo(cv::Scalar(20, 90, 20));
  PrimitiveOptions grey;
  grey.colour_supplement = 0;
  const PrimitiveOptions supplemented;
  EXPECT_EQ(extractPrimitives(image, supplemented).lines.size(),
            extractPrimitives(image, grey).lines.size());
  const Primitives a = extractPrimitives(image, supplemented), b = extractPrimitives(image, grey);
  EXPECT_EQ(cv::countNonZero(a.edges != b.edges), 0);
}
