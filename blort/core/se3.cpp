#include "blort/core/se3.h"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "blort/core/error.h"

namespace blort {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

Eigen::Matrix3d so3Exp(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  if (theta < 1e-12) return Eigen::Matrix3d::Identity() + skew(omega);
  return Eigen::AngleAxisd(theta, omega / theta).toRotationMatrix();
}

Eigen::Vector3d so3Log(const Eigen::Matrix3d& rotation) {
  // Through the quaternion: numerically stable near 0 and near pi, unlike acos of the trace.
  Eigen::Quaterniond q(rotation);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double s = q.vec().norm();
  if (s < 1e-12) return 2.0 * q.vec();  // first order: theta*u ~ 2*vec
  const double theta = 2.0 * std::atan2(s, q.w());
  return q.vec() * (theta / s);
}

namespace {
// Left Jacobian of SO(3) and its inverse, used by the se(3) exp/log.
Eigen::Matrix3d leftJacobian(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  const Eigen::Matrix3d w = skew(omega);
  if (theta < 1e-6) return Eigen::Matrix3d::Identity() + 0.5 * w + w * w / 6.0;
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() + (1 - std::cos(theta)) / t2 * w +
         (theta - std::sin(theta)) / (t2 * theta) * w * w;
}

Eigen::Matrix3d leftJacobianInverse(const Eigen::Vector3d& omega) {
  const double theta = omega.norm();
  const Eigen::Matrix3d w = skew(omega);
  if (theta < 1e-6) return Eigen::Matrix3d::Identity() - 0.5 * w + w * w / 12.0;
  const double half = 0.5 * theta;
  const double coeff = (1.0 - half * std::cos(half) / std::sin(half)) / (theta * theta);
  return Eigen::Matrix3d::Identity() - 0.5 * w + coeff * w * w;
}
}  // namespace

Isometry3d se3Exp(const Vector6d& twist) {
  const Eigen::Vector3d omega = twist.head<3>();
  Isometry3d t = Isometry3d::Identity();
  t.linear() = so3Exp(omega);
  t.translation() = leftJacobian(omega) * twist.tail<3>();
  return t;
}

Vector6d se3Log(const Isometry3d& transform) {
  Vector6d twist;
  const Eigen::Vector3d omega = so3Log(transform.linear());
  twist.head<3>() = omega;
  twist.tail<3>() = leftJacobianInverse(omega) * transform.translation();
  return twist;
}

double rotationDistance(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const double d = std::abs(a.normalized().dot(b.normalized()));
  return 2.0 * std::acos(std::min(1.0, d));
}

double rotationDistance(const Isometry3d& a, const Isometry3d& b) {
  return so3Log(a.linear().transpose() * b.linear()).norm();
}

Eigen::Quaterniond meanRotation(const std::vector<Eigen::Quaterniond>& rotations,
                                const std::vector<double>& weights) {
  if (rotations.empty() || rotations.size() != weights.size())
    throw Error("meanRotation: need as many weights as rotations, and at least one");
  Eigen::Matrix4d accumulator = Eigen::Matrix4d::Zero();
  double weight_sum = 0;
  for (size_t i = 0; i < rotations.size(); ++i) {
    if (!(weights[i] >= 0)) throw Error("meanRotation: weights must be non-negative");
    const Eigen::Vector4d q = rotations[i].normalized().coeffs();
    accumulator += weights[i] * q * q.transpose();
    weight_sum += weights[i];
  }
  if (!(weight_sum > 0)) throw Error("meanRotation: weights sum to zero");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(accumulator);
  const Eigen::Vector4d principal = solver.eigenvectors().col(3);  // largest eigenvalue
  Eigen::Quaterniond mean(principal(3), principal(0), principal(1), principal(2));
  // Deterministic sign: same hemisphere as the heaviest input.
  const size_t heaviest = std::max_element(weights.begin(), weights.end()) - weights.begin();
  if (mean.dot(rotations[heaviest]) < 0) mean.coeffs() = -mean.coeffs();
  return mean.normalized();
}

Isometry3d meanTransform(const std::vector<Isometry3d>& transforms,
                         const std::vector<double>& weights) {
  if (transforms.empty() || transforms.size() != weights.size())
    throw Error("meanTransform: need as many weights as transforms, and at least one");
  std::vector<Eigen::Quaterniond> rotations;
  rotations.reserve(transforms.size());
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double weight_sum = 0;
  for (size_t i = 0; i < transforms.size(); ++i) {
    rotations.emplace_back(transforms[i].linear());
    translation += weights[i] * transforms[i].translation();
    weight_sum += weights[i];
  }
  if (!(weight_sum > 0)) throw Error("meanTransform: weights sum to zero");
  return makeTransform(translation / weight_sum, meanRotation(rotations, weights));
}

Isometry3d makeTransform(const Eigen::Vector3d& translation, const Eigen::Quaterniond& rotation) {
  if (!(rotation.norm() > 1e-12)) throw Error("makeTransform: zero-length quaternion");
  Isometry3d t = Isometry3d::Identity();
  t.linear() = rotation.normalized().toRotationMatrix();
  t.translation() = translation;
  return t;
}

Isometry3d makeTransformThetaU(const Eigen::Vector3d& translation, const Eigen::Vector3d& theta_u) {
  Isometry3d t = Isometry3d::Identity();
  t.linear() = so3Exp(theta_u);
  t.translation() = translation;
  return t;
}

bool isValidTransform(const Isometry3d& transform) {
  if (!transform.matrix().allFinite()) return false;
  const Eigen::Matrix3d r = transform.linear();
  return (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-6 && r.determinant() > 0;
}

Isometry3d orthonormalized(const Isometry3d& transform) {
  Isometry3d t = transform;
  t.linear() = Eigen::Quaterniond(transform.linear()).normalized().toRotationMatrix();
  return t;
}

}  // namespace blort
