// Property tests for the SE(3)/quaternion maths in blort/core/se3.h.
#include <gtest/gtest.h>

#include <random>

#include "blort/core/error.h"
#include "blort/core/se3.h"

using namespace blort;

namespace {
Vector6d randomTwist(std::mt19937& rng, double max_angle) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Vector3d axis(u(rng), u(rng), u(rng));
  axis.normalize();
  Vector6d twist;
  twist.head<3>() = axis * max_angle * std::abs(u(rng));
  twist.tail<3>() = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return twist;
}
}  // namespace

TEST(Se3, ExpLogRoundTrip) {
  std::mt19937 rng(1);
  for (int i = 0; i < 2000; ++i) {
    // Angles up to just below pi, plus tiny ones near the small-angle branch.
    const double max_angle = (i % 4 == 0) ? 1e-7 : 3.1;
    const Vector6d twist = randomTwist(rng, max_angle);
    const Vector6d back = se3Log(se3Exp(twist));
    EXPECT_LT((back - twist).norm(), 1e-8) << "twist " << twist.transpose();
  }
}

TEST(Se3, LogExpRoundTripOnTransforms) {
  std::mt19937 rng(2);
  for (int i = 0; i < 500; ++i) {
    const Isometry3d t = se3Exp(randomTwist(rng, 3.0));
    const Isometry3d back = se3Exp(se3Log(t));
    EXPECT_LT((back.matrix() - t.matrix()).norm(), 1e-9);
  }
}

TEST(Se3, So3LogNearPi) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  for (double angle : {M_PI - 1e-3, M_PI - 1e-6}) {
    const Eigen::Vector3d w = so3Log(so3Exp(axis * angle));
    EXPECT_NEAR(w.norm(), angle, 1e-6);
    EXPECT_NEAR(std::abs(w.normalized().dot(axis)), 1.0, 1e-6);
  }
}

TEST(Se3, ExpIsGroupHomomorphismAlongOneAxis) {
  Vector6d a = Vector6d::Zero();
  a(2) = 0.4;
  a(3) = 0.1;
  const Isometry3d twice = se3Exp(a) * se3Exp(a);
  EXPECT_LT((twice.matrix() - se3Exp(2 * a).matrix()).norm(), 1e-12);
}

TEST(MeanRotation, SignInvariantAndExactForEqualInputs) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0, 1, 1).normalized()));
  Eigen::Quaterniond neg = q;
  neg.coeffs() = -neg.coeffs();
  const Eigen::Quaterniond mean = meanRotation({q, neg, q}, {1, 2, 3});
  EXPECT_LT(rotationDistance(mean, q), 1e-9);
}

TEST(MeanRotation, SymmetricPairAveragesToMidpoint) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -1, 0.2).normalized();
  const Eigen::Quaterniond base(Eigen::AngleAxisd(2.5, Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond a = base * Eigen::Quaterniond(Eigen::AngleAxisd(0.3, axis));
  const Eigen::Quaterniond b = base * Eigen::Quaterniond(Eigen::AngleAxisd(-0.3, axis));
  EXPECT_LT(rotationDistance(meanRotation({a, b}, {1, 1}), base), 1e-9);
}

TEST(MeanRotation, WeightedMeanOfNoisySamplesIsCloseToCentre) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 0.1);
  const Eigen::Quaterniond centre(Eigen::AngleAxisd(3.0, Eigen::Vector3d(1, 1, 0).normalized()));
  std::vector<Eigen::Quaterniond> samples;
  std::vector<double> weights;
  for (int i = 0; i < 4000; ++i) {
    samples.push_back(centre * Eigen::Quaterniond(so3Exp({n(rng), n(rng), n(rng)})));
    weights.push_back(1.0 + (i % 3));
  }
  EXPECT_LT(rotationDistance(meanRotation(samples, weights), centre), 0.01);
}

TEST(MeanTransform, ZeroWeightIsIgnored) {
  const Isometry3d a = makeTransform({0.1, 0.2, 0.5}, Eigen::Quaterniond::Identity());
  const Isometry3d b = se3Exp((Vector6d() << 1, 0, 0, 5, 5, 5).finished());
  const Isometry3d m = meanTransform({a, b}, {1.0, 0.0});
  EXPECT_LT((m.matrix() - a.matrix()).norm(), 1e-12);
}

TEST(MeanTransform, RejectsBadWeights) {
  const Isometry3d a = Isometry3d::Identity();
  EXPECT_THROW(meanTransform({a}, {0.0}), Error);
  EXPECT_THROW(meanTransform({a, a}, {1.0}), Error);
  EXPECT_THROW(meanTransform({a}, {std::nan("")}), Error);
}

TEST(Transform, ValidityCheck) {
  Isometry3d t = makeTransform({0, 0, 1}, Eigen::Quaterniond(1, 2, 3, 4));
  EXPECT_TRUE(isValidTransform(t));
  t.translation().x() = std::nan("");
  EXPECT_FALSE(isValidTransform(t));
  EXPECT_THROW(makeTransform({0, 0, 0}, Eigen::Quaterniond(0, 0, 0, 0)), Error);
}

TEST(Transform, ThetaUMatchesAngleAxis) {
  const Eigen::Vector3d tu(2.100485509, 1.146812236, -0.4560126437);  // mbt/cube.0.pos
  const Isometry3d t = makeTransformThetaU({0, 0, 0}, tu);
  const Eigen::AngleAxisd aa(tu.norm(), tu.normalized());
  EXPECT_LT((t.linear() - aa.toRotationMatrix()).norm(), 1e-12);
}
