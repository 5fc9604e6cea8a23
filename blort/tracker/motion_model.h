#pragma once
// Motion models: how an object's particles move from one frame to the next before the filter
// looks at the new frame (the prediction step of the particle filter).
#include <memory>
#include <string>

#include "blort/core/se3.h"

namespace blort {

/// What a motion model may know about one object when a new frame arrives.
struct MotionHistory {
  int object = -1;  ///< tracker object id
  long frame = 0;   ///< index of the frame about to be tracked (0-based)
  Isometry3d camera_T_object = Isometry3d::Identity();           ///< last estimate
  Isometry3d previous_camera_T_object = Isometry3d::Identity();  ///< the one before
  bool has_previous = false;  ///< previous_camera_T_object is valid (two tracked frames)
  bool lost = false;          ///< the object's state is LOST
  Eigen::Vector3d object_centre =
      Eigen::Vector3d::Zero();  ///< bounding-sphere centre, object frame
};

/// Predicts an object's motion over one frame as a rigid motion of the camera frame
/// (camera_T_object_next ~= delta * camera_T_object); the filter applies it to every particle
/// and to the representative pose, then adds its own noise. External predictors (learned push
/// prediction, a physics simulation) implement this and are set with Tracker::setMotionModel.
class MotionModel {
 public:
  virtual ~MotionModel() = default;
  virtual std::string name() const = 0;
  /// The predicted motion delta; identity means "static". Must return a valid rigid transform
  /// (the tracker rejects NaN or non-orthonormal results with blort::Error).
  virtual Isometry3d predict(const MotionHistory& history) = 0;
};

/// The paper's zero-order model: the object stays where it was (particle noise does the rest).
class StaticMotion : public MotionModel {
 public:
  std::string name() const override { return "static"; }
  Isometry3d predict(const MotionHistory&) override { return Isometry3d::Identity(); }
};

/// First-order model: the last inter-frame motion (rotation about the object's centre and
/// motion of the centre, in the camera frame), damped by `damping` in [0, 1].
class ConstantVelocityMotion : public MotionModel {
 public:
  explicit ConstantVelocityMotion(double damping);
  std::string name() const override { return "constant-velocity"; }
  Isometry3d predict(const MotionHistory& history) override;

 private:
  double damping_;
};

/// The built-in model a config names ("static" | "constant-velocity"); throws blort::Error
/// for other names.
std::unique_ptr<MotionModel> makeMotionModel(const std::string& name, double damping);

}  // namespace blort
