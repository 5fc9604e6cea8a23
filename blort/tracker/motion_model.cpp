#include "blort/tracker/motion_model.h"

#include "blort/core/error.h"

namespace blort {

ConstantVelocityMotion::ConstantVelocityMotion(double damping) : damping_(damping) {
  if (!(damping >= 0 && damping <= 1))
    throw Error("constant-velocity motion: damping must be in [0,1]");
}

Isometry3d ConstantVelocityMotion::predict(const MotionHistory& history) {
  // After a loss the last "motion" is the jump that caused it: do not extrapolate it.
  if (!history.has_previous || history.lost) return Isometry3d::Identity();
  const Eigen::Vector3d c1 = history.camera_T_object * history.object_centre;
  const Eigen::Vector3d c0 = history.previous_camera_T_object * history.object_centre;
  const Eigen::Matrix3d R =
      history.camera_T_object.linear() * history.previous_camera_T_object.linear().transpose();
  Isometry3d delta = Isometry3d::Identity();
  delta.linear() = so3Exp(damping_ * so3Log(R));
  // Rotate about the current centre, then move the centre on by the damped velocity.
  delta.translation() = c1 - delta.linear() * c1 + damping_ * (c1 - c0);
  return delta;
}

std::unique_ptr<MotionModel> makeMotionModel(const std::string& name, double damping) {
  if (name == "static") return std::make_unique<StaticMotion>();
  if (name == "constant-velocity") return std::make_unique<ConstantVelocityMotion>(damping);
  throw Error("unknown motion model '" + name + "' (static | constant-velocity)");
}

}  // namespace blort
