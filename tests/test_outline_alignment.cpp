// Outline alignment of a recognised pose: a box pose off in tilt and depth, held only by noisy
// keypoints on its faces, is pulled back onto the box's outline in a cluttered image; a correct
// pose stays where it is.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "blort/core/error.h"
#include "blort/recognizer/features.h"
#include "blort/recognizer/outline_alignment.h"
#include "support/test_util.h"

namespace blort {
namespace {

constexpr double kDeg = M_PI / 180;

/// A grey image of the mesh at camera_T_object over blurred random clutter: each front-facing
/// triangle filled with a shade from its normal (so creases show as well as the outline), plus
/// sensor noise of sigma 3 grey levels.
cv::Mat renderScene(const Mesh& mesh, const Camera& camera, const Isometry3d& camera_T_object,
                    unsigned seed) {
  cv::RNG rng(seed);
  cv::Mat clutter(camera.height(), camera.width(), CV_8U);
  rng.fill(clutter, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(clutter, clutter, cv::Size(), 4.0);
  cv::normalize(clutter, clutter, 40, 200, cv::NORM_MINMAX);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3d n = camera_T_object.linear() * mesh.triangleNormal(t).cast<double>();
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d a = camera_T_object * mesh.vertices[tri[0]].cast<double>();
    if (n.dot(a) >= 0) continue;  // back face
    cv::Point corners[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector2d p =
          camera.project(camera_T_object * mesh.vertices[tri[k]].cast<double>());
      corners[k] = cv::Point(static_cast<int>(std::lround(p.x() * 16)),
                             static_cast<int>(std::lround(p.y() * 16)));
    }
    const double shade = 60 + 150 * std::abs(n.normalized().z());
    cv::fillConvexPoly(clutter, corners, 3, cv::Scalar(shade), cv::LINE_AA, 4);
  }
  cv::Mat noisy;
  clutter.convertTo(noisy, CV_32F);
  cv::Mat noise(noisy.size(), CV_32F);
  rng.fill(noise, cv::RNG::NORMAL, 0, 3);
  noisy += noise;
  noisy.convertTo(clutter, CV_8U);
  return clutter;
}

/// Points on the faces of the box that camera_T_object sees, observed with pixel noise.
std::vector<AnchorPoint> visibleAnchors(const Mesh& mesh, const Camera& camera,
                                        const Isometry3d& camera_T_object, int count,
                                        double noise_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, noise_px);
  std::vector<AnchorPoint> anchors;
  while (static_cast<int>(anchors.size()) < count) {
    const size_t t = std::uniform_int_distribution<size_t>(0, mesh.triangles.size() - 1)(rng);
    const auto& tri = mesh.triangles[t];
    double s = u(rng), r = u(rng);
    if (s + r > 1) s = 1 - s, r = 1 - r;
    const Eigen::Vector3d X =
        (mesh.vertices[tri[0]] + s * (mesh.vertices[tri[1]] - mesh.vertices[tri[0]]) +
         r * (mesh.vertices[tri[2]] - mesh.vertices[tri[0]]))
            .cast<double>();
    const Eigen::Vector3d n = camera_T_object.linear() * mesh.triangleNormal(t).cast<double>();
    const Eigen::Vector3d q = camera_T_object * X;
    if (n.dot(q.normalized()) > -0.3) continue;  // keypoints come from faces seen frontally
    anchors.push_back({camera.project(q) + Eigen::Vector2d(noise(rng), noise(rng)), X});
  }
  return anchors;
}

/// The start pose turned by angle about an image-plane axis through the object's centre and
/// moved in depth.
Isometry3d perturbed(const Isometry3d& camera_T_object, const Eigen::Vector3d& axis, double angle,
                     double depth_m) {
  const Eigen::Vector3d c = camera_T_object.translation();
  Isometry3d D = Isometry3d::Identity();
  D.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  D.translation() = c - D.linear() * c + Eigen::Vector3d(0, 0, depth_m);
  return D * camera_T_object;
}

struct Case {
  Isometry3d truth;
  Eigen::Vector3d axis;
};

TEST(OutlineAlignment, PullsATiltedAndMisplacedPoseOntoTheOutline) {
  const Camera camera = test::vgaCamera();
  const Mesh box = makeBox(Eigen::Vector3f(0.12f, 0.08f, 0.05f));
  const std::vector<Case> cases = {
      // Nearly frontal: the front face alone carries the keypoints.
      {makeTransformThetaU(Eigen::Vector3d(0.02, -0.01, 0.5), Eigen::Vector3d(0.05, 0.08, 0.02)),
       Eigen::Vector3d(1, 0.3, 0)},
      // Three faces in view.
      {makeTransformThetaU(Eigen::Vector3d(-0.03, 0.02, 0.45), Eigen::Vector3d(0.5, -0.6, 0.2)),
       Eigen::Vector3d(0.2, 1, 0)},
  };
  OutlineAlignmentConfig config;
  const OutlineAligner aligner(camera, box, config);
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE("case " + std::to_string(i));
    const Isometry3d& truth = cases[i].truth;
    const cv::Mat edgels = orientedEdgels(renderScene(box, camera, truth, 11 + i));
    const auto anchors = visibleAnchors(box, camera, truth, 25, 1.0, 5 + i);
    const Isometry3d start = perturbed(truth, cases[i].axis, 8 * kDeg, 0.012);
    ASSERT_GT(rotationDistance(start, truth), 7.9 * kDeg);
    const OutlineAligner::Result r = aligner.align(edgels, start, anchors);
    EXPECT_LT(r.cost, r.start_cost);
    EXPECT_GT(r.outline_samples, 50);
    EXPECT_LT(r.outline_rms_px, 1.5);
    EXPECT_LT((r.camera_T_object.translation() - truth.translation()).norm(), 0.003);
    EXPECT_LT(rotationDistance(r.camera_T_object, truth), 1.5 * kDeg);
  }
}

TEST(OutlineAlignment, LeavesACorrectPoseInPlace) {
  const Camera camera = test::vgaCamera();
  const Mesh box = makeBox(Eigen::Vector3f(0.12f, 0.08f, 0.05f));
  const Isometry3d truth =
      makeTransformThetaU(Eigen::Vector3d(0.01, 0.02, 0.55), Eigen::Vector3d(-0.4, 0.5, 0.1));
  const cv::Mat edgels = orientedEdgels(renderScene(box, camera, truth, 3));
  const OutlineAligner aligner(camera, box, OutlineAlignmentConfig{});
  const auto r = aligner.align(edgels, truth, visibleAnchors(box, camera, truth, 25, 1.0, 9));
  EXPECT_LE(r.cost, r.start_cost);
  EXPECT_LT((r.camera_T_object.translation() - truth.translation()).norm(), 0.0015);
  EXPECT_LT(rotationDistance(r.camera_T_object, truth), 0.7 * kDeg);
}

TEST(OutlineAlignment, RejectsBadInput) {
  const Camera camera = test::vgaCamera();
  const Mesh box = makeBox(Eigen::Vector3f(0.1f, 0.1f, 0.1f));
  const OutlineAligner aligner(camera, box, OutlineAlignmentConfig{});
  const Isometry3d pose =
      makeTransformThetaU(Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_THROW(aligner.align(cv::Mat::zeros(10, 10, CV_8U), pose, {}), Error);
  Isometry3d nan_pose = pose;
  nan_pose.translation().x() = std::nan("");
  EXPECT_THROW(aligner.align(cv::Mat::zeros(480, 640, CV_8U), nan_pose, {}), Error);
  OutlineAlignmentConfig bad;
  bad.truncation_px = 0;
  EXPECT_THROW(OutlineAligner(camera, box, bad), Error);
}

}  // namespace
}  // namespace blort
