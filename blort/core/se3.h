#pragma once
// SE(3) / SO(3) / quaternion math: the single home of rigid-motion maths in blort.
//
// Conventions: a transform named a_T_b maps points in frame b into frame a (x_a = a_T_b * x_b).
// Twists are ordered [omega; v] (rotation first, radians; translation in metres).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace blort {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Isometry3d = Eigen::Isometry3d;

/// Rodrigues exponential: axis-angle vector (radians) -> rotation matrix.
Eigen::Matrix3d so3Exp(const Eigen::Vector3d& omega);
/// Inverse of so3Exp; returns the axis-angle vector with angle in [0, pi].
Eigen::Vector3d so3Log(const Eigen::Matrix3d& rotation);
/// Skew-symmetric (cross-product) matrix of v.
Eigen::Matrix3d skew(const Eigen::Vector3d& v);

/// Exponential map of se(3): twist [omega; v] -> rigid transform.
Isometry3d se3Exp(const Vector6d& twist);
/// Logarithm of SE(3), inverse of se3Exp.
Vector6d se3Log(const Isometry3d& transform);

/// Angle in radians of the relative rotation between a and b.
double rotationDistance(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);
double rotationDistance(const Isometry3d& a, const Isometry3d& b);

/// Weighted rotation mean: the principal eigenvector of sum w_i q_i q_i^T (Markley et al.).
/// It is sign-invariant (q and -q are the same rotation). Weights need not be normalised
/// but must be non-negative with a positive sum.
Eigen::Quaterniond meanRotation(const std::vector<Eigen::Quaterniond>& rotations,
                                const std::vector<double>& weights);

/// Weighted mean rigid transform: weighted arithmetic mean of translations and meanRotation.
Isometry3d meanTransform(const std::vector<Isometry3d>& transforms,
                         const std::vector<double>& weights);

/// Builds a transform from translation (metres) and quaternion (any norm > 0; normalised here).
Isometry3d makeTransform(const Eigen::Vector3d& translation, const Eigen::Quaterniond& rotation);
/// Builds a transform from a translation and an axis-angle theta*u vector (ViSP's .pos format).
Isometry3d makeTransformThetaU(const Eigen::Vector3d& translation, const Eigen::Vector3d& theta_u);

/// True when every coefficient is finite and the rotation part is orthonormal (tol 1e-6).
bool isValidTransform(const Isometry3d& transform);

/// Re-orthonormalises the rotation of a transform that accumulated round-off.
Isometry3d orthonormalized(const Isometry3d& transform);

}  // namespace blort
