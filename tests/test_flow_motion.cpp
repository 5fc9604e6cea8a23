// Optical-flow motion measurement (blort/tracker/flow_motion.h) on rendered frames with known
// motion: accuracy, robustness to a static occluder, and refusal where the flow says nothing.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/core/pose_metrics.h"
#include "blort/gl/context.h"
#include "blort/synth/sequence.h"
#include "blort/tracker/flow_motion.h"

using namespace blort;

namespace {

constexpr double kDeg = M_PI / 180;

/// camera_T_object turned by `angle_deg` about `axis` (camera frame) through the object's
/// centre and moved by `shift_m`.
Isometry3d moved(const Isometry3d& camera_T_object, const Mesh& mesh, const Eigen::Vector3d& axis,
                 double angle_deg, const Eigen::Vector3d& shift_m) {
  const Eigen::Vector3d centre = camera_T_object * mesh.boundingCenter().cast<double>();
  Isometry3d turn = Isometry3d::Identity();
  turn.linear() = Eigen::AngleAxisd(angle_deg * kDeg, axis.normalized()).toRotationMatrix();
  turn.translation() = centre - turn.linear() * centre + shift_m;
  return orthonormalized(turn * camera_T_object);
}

struct FramePair {
  cv::Mat previous, current;
};

/// Frames 0 and 1 of a generated sequence (cluttered, panning background) at two given poses.
FramePair renderPair(const Mesh& mesh, const synth::SequenceSpec& spec, const Isometry3d& a,
                     const Isometry3d& b) {
  auto context = gl::Context::create();
  synth::SequenceRenderer renderer(*context, mesh, spec);
  FramePair pair;
  pair.previous = renderer.renderFrame(0, a);
  pair.current = renderer.renderFrame(1, b);
  return pair;
}

Isometry3d startPose(double distance_m) {
  Isometry3d camera_T_object = Isometry3d::Identity();
  camera_T_object.linear() = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(-0.6, Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  camera_T_object.translation() = Eigen::Vector3d(0.01, -0.005, distance_m);
  return camera_T_object;
}

struct Case {
  Eigen::Vector3d axis;
  double angle_deg;
  Eigen::Vector3d shift_m;
};

// Motions of the size blort_eval's sequences have between two frames, bursts included.
const Case kCases[] = {
    {{0, 1, 0}, 3.0, {0.004, 0, 0}},
    {{1, 0, 0.3}, -4.0, {0, 0.005, 0.006}},
    {{0.2, 0.5, 1}, 6.0, {-0.008, 0.004, 0}},
    {{1, 1, 0}, 7.5, {0.01, -0.01, -0.01}},
};

}  // namespace

TEST(FlowMotion, MeasuresTheMotionOfATexturedBoxBetweenTwoFrames) {
  const Eigen::Vector3f extents(0.09f, 0.06f, 0.04f);
  const Mesh box = makeBox(extents, synth::makeBoxTexture(extents, 7));
  synth::SequenceSpec spec;
  const FlowMotion flow(box, spec.camera(), FlowConfig{});
  for (const Case& c : kCases) {
    const Isometry3d a = startPose(0.5);
    const Isometry3d b = moved(a, box, c.axis, c.angle_deg, c.shift_m);
    const FramePair frames = renderPair(box, spec, a, b);
    FlowMotion measuring = flow;
    // Predicted: no motion at all (the static model), so everything is the flow's.
    const auto measured = measuring.measure(makeFlowFrame(frames.previous, FlowConfig{}),
                                            makeFlowFrame(frames.current, FlowConfig{}), a, a);
    ASSERT_TRUE(measured.has_value()) << "motion " << c.angle_deg << " deg";
    const PoseError before = poseError(a, b), after = poseError(*measured, b);
    std::printf("motion %.1f deg %.1f mm -> error %.2f mm %.2f deg, %d inliers\n",
                before.rotation_rad / kDeg, 1000 * before.translation_m, 1000 * after.translation_m,
                after.rotation_rad / kDeg, measuring.lastInliers());
    EXPECT_GE(measuring.lastInliers(), 20);
    // The prior (1 deg, 0.1 radius per axis around "no motion") keeps a little of the start.
    EXPECT_LT(after.translation_m, 0.25 * before.translation_m + 0.001);
    EXPECT_LT(after.rotation_rad, 0.25 * before.rotation_rad + 0.3 * kDeg);
  }
}

TEST(FlowMotion, AStaticOccluderOverPartOfTheObjectIsAnOutlier) {
  const Eigen::Vector3f extents(0.09f, 0.06f, 0.04f);
  const Mesh box = makeBox(extents, synth::makeBoxTexture(extents, 3));
  synth::SequenceSpec spec;
  const Isometry3d a = startPose(0.45);
  const Isometry3d b = moved(a, box, {0, 1, 0.2}, 4.0, {0.006, 0.002, 0});
  FramePair frames = renderPair(box, spec, a, b);
  // A textured card held still in front of the box's left quarter in both frames.
  const Eigen::Vector2d centre = spec.camera().project(a * box.boundingCenter().cast<double>());
  const cv::Rect card(int(centre.x()) - 75, int(centre.y()) - 70, 40, 140);
  cv::Mat pattern(card.size(), CV_8UC3);
  cv::randu(pattern, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(pattern, pattern, cv::Size(9, 9), 3.0);
  pattern.copyTo(frames.previous(card));
  pattern.copyTo(frames.current(card));
  FlowMotion flow(box, spec.camera(), FlowConfig{});
  const auto measured = flow.measure(makeFlowFrame(frames.previous, FlowConfig{}),
                                     makeFlowFrame(frames.current, FlowConfig{}), a, a);
  ASSERT_TRUE(measured.has_value());
  const PoseError before = poseError(a, b), after = poseError(*measured, b);
  EXPECT_LT(after.translation_m, 0.3 * before.translation_m + 0.001);
  EXPECT_LT(after.rotation_rad, 0.3 * before.rotation_rad + 0.3 * kDeg);
}

TEST(FlowMotion, AnObjectWithoutTextureGivesNoMeasurement) {
  const Eigen::Vector3f extents(0.09f, 0.06f, 0.04f);
  const Mesh plain = makeBox(extents, cv::Mat(256, 384, CV_8UC3, cv::Scalar(90, 140, 170)));
  synth::SequenceSpec spec;
  spec.background_pan_px_per_frame = 0;
  const Isometry3d a = startPose(0.5);
  const Isometry3d b = moved(a, plain, {0, 1, 0}, 3.0, {0.004, 0, 0});
  const FramePair frames = renderPair(plain, spec, a, b);
  FlowMotion flow(plain, spec.camera(), FlowConfig{});
  // Uniform faces have no corners of their own; the few at the box's vertices are too close to
  // the outline (their windows would see the background). No measurement rather than a guess:
  // the tracker then predicts with its motion model.
  EXPECT_FALSE(flow.measure(makeFlowFrame(frames.previous, FlowConfig{}),
                            makeFlowFrame(frames.current, FlowConfig{}), a, a)
                   .has_value());
}

TEST(FlowMotion, BadInputIsRefusedOrGivesNoMeasurement) {
  const Mesh box = makeBox(Eigen::Vector3f(0.05f, 0.05f, 0.05f));
  synth::SequenceSpec spec;
  FlowConfig bad;
  bad.min_inliers = 2;
  EXPECT_THROW(FlowMotion(box, spec.camera(), bad), Error);
  bad = FlowConfig{};
  bad.prior_rotation_deg = 0;
  EXPECT_THROW(FlowMotion(box, spec.camera(), bad), Error);
  EXPECT_THROW(makeFlowFrame(cv::Mat(10, 10, CV_32FC1), FlowConfig{}), Error);

  FlowMotion flow(box, spec.camera(), FlowConfig{});
  const cv::Mat grey(480, 640, CV_8UC1, cv::Scalar(128));
  const FlowFrame frame = makeFlowFrame(grey, FlowConfig{});
  Isometry3d behind = Isometry3d::Identity();
  behind.translation() = Eigen::Vector3d(0, 0, -0.5);
  EXPECT_FALSE(flow.measure(frame, frame, behind, behind).has_value());
  EXPECT_FALSE(flow.measure(FlowFrame{}, frame, startPose(0.5), startPose(0.5)).has_value());
  const FlowFrame small = makeFlowFrame(cv::Mat(240, 320, CV_8UC1, cv::Scalar(128)), FlowConfig{});
  EXPECT_FALSE(flow.measure(small, frame, startPose(0.5), startPose(0.5)).has_value());
}
