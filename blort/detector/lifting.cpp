#include "blort/detector/lifting.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/core/math_constants.h"

namespace blort::detector {
namespace {

using Residuals = std::function<bool(const Eigen::VectorXd&, Eigen::VectorXd&)>;

/// Small dense Levenberg-Marquardt with forward-difference Jacobians; returns the final RMS or
/// infinity when the residual function rejects the start.
double levenbergMarquardt(Eigen::VectorXd& p, const Residuals& f, int iterations = 40) {
  Eigen::VectorXd r;
  if (!f(p, r)) return INFINITY;
  double cost = r.squaredNorm(), lambda = 1e-3;
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd J(r.size(), p.size());
    for (int k = 0; k < p.size(); ++k) {
      Eigen::VectorXd q = p, rk;
      const double h = 1e-6 * std::max(1.0, std::fabs(p[k]));
      q[k] += h;
      if (!f(q, rk) || rk.size() != r.size()) return std::sqrt(cost / r.size());
      J.col(k) = (rk - r) / h;
    }
    const Eigen::MatrixXd JtJ = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      Eigen::MatrixXd A = JtJ;
      A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-9).matrix();
      const Eigen::VectorXd step = A.ldlt().solve(-g);
      Eigen::VectorXd q = p + step, rq;
      if (step.allFinite() && f(q, rq) && rq.squaredNorm() < cost) {
        const double rel = (cost - rq.squaredNorm()) / std::max(cost, 1e-30);
        p = q, r = rq, cost = rq.squaredNorm();
        lambda = std::max(1e-9, lambda / 4);
        improved = true;
        if (rel < 1e-10) return std::sqrt(cost / r.size());
      } else {
        lambda *= 8;
      }
    }
    if (!improved) break;
  }
  return std::sqrt(cost / r.size());
}

/// Direction (world frame, not normalised) of the view ray through pixel uv.
Eigen::Vector3d viewRayWorld(const Camera& cam, const Isometry3d& world_T_camera,
                             const Eigen::Vector2d& uv) {
  return world_T_camera.linear() *
         Eigen::Vector3d((uv.x() - cam.cx()) / cam.fx(), (uv.y() - cam.cy()) / cam.fy(), 1.0);
}

Isometry3d worldTObject(double x, double y, double z, double yaw) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

/// Projects a world point; false when it is not in front of the camera.
bool projectWorld(const Camera& cam, const Isometry3d& camera_T_world, const Eigen::Vector3d& pw,
                  Eigen::Vector2d& uv) {
  const Eigen::Vector3d pc = camera_T_world * pw;
  if (pc.z() < 1e-4) return false;
  uv = cam.project(pc);
  return true;
}

/// A cuboid corner in the cuboid's frame (origin at the base centre, z up), as multiples of the
/// extents: (sx w/2, sy d/2, up h).
struct CornerSigns {
  double sx, sy, up;
};

/// Refines a cuboid standing on the ground, p = (centre x, centre y, yaw, w, d, h) in the world,
/// by Levenberg-Marquardt so that `corners` project onto `observed` (pixels); returns the RMS
/// reprojection error, not finite when the fit failed.
double refineCuboid(Eigen::VectorXd& p, const Camera& cam, const Isometry3d& camera_T_world,
                    const std::vector<CornerSigns>& corners,
                    const std::vector<Eigen::Vector2d>& observed) {
  auto residuals = [&](const Eigen::VectorXd& q, Eigen::VectorXd& r) {
    if (q[3] <= 0 || q[4] <= 0 || q[5] <= 0) return false;
    const Isometry3d T = camera_T_world * worldTObject(q[0], q[1], 0, q[2]);
    r.resize(2 * static_cast<Eigen::Index>(corners.size()));
    for (size_t k = 0; k < corners.size(); ++k) {
      const CornerSigns& c = corners[k];
      Eigen::Vector2d uv;
      if (!projectWorld(cam, T, Eigen::Vector3d(c.sx * q[3] / 2, c.sy * q[4] / 2, c.up * q[5]), uv))
        return false;
      r.segment<2>(2 * static_cast<Eigen::Index>(k)) = uv - observed[k];
    }
    return true;
  };
  return levenbergMarquardt(p, residuals);
}

/// Distance (pixels) from p to the boundary of the convex polygon `hull`.
double distanceToPolygon(const std::vector<cv::Point2f>& hull, const Eigen::Vector2d& p) {
  double best = INFINITY;
  for (size_t k = 0; k < hull.size(); ++k) {
    const Eigen::Vector2d a(hull[k].x, hull[k].y);
    const Eigen::Vector2d b(hull[(k + 1) % hull.size()].x, hull[(k + 1) % hull.size()].y);
    const Eigen::Vector2d ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

/// Refines a cuboid standing on the ground (p as in refineCuboid) so that `points` lie on its
/// projected silhouette (the convex hull of its projected corners); returns the RMS distance.
double refineCuboidOnSilhouette(Eigen::VectorXd& p, const Camera& cam,
                                const Isometry3d& camera_T_world,
                                const std::vector<Eigen::Vector2d>& points) {
  std::vector<cv::Point2f> projected(8), hull;
  auto residuals = [&](const Eigen::VectorXd& q, Eigen::VectorXd& r) {
    if (q[3] <= 0 || q[4] <= 0 || q[5] <= 0) return false;
    const Isometry3d T = camera_T_world * worldTObject(q[0], q[1], 0, q[2]);
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d corner((k & 1 ? 0.5 : -0.5) * q[3], (k & 2 ? 0.5 : -0.5) * q[4],
                                   (k & 4 ? 1.0 : 0.0) * q[5]);
      Eigen::Vector2d uv;
      if (!projectWorld(cam, T, corner, uv)) return false;
      projected[size_t(k)] = cv::Point2f(float(uv.x()), float(uv.y()));
    }
    cv::convexHull(projected, hull);
    r.resize(static_cast<Eigen::Index>(points.size()));
    for (size_t k = 0; k < points.size(); ++k)
      r[static_cast<Eigen::Index>(k)] = distanceToPolygon(hull, points[k]);
    return true;
  };
  return levenbergMarquardt(p, residuals);
}

/// Makes `out` the cuboid p = (centre x, centre y, yaw, w, d, h) standing on the ground.
void setCuboid(const Eigen::VectorXd& p, double rms, const Isometry3d& camera_T_world,
               LiftedShape& out) {
  out.type = ShapeType::Cuboid;
  out.world_T_object = worldTObject(p[0], p[1], p[5] / 2, p[2]);
  out.dimensions = Eigen::Vector3d(p[3], p[4], p[5]);
  out.reprojection_rms_px = rms;
  out.camera_T_object = camera_T_world * out.world_T_object;
}

/// Refines the cuboid starting from (centre, yaw, w, d, h) (see refineCuboid) and makes it `out`
/// when its RMS error is below best_rms, which it then becomes.
void keepBetterCuboid(const Eigen::Vector3d& centre, double yaw, double w, double d, double h,
                      const Camera& cam, const Isometry3d& camera_T_world,
                      const std::vector<CornerSigns>& corners,
                      const std::vector<Eigen::Vector2d>& observed, double& best_rms,
                      LiftedShape& out) {
  Eigen::VectorXd p(6);
  p << centre.x(), centre.y(), yaw, w, d, h;
  const double rms = refineCuboid(p, cam, camera_T_world, corners, observed);
  if (!(rms < best_rms)) return;
  best_rms = rms;
  setCuboid(p, rms, camera_T_world, out);
}

/// Closest point on the vertical world line through `base` to the view ray of `uv`: its z.
double heightAlongVertical(const Camera& cam, const Isometry3d& world_T_camera,
                           const Eigen::Vector3d& base, const Eigen::Vector2d& uv) {
  const Eigen::Vector3d o = world_T_camera.translation();
  const Eigen::Vector3d d = viewRayWorld(cam, world_T_camera, uv);
  const Eigen::Vector3d u = Eigen::Vector3d::UnitZ();
  // Minimise |base + s u - (o + t d)|.
  const Eigen::Vector3d w = base - o;
  const double a = u.dot(u), b = u.dot(d), c = d.dot(d), dd = u.dot(w), e = d.dot(w);
  const double den = a * c - b * b;
  if (std::fabs(den) < 1e-12) return 0;
  return (b * e - c * dd) / den + base.z();
}

/// Image conic (3x3, x^T C x = 0) of an ellipse.
Eigen::Matrix3d ellipseConic(const Ellipse& e) {
  const Eigen::Vector2d u = e.major_dir, v(-u.y(), u.x());
  Eigen::Matrix2d M =
      u * u.transpose() / (e.major * e.major) + v * v.transpose() / (e.minor * e.minor);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  C.topLeftCorner<2, 2>() = M;
  C.block<2, 1>(0, 2) = -M * e.centre;
  C.block<1, 2>(2, 0) = (-M * e.centre).transpose();
  C(2, 2) = e.centre.dot(M * e.centre) - 1;
  return C;
}

/// Homography from the world plane z = z0 (coordinates X, Y, 1) to image pixels.
Eigen::Matrix3d planeHomography(const Camera& cam, const Isometry3d& camera_T_world, double z0) {
  const Eigen::Matrix3d R = camera_T_world.linear();
  Eigen::Matrix3d H;
  H.col(0) = R.col(0);
  H.col(1) = R.col(1);
  H.col(2) = R.col(2) * z0 + camera_T_world.translation();
  return cam.K() * H;
}

/// Sampson distance (pixels, approx.) of point p to conic C.
double sampson(const Eigen::Matrix3d& C, const Eigen::Vector2d& p) {
  const Eigen::Vector3d x(p.x(), p.y(), 1.0);
  const Eigen::Vector3d g = C * x;
  const double n = 2 * std::hypot(g.x(), g.y());
  return n > 1e-15 ? x.dot(g) / n : 1e3;
}

/// Image conic of the world circle (centre cx, cy, radius r) in plane z = z0.
bool circleImageConic(const Camera& cam, const Isometry3d& camera_T_world, double cx, double cy,
                      double r, double z0, Eigen::Matrix3d& C) {
  const Eigen::Matrix3d H = planeHomography(cam, camera_T_world, z0);
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(H);
  if (!lu.isInvertible()) return false;
  const Eigen::Matrix3d Hi = lu.inverse();
  Eigen::Matrix3d Q;
  Q << 1, 0, -cx, 0, 1, -cy, -cx, -cy, cx * cx + cy * cy - r * r;
  C = Hi.transpose() * Q * Hi;
  return C.allFinite();
}

/// Back-projects an image ellipse onto the plane z = z0 and reads it as a circle.
bool backProjectCircle(const Camera& cam, const Isometry3d& camera_T_world, const Ellipse& e,
                       double z0, Eigen::Vector2d& centre, double& radius) {
  const Eigen::Matrix3d H = planeHomography(cam, camera_T_world, z0);
  Eigen::Matrix3d G = H.transpose() * ellipseConic(e) * H;
  G = (G + G.transpose()) / 2;
  const Eigen::Matrix2d A = G.topLeftCorner<2, 2>();
  const Eigen::Vector2d b = G.block<2, 1>(0, 2);
  if (std::fabs(A.determinant()) < 1e-30) return false;
  centre = -A.inverse() * b;
  const double alpha = A.trace() / 2;
  const double r2 = (centre.dot(A * centre) - G(2, 2)) / alpha;
  if (!(r2 > 0) || !std::isfinite(r2)) return false;
  radius = std::sqrt(r2);
  return true;
}

std::vector<Eigen::Vector2d> arcPoints(const Ellipse& e, const Primitives& prim,
                                       size_t max_points) {
  std::vector<Eigen::Vector2d> all;
  for (int a : e.arcs)
    all.insert(all.end(), prim.arcs[a].points.begin(), prim.arcs[a].points.end());
  if (all.size() <= max_points) return all;
  std::vector<Eigen::Vector2d> out;
  for (size_t k = 0; k < max_points; ++k) out.push_back(all[k * all.size() / max_points]);
  return out;
}

}  // namespace

bool intersectGround(const Camera& cam, const Isometry3d& world_T_camera, const Eigen::Vector2d& uv,
                     double z_world, Eigen::Vector3d& point_world) {
  const Eigen::Vector3d o = world_T_camera.translation();
  const Eigen::Vector3d d = viewRayWorld(cam, world_T_camera, uv);
  if (std::fabs(d.z()) < 1e-12) return false;
  const double t = (z_world - o.z()) / d.z();
  if (!(t > 0)) return false;
  point_world = o + t * d;
  return true;
}

namespace {

/// Two-face cuboid (top + one side): the side's bottom edge on the ground gives one horizontal
/// extent and the yaw, its top edge the height, the top face's far edge (on the plane z = h)
/// the other extent; refined on the six visible vertices. Tries both faces as the top.
bool liftFlap(const Shape2D& s, const Camera& cam, const Isometry3d& world_T_camera,
              LiftedShape& out) {
  const Isometry3d camera_T_world = world_T_camera.inverse();
  const Eigen::Vector2d S0 = (s.faces[0].corners[0] + s.faces[1].corners[0]) / 2;
  const Eigen::Vector2d S1 = (s.faces[0].corners[1] + s.faces[1].corners[1]) / 2;
  double best_rms = INFINITY;
  for (int t = 0; t < 2; ++t) {
    const Quad &top = s.faces[t], &side = s.faces[1 - t];
    const std::vector<Eigen::Vector2d> obs = {
        S0, S1, side.corners[3], side.corners[2], top.corners[3], top.corners[2]};
    Eigen::Vector3d G0, G1;
    if (!intersectGround(cam, world_T_camera, obs[2], 0, G0) ||
        !intersectGround(cam, world_T_camera, obs[3], 0, G1))
      continue;
    const double w = (G1 - G0).norm();
    if (w < 1e-4) continue;
    Eigen::Vector3d xdir = (G1 - G0) / w;
    const double h = 0.5 * (heightAlongVertical(cam, world_T_camera, G0, S0) +
                            heightAlongVertical(cam, world_T_camera, G1, S1));
    if (!(h > 1e-4)) continue;
    Eigen::Vector3d T0;
    if (!intersectGround(cam, world_T_camera, obs[4], h, T0)) continue;
    Eigen::Vector3d v = G0 + Eigen::Vector3d(0, 0, h) - T0;
    v -= v.dot(xdir) * xdir;
    v.z() = 0;
    const double d = v.norm();
    if (d < 1e-4) continue;
    const Eigen::Vector3d ydir = v / d;  // from the back towards the seen side: the object's +y
    // A right-handed object frame: S0 sits at x = -w/2 when xdir x ydir points up, else +w/2.
    double sx0 = -1;
    if (xdir.cross(ydir).z() < 0) xdir = -xdir, sx0 = 1;
    const double yaw = std::atan2(xdir.y(), xdir.x());
    const Eigen::Vector3d c = (G0 + G1) / 2 - ydir * d / 2;
    const std::vector<CornerSigns> corners = {{sx0, 1, 1},  {-sx0, 1, 1}, {sx0, 1, 0},
                                              {-sx0, 1, 0}, {sx0, -1, 1}, {-sx0, -1, 1}};
    keepBetterCuboid(c, yaw, w, d, h, cam, camera_T_world, corners, obs, best_rms, out);
  }
  return std::isfinite(best_rms);
}

/// One-face cuboid: the hanging edge's lower end on the ground gives the height of the top
/// corner above it; the top's corners on the plane z = h give the footprint; refined on the
/// four top corners and the base point.
bool liftTopAndEdge(const Shape2D& s, const Camera& cam, const Isometry3d& world_T_camera,
                    LiftedShape& out) {
  const Isometry3d camera_T_world = world_T_camera.inverse();
  const Quad& top = s.faces[0];
  Eigen::Vector3d G;
  if (!intersectGround(cam, world_T_camera, s.base[0], 0, G)) return false;
  const double h = heightAlongVertical(cam, world_T_camera, G, top.corners[0]);
  if (!(h > 1e-4)) return false;
  Eigen::Vector3d P[4];
  for (int k = 0; k < 4; ++k)
    if (!intersectGround(cam, world_T_camera, top.corners[k], h, P[k])) return false;
  const double w = 0.5 * ((P[1] - P[0]).norm() + (P[2] - P[3]).norm());
  const double d = 0.5 * ((P[3] - P[0]).norm() + (P[2] - P[1]).norm());
  if (w < 1e-4 || d < 1e-4) return false;
  Eigen::Vector3d xdir = (P[1] - P[0]).normalized();
  const Eigen::Vector3d ydir = (P[3] - P[0]).normalized();
  // Corner 0 at (-w/2, -d/2) when (P1 - P0, P3 - P0) is right-handed, else mirrored in x.
  double sx0 = -1;
  if (xdir.cross(ydir).z() < 0) xdir = -xdir, sx0 = 1;
  const double yaw = std::atan2(xdir.y(), xdir.x());
  const Eigen::Vector3d c = (P[0] + P[1] + P[2] + P[3]) / 4;
  const std::vector<CornerSigns> corners = {
      {sx0, -1, 1}, {-sx0, -1, 1}, {-sx0, 1, 1}, {sx0, 1, 1}, {sx0, -1, 0}};
  const std::vector<Eigen::Vector2d> obs = {top.corners[0], top.corners[1], top.corners[2],
                                            top.corners[3], s.base[0]};
  double best_rms = INFINITY;
  keepBetterCuboid(c, yaw, w, d, h, cam, camera_T_world, corners, obs, best_rms, out);
  return std::isfinite(best_rms);
}

/// Outline cuboid (a hexagonal silhouette): tries every start corner and both directions
/// around the hexagon under the two ways a box on the ground shows six outline corners:
/// three bottom corners on the ground (two sides and the top seen; the inner top corner is
/// not on the outline) or two (one side and the top). The bottom corners on the ground give
/// the footprint, the corners above them the height; refined on all six corners.
bool liftOutline(const Shape2D& s, const Camera& cam, const Isometry3d& world_T_camera,
                 LiftedShape& out) {
  const Isometry3d camera_T_world = world_T_camera.inverse();
  double best_rms = INFINITY;
  for (int start = 0; start < 6; ++start)
    for (int step : {1, 5}) {
      std::vector<Eigen::Vector2d> o(6);
      for (int k = 0; k < 6; ++k) o[size_t(k)] = s.outline[size_t((start + step * k) % 6)];
      // Three bottom corners o0 (-x end of the front side), o1 (front corner), o2, then the
      // top corners above o2, the far top corner, and the top corner above o0.
      Eigen::Vector3d Ga, Gb, Gc;
      if (intersectGround(cam, world_T_camera, o[0], 0, Ga) &&
          intersectGround(cam, world_T_camera, o[1], 0, Gb) &&
          intersectGround(cam, world_T_camera, o[2], 0, Gc)) {
        const double w = (Gb - Ga).norm(), d = (Gb - Gc).norm();
        const double h = 0.5 * (heightAlongVertical(cam, world_T_camera, Ga, o[5]) +
                                heightAlongVertical(cam, world_T_camera, Gc, o[3]));
        if (w > 1e-4 && d > 1e-4 && h > 1e-4) {
          const Eigen::Vector3d xdir = (Gb - Ga) / w, ydir = (Gb - Gc) / d;
          if (xdir.cross(ydir).z() > 0) {  // else this direction is the mirrored labelling
            const Eigen::Vector3d c = Gb - xdir * w / 2 - ydir * d / 2;
            const std::vector<CornerSigns> corners = {{-1, 1, 0}, {1, 1, 0},   {1, -1, 0},
                                                      {1, -1, 1}, {-1, -1, 1}, {-1, 1, 1}};
            keepBetterCuboid(c, std::atan2(xdir.y(), xdir.x()), w, d, h, cam, camera_T_world,
                             corners, o, best_rms, out);
          }
        }
      }
      // Two bottom corners o0, o1 (the seen side), the top corner above o1, the two far top
      // corners, the top corner above o0.
      Eigen::Vector3d Gl, Gr;
      if (!intersectGround(cam, world_T_camera, o[0], 0, Gl) ||
          !intersectGround(cam, world_T_camera, o[1], 0, Gr))
        continue;
      const double w = (Gr - Gl).norm();
      const double h = 0.5 * (heightAlongVertical(cam, world_T_camera, Gl, o[5]) +
                              heightAlongVertical(cam, world_T_camera, Gr, o[2]));
      if (!(w > 1e-4 && h > 1e-4)) continue;
      const Eigen::Vector3d xdir = (Gr - Gl) / w;
      Eigen::Vector3d far_top;
      if (!intersectGround(cam, world_T_camera, o[4], h, far_top)) continue;
      Eigen::Vector3d v = Gl + Eigen::Vector3d(0, 0, h) - far_top;  // from the back to the front
      v -= v.dot(xdir) * xdir;
      v.z() = 0;
      const double d = v.norm();
      if (!(d > 1e-4)) continue;
      const Eigen::Vector3d ydir = v / d;
      if (!(xdir.cross(ydir).z() > 0)) continue;  // the mirrored labelling
      const Eigen::Vector3d c = (Gl + Gr) / 2 - ydir * d / 2;
      const std::vector<CornerSigns> corners = {{-1, 1, 0}, {1, 1, 0},   {1, 1, 1},
                                                {1, -1, 1}, {-1, -1, 1}, {-1, 1, 1}};
      keepBetterCuboid(c, std::atan2(xdir.y(), xdir.x()), w, d, h, cam, camera_T_world, corners, o,
                       best_rms, out);
    }
  return std::isfinite(best_rms);
}

/// Where the view ray of `uv` meets the vertical plane through `point` with horizontal normal
/// `normal`; false when the ray runs parallel to it or the point is behind the camera.
bool intersectVerticalPlane(const Camera& cam, const Isometry3d& world_T_camera,
                            const Eigen::Vector2d& uv, const Eigen::Vector3d& point,
                            const Eigen::Vector3d& normal, Eigen::Vector3d& hit) {
  const Eigen::Vector3d o = world_T_camera.translation();
  const Eigen::Vector3d d = viewRayWorld(cam, world_T_camera, uv);
  const double den = d.dot(normal);
  if (std::fabs(den) < 1e-12) return false;
  const double t = (point - o).dot(normal) / den;
  if (!(t > 0)) return false;
  hit = o + t * d;
  return true;
}

/// Folded outline (a quad around the top and one side of one shade): tries every start corner
/// and both directions. o0, o1 are the side's bottom corners on the ground (footprint width
/// and yaw), o2, o3 the top's far corners; each of those meets the vertical plane of its end of
/// the box (through o1 resp. o0) at the box's height and depth, so a flat quad on the ground
/// lifts to zero height. Refined on the four corners (eight measurements, six unknowns), then
/// on the closure's segment points against the box's projected silhouette.
bool liftFoldedOutline(const Shape2D& s, const Camera& cam, const Isometry3d& world_T_camera,
                       LiftedShape& out) {
  const Isometry3d camera_T_world = world_T_camera.inverse();
  const Eigen::Vector3d eye = world_T_camera.translation();
  double best_rms = INFINITY;
  // A pentagon has one fold that made a corner: each of its corners in turn is dropped as that
  // fold, and the other four are read as a quad.
  std::vector<std::array<Eigen::Vector2d, 4>> quads;
  const int n = s.outline_corners;
  for (int drop = 0; drop < (n == 5 ? 5 : 1); ++drop) {
    std::array<Eigen::Vector2d, 4> q;
    for (int k = 0, m = 0; k < n; ++k)
      if (n == 4 || k != drop) q[size_t(m++)] = s.outline[size_t(k)];
    quads.push_back(q);
  }
  // Labelling of o0..o3: bottom front left / right, top back right / left.
  const std::vector<CornerSigns> corners = {{-1, 1, 0}, {1, 1, 0}, {1, -1, 1}, {-1, -1, 1}};
  for (const auto& quad : quads)
    for (int start = 0; start < 4; ++start)
      for (int step : {1, 3}) {
        std::vector<Eigen::Vector2d> o(4);
        for (int k = 0; k < 4; ++k) o[size_t(k)] = quad[size_t((start + step * k) % 4)];
        Eigen::Vector3d Gl, Gr;
        if (!intersectGround(cam, world_T_camera, o[0], 0, Gl) ||
            !intersectGround(cam, world_T_camera, o[1], 0, Gr))
          continue;
        const double w = (Gr - Gl).norm();
        if (!(w > 1e-4)) continue;
        const Eigen::Vector3d xdir = (Gr - Gl) / w;
        const Eigen::Vector3d ydir = Eigen::Vector3d::UnitZ().cross(xdir);  // back -> front
        if (!(ydir.dot(eye - Gl) > 0)) continue;  // the seen side faces away: mirrored labelling
        Eigen::Vector3d far_right, far_left;
        if (!intersectVerticalPlane(cam, world_T_camera, o[2], Gr, xdir, far_right) ||
            !intersectVerticalPlane(cam, world_T_camera, o[3], Gl, xdir, far_left))
          continue;
        const double h = 0.5 * (far_right.z() + far_left.z());
        const double d = -0.5 * ((far_right - Gr).dot(ydir) + (far_left - Gl).dot(ydir));
        if (!(h > 1e-4 && d > 1e-4)) continue;
        const Eigen::Vector3d c = (Gl + Gr) / 2 - ydir * d / 2;
        Eigen::VectorXd p(6);
        p << c.x(), c.y(), std::atan2(xdir.y(), xdir.x()), w, d, h;
        double rms = refineCuboid(p, cam, camera_T_world, corners, o);
        if (!std::isfinite(rms)) continue;
        // The quad's corners are where its straight sides meet, but each side bends slightly at
        // the hidden fold: the final fit puts the closure's own segment points on the box's
        // projected silhouette instead.
        if (!s.outline_points.empty())
          rms = refineCuboidOnSilhouette(p, cam, camera_T_world, s.outline_points);
        if (!(rms < best_rms)) continue;
        best_rms = rms;
        setCuboid(p, rms, camera_T_world, out);
      }
  return std::isfinite(best_rms);
}

}  // namespace

bool liftCuboid(const Shape2D& s, const Camera& cam, const Isometry3d& world_T_camera,
                LiftedShape& out) {
  if (s.type != ShapeType::Cuboid) return false;
  if (s.face_count == 2) return liftFlap(s, cam, world_T_camera, out);
  if (s.face_count == 1) return liftTopAndEdge(s, cam, world_T_camera, out);
  if (s.face_count == 0)
    return s.outline_corners < 6 ? liftFoldedOutline(s, cam, world_T_camera, out)
                                 : liftOutline(s, cam, world_T_camera, out);
  const Isometry3d camera_T_world = world_T_camera.inverse();
  // Visible vertices: V (shared by all faces), H[a][b] shared by faces a and b, P[k] private.
  Eigen::Vector2d V = Eigen::Vector2d::Zero();
  for (const auto& f : s.faces) V += f.corners[0] / 3;
  Eigen::Vector2d H[3][3], P[3];
  for (int a = 0; a < 3; ++a) {
    P[a] = s.faces[a].corners[2];
    for (int b = a + 1; b < 3; ++b) {
      double best = 1e18;
      for (int i : {1, 3})
        for (int j : {1, 3}) {
          const double d = (s.faces[a].corners[i] - s.faces[b].corners[j]).norm();
          if (d < best)
            best = d, H[a][b] = H[b][a] = (s.faces[a].corners[i] + s.faces[b].corners[j]) / 2;
        }
    }
  }
  double best_rms = INFINITY;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& pm : perms) {
    const int t = pm[0], a = pm[1], b = pm[2];
    // Labelling: box corners (+-w/2, +-d/2, 0 | h) in the box frame; side a is the +y face,
    // side b the +x face, the top is z = h.
    const std::vector<Eigen::Vector2d> obs = {V, H[t][a], H[t][b], P[t], H[a][b], P[a], P[b]};
    const std::vector<CornerSigns> corners = {{1, 1, 1}, {-1, 1, 1}, {1, -1, 1}, {-1, -1, 1},
                                              {1, 1, 0}, {-1, 1, 0}, {1, -1, 0}};
    Eigen::Vector3d G0, Ga, Gb;
    if (!intersectGround(cam, world_T_camera, H[a][b], 0, G0) ||
        !intersectGround(cam, world_T_camera, P[a], 0, Ga) ||
        !intersectGround(cam, world_T_camera, P[b], 0, Gb))
      continue;
    const double w = (G0 - Ga).norm(), d = (G0 - Gb).norm();
    if (w < 1e-4 || d < 1e-4) continue;
    const Eigen::Vector3d xdir = (G0 - Ga) / w;
    const double yaw = std::atan2(xdir.y(), xdir.x());
    const Eigen::Vector3d c = (Ga + Gb) / 2;
    const double h = heightAlongVertical(cam, world_T_camera, G0, V);
    if (!(h > 1e-4)) continue;
    keepBetterCuboid(c, yaw, w, d, h, cam, camera_T_world, corners, obs, best_rms, out);
  }
  return std::isfinite(best_rms);
}

namespace {

/// A sample of a box's visible outline paired with an image edgel (polishCuboidOnEdges).
struct EdgePair {
  Eigen::Vector3d signs;  ///< the sample's box point as multiples of the extents (boxPoint)
  Eigen::Vector2d edgel, normal;
};

/// A point of the box p = (centre x, centre y, yaw, w, d, h) in its base frame, given as
/// multiples of its extents: (sx w/2, sy d/2, up h).
Eigen::Vector3d boxPoint(const Eigen::VectorXd& p, const Eigen::Vector3d& signs) {
  return Eigen::Vector3d(signs.x() * p[3] / 2, signs.y() * p[4] / 2, signs.z() * p[5]);
}

/// Samples (every 3 px, the ends left out) the visible edges of the box p as it stands: edges
/// between two faces of which at least one faces the camera (the bottom face never does for a
/// box on the ground), projected at least 10 px long. Appends the samples `lookup` pairs with
/// an edgel within max_px to `pairs`.
void pairOutlineWithEdgels(const Eigen::VectorXd& p, const Camera& cam,
                           const Isometry3d& camera_T_world, const EdgelLookup& lookup,
                           double max_px, std::vector<EdgePair>& pairs) {
  const Isometry3d T = camera_T_world * worldTObject(p[0], p[1], 0, p[2]);
  const Eigen::Vector3d half(p[3] / 2, p[4] / 2, p[5] / 2);
  const Eigen::Vector3d eye = T.inverse().translation() - Eigen::Vector3d(0, 0, half.z());
  // Centred signs to boxPoint's: z from -1 / +1 to up 0 / 1.
  auto fromCentred = [](Eigen::Vector3d c) { return c.z() = (c.z() + 1) / 2, c; };
  for (const BoxEdge& edge : visibleBoxEdges(half, eye)) {
    const Eigen::Vector3d c0 = fromCentred(edge.from), c1 = fromCentred(edge.to);
    Eigen::Vector2d u0, u1;
    if (!projectWorld(cam, T, boxPoint(p, c0), u0) || !projectWorld(cam, T, boxPoint(p, c1), u1))
      continue;
    const double len = (u1 - u0).norm();
    if (len < 10) continue;
    const Eigen::Vector2d dir = (u1 - u0) / len;
    for (double t = 0.1; t <= 0.9; t += 3.0 / len) {
      const Eigen::Vector3d signs = c0 + t * (c1 - c0);
      Eigen::Vector2d u, edgel;
      if (projectWorld(cam, T, boxPoint(p, signs), u) && lookup(u, dir, max_px, edgel))
        pairs.push_back({signs, edgel, Eigen::Vector2d(-dir.y(), dir.x())});
    }
  }
}

}  // namespace

std::vector<BoxEdge> visibleBoxEdges(const Eigen::Vector3d& half, const Eigen::Vector3d& eye) {
  auto front = [&](int axis, double sign) { return faceSeen(half, eye, axis, sign); };
  std::vector<BoxEdge> edges;
  for (int axis = 0; axis < 3; ++axis)
    for (int e = 0; e < 4; ++e) {
      // The edge runs along `axis`; the other two coordinates are at +-half.
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      const double s1 = e & 1 ? 1 : -1, s2 = e & 2 ? 1 : -1;
      const bool f1 = front(a1, s1), f2 = front(a2, s2);
      if (!f1 && !f2) continue;  // both faces turned away: hidden
      BoxEdge edge;
      edge.from[axis] = -1, edge.to[axis] = 1;
      edge.from[a1] = edge.to[a1] = s1;
      edge.from[a2] = edge.to[a2] = s2;
      edge.silhouette = f1 != f2;
      edges.push_back(edge);
    }
  return edges;
}

int polishCuboidOnEdges(LiftedShape& shape, const Camera& cam, const Isometry3d& world_T_camera,
                        const EdgelLookup& lookup, int min_pairs) {
  if (shape.type != ShapeType::Cuboid) return 0;
  const Isometry3d camera_T_world = world_T_camera.inverse();
  const Eigen::Matrix3d R = shape.world_T_object.linear();
  Eigen::VectorXd q(6);
  q << shape.world_T_object.translation().x(), shape.world_T_object.translation().y(),
      std::atan2(R(1, 0), R(0, 0)), shape.dimensions.x(), shape.dimensions.y(),
      shape.dimensions.z();
  const Eigen::VectorXd start = q;
  auto cameraTBox = [&](const Eigen::VectorXd& p) {
    return camera_T_world * worldTObject(p[0], p[1], 0, p[2]);
  };
  auto corner = [](int k) {
    return Eigen::Vector3d(k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 1 : 0);
  };
  Eigen::Vector2d start_corners[8];
  bool start_visible[8];
  for (int k = 0; k < 8; ++k)
    start_visible[k] =
        projectWorld(cam, cameraTBox(start), boxPoint(start, corner(k)), start_corners[k]);
  int pairs_found = 0;
  for (const double max_px : {4.0, 3.0, 2.0}) {
    std::vector<EdgePair> pairs;
    pairOutlineWithEdgels(q, cam, camera_T_world, lookup, max_px, pairs);
    if (int(pairs.size()) < min_pairs) break;
    pairs_found = int(pairs.size());
    // Point-to-edge distances, plus the start's corners with weight 0.2 so that a parameter
    // no paired edge constrains (a height whose bottom edges show no edgel) stays put.
    auto residuals = [&](const Eigen::VectorXd& p, Eigen::VectorXd& r) {
      if (p[3] <= 0 || p[4] <= 0 || p[5] <= 0) return false;
      const Isometry3d Tp = cameraTBox(p);
      r.resize(static_cast<Eigen::Index>(pairs.size()) + 16);
      Eigen::Index i = 0;
      for (const EdgePair& pr : pairs) {
        Eigen::Vector2d u;
        if (!projectWorld(cam, Tp, boxPoint(p, pr.signs), u)) return false;
        r[i++] = pr.normal.dot(u - pr.edgel);
      }
      for (int k = 0; k < 8; ++k) {
        Eigen::Vector2d u = start_corners[k];
        if (start_visible[k] && !projectWorld(cam, Tp, boxPoint(p, corner(k)), u)) return false;
        r.segment<2>(i) = 0.2 * (u - start_corners[k]);
        i += 2;
      }
      return true;
    };
    Eigen::VectorXd trial = q;
    if (!std::isfinite(levenbergMarquardt(trial, residuals, 10))) break;
    q = trial;
  }
  if (!pairs_found) return 0;
  // A polish moves the box by a few pixels; a large change means it locked onto other edges.
  for (int k = 3; k < 6; ++k)
    if (!(std::fabs(q[k] - start[k]) <= 0.3 * start[k])) return 0;
  setCuboid(q, shape.reprojection_rms_px, camera_T_world, shape);
  return pairs_found;
}

namespace {

/// One-rim cylinder: the ground intersections of the sides' lower ends give centre and radius,
/// the top rim's centre the height; refined on the top rim's edgels and the two base points.
bool liftOneRimCylinder(const Shape2D& s, const Ellipse& et, const Primitives& prim,
                        const Camera& cam, const Isometry3d& world_T_camera, LiftedShape& out) {
  const Isometry3d camera_T_world = world_T_camera.inverse();
  Eigen::Vector3d G0, G1;
  if (!intersectGround(cam, world_T_camera, s.base[0], 0, G0) ||
      !intersectGround(cam, world_T_camera, s.base[1], 0, G1))
    return false;
  const Eigen::Vector3d c = (G0 + G1) / 2;
  const double r = (G1 - G0).norm() / 2;
  const double h = heightAlongVertical(cam, world_T_camera, c, et.centre);
  if (!(r > 1e-4) || !(h > 1e-4)) return false;
  const auto pt = arcPoints(et, prim, 80);
  // The two base points stand for the whole unseen rim: weight them like a tenth of the arc.
  const double w = std::sqrt(std::max(1.0, pt.size() / 20.0));
  Eigen::VectorXd p(4);
  p << c.x(), c.y(), r, h;
  auto residuals = [&](const Eigen::VectorXd& q, Eigen::VectorXd& res) {
    if (q[2] <= 0 || q[3] <= 0) return false;
    Eigen::Matrix3d Cb, Ct;
    if (!circleImageConic(cam, camera_T_world, q[0], q[1], q[2], 0, Cb) ||
        !circleImageConic(cam, camera_T_world, q[0], q[1], q[2], q[3], Ct))
      return false;
    res.resize(Eigen::Index(pt.size() + 2));
    for (size_t k = 0; k < pt.size(); ++k) res[Eigen::Index(k)] = sampson(Ct, pt[k]);
    for (int k = 0; k < 2; ++k) res[Eigen::Index(pt.size() + k)] = w * sampson(Cb, s.base[k]);
    return res.allFinite();
  };
  const double rms = levenbergMarquardt(p, residuals);
  Eigen::Vector2d uv;
  if (!std::isfinite(rms) ||
      !projectWorld(cam, camera_T_world, Eigen::Vector3d(p[0], p[1], p[3]), uv))
    return false;
  out.type = ShapeType::Cylinder;
  out.world_T_object = worldTObject(p[0], p[1], p[3] / 2, 0);
  out.dimensions = Eigen::Vector3d(p[2], p[3], 0);
  out.reprojection_rms_px = rms;
  out.camera_T_object = camera_T_world * out.world_T_object;
  return true;
}

}  // namespace

bool liftCylinder(const Shape2D& s, const std::vector<Ellipse>& ellipses, const Primitives& prim,
                  const Camera& cam, const Isometry3d& world_T_camera, LiftedShape& out) {
  if (s.type != ShapeType::Cylinder || s.ellipses[0] < 0) return false;
  if (s.ellipses[1] < 0)
    return liftOneRimCylinder(s, ellipses[s.ellipses[0]], prim, cam, world_T_camera, out);
  const Isometry3d camera_T_world = world_T_camera.inverse();
  double best_rms = INFINITY;
  for (int bottom = 0; bottom < 2; ++bottom) {
    const Ellipse& eb = ellipses[s.ellipses[bottom]];
    const Ellipse& et = ellipses[s.ellipses[1 - bottom]];
    Eigen::Vector2d c;
    double r;
    if (!backProjectCircle(cam, camera_T_world, eb, 0, c, r)) continue;
    const double h =
        heightAlongVertical(cam, world_T_camera, Eigen::Vector3d(c.x(), c.y(), 0), et.centre);
    if (!(h > 1e-4)) continue;
    const auto pb = arcPoints(eb, prim, 80), pt = arcPoints(et, prim, 80);
    Eigen::VectorXd p(4);
    p << c.x(), c.y(), r, h;
    auto residuals = [&](const Eigen::VectorXd& q, Eigen::VectorXd& res) {
      if (q[2] <= 0 || q[3] <= 0) return false;
      Eigen::Matrix3d Cb, Ct;
      if (!circleImageConic(cam, camera_T_world, q[0], q[1], q[2], 0, Cb) ||
          !circleImageConic(cam, camera_T_world, q[0], q[1], q[2], q[3], Ct))
        return false;
      res.resize(Eigen::Index(pb.size() + pt.size()));
      for (size_t k = 0; k < pb.size(); ++k) res[Eigen::Index(k)] = sampson(Cb, pb[k]);
      for (size_t k = 0; k < pt.size(); ++k) res[Eigen::Index(pb.size() + k)] = sampson(Ct, pt[k]);
      return res.allFinite();
    };
    const double rms = levenbergMarquardt(p, residuals);
    // Both rims must lie in front of the camera.
    Eigen::Vector2d uv;
    if (!projectWorld(cam, camera_T_world, Eigen::Vector3d(p[0], p[1], 0), uv) ||
        !projectWorld(cam, camera_T_world, Eigen::Vector3d(p[0], p[1], p[3]), uv))
      continue;
    if (rms < best_rms) {
      best_rms = rms;
      out.type = ShapeType::Cylinder;
      out.world_T_object = worldTObject(p[0], p[1], p[3] / 2, 0);
      out.dimensions = Eigen::Vector3d(p[2], p[3], 0);
    }
  }
  if (!std::isfinite(best_rms)) return false;
  out.reprojection_rms_px = best_rms;
  out.camera_T_object = camera_T_world * out.world_T_object;
  return true;
}

bool cylinderFromTopRim(const Ellipse& top, double height, const Camera& cam,
                        const Isometry3d& world_T_camera, LiftedShape& out) {
  const Isometry3d camera_T_world = world_T_camera.inverse();
  Eigen::Vector2d c;
  double r;
  if (!(height > 0) || !backProjectCircle(cam, camera_T_world, top, height, c, r)) return false;
  out.type = ShapeType::Cylinder;
  out.world_T_object = worldTObject(c.x(), c.y(), height / 2, 0);
  out.camera_T_object = camera_T_world * out.world_T_object;
  out.dimensions = Eigen::Vector3d(r, height, 0);
  out.reprojection_rms_px = 0;
  return out.camera_T_object.translation().z() > 0;
}

bool silhouetteGenerators(const LiftedShape& l, double& phi, double& half_angle) {
  const double r = l.dimensions.x(), h = l.dimensions.y();
  const Eigen::Vector3d eye = l.camera_T_object.inverse().translation();  // camera in object
  const double d = eye.head<2>().norm();
  phi = std::atan2(eye.y(), eye.x());
  half_angle = kPi;
  if (!(d > r)) return false;
  const double cos_half = l.type == ShapeType::Cone ? r * (0.5 * h - eye.z()) / (h * d) : r / d;
  if (!(std::fabs(cos_half) < 1)) return false;
  half_angle = std::acos(cos_half);
  return true;
}

bool shapeWithTopAt(const LiftedShape& shape, const Isometry3d& world_T_camera, double height,
                    LiftedShape& out) {
  const Eigen::Vector3d eye = world_T_camera.translation();
  const bool cuboid = shape.type == ShapeType::Cuboid;
  const double h0 = cuboid ? shape.dimensions.z() : shape.dimensions.y();
  if (shape.type == ShapeType::Cone || !(height > 0) || !(eye.z() > std::max(h0, height)))
    return false;
  const Eigen::Vector3d top0 = shape.world_T_object * Eigen::Vector3d(0, 0, 0.5 * h0);
  const double scale = (eye.z() - height) / (eye.z() - h0);
  const Eigen::Vector3d top = eye + scale * (top0 - eye);
  out = shape;
  out.dimensions =
      cuboid ? Eigen::Vector3d(scale * shape.dimensions.x(), scale * shape.dimensions.y(), height)
             : Eigen::Vector3d(scale * shape.dimensions.x(), height, 0);
  out.world_T_object.translation() = Eigen::Vector3d(top.x(), top.y(), 0.5 * height);
  out.camera_T_object = world_T_camera.inverse() * out.world_T_object;
  return true;
}

bool cuboidWithFoldAt(const LiftedShape& shape, const Camera& cam, const Isometry3d& world_T_camera,
                      int axis, double sign, double height, LiftedShape& out) {
  if (shape.type != ShapeType::Cuboid || (axis != 0 && axis != 1) || !(height > 0)) return false;
  const Eigen::Vector3d half = shape.dimensions / 2;
  Eigen::Vector3d far_top = Eigen::Vector3d(0, 0, half.z());
  far_top[axis] = -sign * half[axis];
  const Eigen::Vector3d far_camera = shape.camera_T_object * far_top;
  if (far_camera.z() < 1e-3) return false;
  Eigen::Vector3d far_world;
  if (!intersectGround(cam, world_T_camera, cam.project(far_camera), height, far_world))
    return false;
  const Eigen::Vector3d far_object = shape.world_T_object.inverse() * far_world;
  const double front = sign * half[axis];
  const double depth = sign * (front - far_object[axis]);
  if (!(depth > 1e-4)) return false;
  Eigen::Vector3d centre_object = Eigen::Vector3d::Zero();
  centre_object[axis] = front - sign * depth / 2;
  out = shape;
  out.dimensions[axis] = depth;
  out.dimensions.z() = height;
  Eigen::Vector3d centre_world = shape.world_T_object * centre_object;
  centre_world.z() = height / 2;
  out.world_T_object.translation() = centre_world;
  out.camera_T_object = world_T_camera.inverse() * out.world_T_object;
  return true;
}

namespace {

/// The median (upper middle) of a non-empty sample; reorders it.
double median(std::vector<double>& values) {
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

/// The fold between the top and the vertical face (axis, sign) of the cuboid `c` as it
/// projects, read at 25 samples (their ends left out): `support`, the share that `lookup`
/// pairs with an edgel within 1.5 px, and the median `contrast` across it over the samples
/// whose probes (4 px either side) lie inside the image, where a contrast is measured at all
/// (off the image it reads 0, which would pass for pure shading). False when the fold projects
/// shorter than 10 px, behind the camera, or with fewer than 20 samples measured.
bool foldReading(const LiftedShape& c, const Camera& cam, const EdgelLookup& lookup,
                 const ContactContrast& contrast, int axis, double sign, double& support,
                 double& median_contrast) {
  const Eigen::Vector3d half = c.dimensions / 2;
  Eigen::Vector3d a(0, 0, half.z());
  a[axis] = sign * half[axis];
  Eigen::Vector3d b = a;
  a[1 - axis] = -half[1 - axis];
  b[1 - axis] = half[1 - axis];
  const Eigen::Vector3d ca = c.camera_T_object * a, cb = c.camera_T_object * b;
  if (ca.z() < 1e-3 || cb.z() < 1e-3) return false;
  const Eigen::Vector2d u0 = cam.project(ca), u1 = cam.project(cb);
  const double len = (u1 - u0).norm();
  if (!(len >= 10)) return false;
  const Eigen::Vector2d dir = (u1 - u0) / len, normal(-dir.y(), dir.x());
  auto inside = [&](const Eigen::Vector2d& u) {
    return u.x() >= 0 && u.y() >= 0 && u.x() <= cam.width() - 1 && u.y() <= cam.height() - 1;
  };
  std::vector<double> values;
  int hits = 0;
  for (int k = 0; k < 25; ++k) {
    const Eigen::Vector2d u = u0 + (0.1 + 0.8 * k / 24.0) * (u1 - u0);
    Eigen::Vector2d edgel;
    hits += lookup(u, dir, 1.5, edgel);
    if (inside(u + 4 * normal) && inside(u - 4 * normal)) values.push_back(contrast(u, normal));
  }
  if (values.size() < 20) return false;
  support = hits / 25.0;
  median_contrast = median(values);
  return true;
}

/// The member of the fold family of `shape`'s seen face (axis, sign) (cuboidWithFoldAt, 0.5 to
/// 2.5 x its height in 2% steps, the lifted fold left out) whose fold line is edged at
/// min_support of its samples and reads the least contrast below `below`; false when none.
bool leastContrastFold(const LiftedShape& shape, const Camera& cam,
                       const Isometry3d& world_T_camera, const EdgelLookup& lookup,
                       const ContactContrast& contrast, int axis, double sign, double min_extent_m,
                       double min_support, double& below, LiftedShape& out) {
  bool found = false;
  for (int step = 0; step <= 100; ++step) {
    if (step == 25) continue;  // the lifted fold
    LiftedShape c;
    double support = 0, value = 0;
    if (!cuboidWithFoldAt(shape, cam, world_T_camera, axis, sign,
                          (0.5 + 0.02 * step) * shape.dimensions.z(), c) ||
        !(c.dimensions.minCoeff() >= min_extent_m))
      continue;
    if (foldReading(c, cam, lookup, contrast, axis, sign, support, value) &&
        support >= min_support && value < below) {
      below = value;
      out = c;
      found = true;
    }
  }
  return found;
}

/// `contrast` at the image of the object point `p` on a ground-contact outline running along
/// `along` (object frame), outwards from the image point `centre`; false when the point is
/// behind the camera.
bool contactSample(const LiftedShape& l, const Camera& cam, const ContactContrast& contrast,
                   const Eigen::Vector3d& p, const Eigen::Vector3d& along,
                   const Eigen::Vector2d& centre, double& value) {
  const Eigen::Vector3d a = l.camera_T_object * p, b = l.camera_T_object * (p + 1e-3 * along);
  if (a.z() < 1e-3 || b.z() < 1e-3) return false;
  const Eigen::Vector2d u = cam.project(a), tangent = cam.project(b) - u;
  if (!(tangent.norm() > 1e-9)) return false;
  Eigen::Vector2d outward = Eigen::Vector2d(-tangent.y(), tangent.x()).normalized();
  if (outward.dot(u - centre) < 0) outward = -outward;
  value = contrast(u, outward);
  return true;
}

/// Median `contrast` across the two silhouette generators (their ends left out) of the
/// cylinder `c`, outwards from its axis; -1 when it shows none or leaves the image plane.
double generatorContrast(const LiftedShape& c, const Camera& cam, const ContactContrast& contrast) {
  double phi = 0, half_angle = 0;
  if (!silhouetteGenerators(c, phi, half_angle)) return -1;
  const Eigen::Vector3d centre_camera = c.camera_T_object.translation();
  if (centre_camera.z() < 1e-3) return -1;
  const Eigen::Vector2d centre = cam.project(centre_camera);
  const double r = c.dimensions.x(), h = c.dimensions.y();
  std::vector<double> values;
  double value = 0;
  for (const double t : {phi - half_angle, phi + half_angle})
    for (int k = 2; k < 19; ++k) {
      const Eigen::Vector3d p(r * std::cos(t), r * std::sin(t), h * (k / 20.0 - 0.5));
      if (!contactSample(c, cam, contrast, p, Eigen::Vector3d::UnitZ(), centre, value)) return -1;
      values.push_back(value);
    }
  return median(values);
}

}  // namespace

bool polishFoldOnColour(LiftedShape& shape, const Camera& cam, const Isometry3d& world_T_camera,
                        const EdgelLookup& lookup, const ContactContrast& contrast,
                        double min_extent_m) {
  if (shape.type != ShapeType::Cuboid) return false;
  // On the playground, lifted folds on a print band read 1.0-1.8 and true folds 0.03-0.7 (a
  // face's margins share its colour, or the faces differ in saturation only); the true fold of
  // a band-closed flap reads 0.02-0.23 (typically under 0.1).
  constexpr double kMinLiftedContrast = 0.9, kMaxFoldContrast = 0.25, kMinSupport = 0.9;
  const Eigen::Vector3d eye = shape.camera_T_object.inverse().translation();
  double best = kMaxFoldContrast;
  LiftedShape best_shape;
  bool found = false;
  for (int axis = 0; axis < 2; ++axis)
    for (const double sign : {-1.0, 1.0}) {
      if (!faceSeen(shape.dimensions / 2, eye, axis, sign)) continue;
      double support = 0, lifted = 0;
      if (!foldReading(shape, cam, lookup, contrast, axis, sign, support, lifted) ||
          !(lifted >= kMinLiftedContrast))
        continue;  // no fold seen, or not a strong colour edge: as lifted
      found |= leastContrastFold(shape, cam, world_T_camera, lookup, contrast, axis, sign,
                                 min_extent_m, kMinSupport, best, best_shape);
    }
  if (found) shape = best_shape;  // a copy of `shape`: its reprojection error stays the lift's
  return found;
}

EdgeSupport cuboidEdgeSupport(const LiftedShape& shape, const Camera& cam,
                              const EdgelLookup& lookup, double max_px) {
  int hits[2] = {0, 0}, samples[2] = {0, 0};
  double distance_sum = 0;
  // A box reaching far past the image (an edge nearly through the camera plane) is no view to
  // judge; the bound also keeps the sample count small.
  const bool judged = sampleVisibleEdges(
      shape, cam, false, 2.0, 2.0 * (cam.width() + cam.height()),
      [&](const Eigen::Vector2d& u, const Eigen::Vector2d& dir, bool silhouette) {
        const int kind = silhouette ? 0 : 1;
        Eigen::Vector2d edgel;
        ++samples[kind];
        if (!lookup(u, dir, max_px, edgel)) return;
        ++hits[kind];
        distance_sum += std::fabs(Eigen::Vector2d(-dir.y(), dir.x()).dot(edgel - u));
      });
  EdgeSupport support;
  if (!judged) return support;
  support.silhouette = samples[0] ? double(hits[0]) / samples[0] : -1;
  support.inner = samples[1] ? double(hits[1]) / samples[1] : -1;
  const int total = samples[0] + samples[1];
  support.all = total ? double(hits[0] + hits[1]) / total : -1;
  if (hits[0] + hits[1]) support.mean_px = distance_sum / (hits[0] + hits[1]);
  return support;
}

bool cuboidWithExtentAt(const LiftedShape& shape, const Isometry3d& world_T_camera, int axis,
                        double sign, double extent, LiftedShape& out) {
  if (shape.type != ShapeType::Cuboid || (axis != 0 && axis != 1) ||
      (sign != 1.0 && sign != -1.0) || !(extent > 0) || !std::isfinite(extent))
    return false;
  const double half = shape.dimensions[axis] / 2;
  Eigen::Vector3d centre_object = Eigen::Vector3d::Zero();
  centre_object[axis] = sign * (half - extent / 2);
  out = shape;
  out.dimensions[axis] = extent;
  out.world_T_object.translation() = shape.world_T_object * centre_object;
  out.camera_T_object = world_T_camera.inverse() * out.world_T_object;
  return true;
}

bool resizeCuboidOnEdgeSupport(LiftedShape& shape, const Camera& cam,
                               const Isometry3d& world_T_camera, const EdgelLookup& lookup,
                               double min_extent_m) {
  if (shape.type != ShapeType::Cuboid) return false;
  // Playground (polished boxes, 2 px, edgels along the edge): accurate flaps' silhouettes are
  // 95% above 0.75, their inner edges above 0.82; the inaccurate ones' quartiles 0.58-0.67.
  constexpr double kTrigger = 0.7, kMinGain = 0.1, kMaxPx = 2.0;
  // The families, as multiples of the lifted extent and height, and their steps.
  constexpr double kMinDepth = 0.4, kMaxDepth = 1.6, kDepthStep = 0.02;
  constexpr double kMinFold = 0.5, kMaxFold = 2.0, kFoldStep = 0.025;
  const EdgeSupport lifted = cuboidEdgeSupport(shape, cam, lookup, kMaxPx);
  if (!(lifted.all >= 0)) return false;  // nothing of it to judge
  if (!(lifted.silhouette < kTrigger || (lifted.inner >= 0 && lifted.inner < kTrigger)))
    return false;
  const Eigen::Vector3d eye = shape.camera_T_object.inverse().translation();
  // Within max_px a run of neighbouring members is supported alike; less 0.01 x the mean
  // distance to the paired edgels (px, so at most 0.02), the middle of such a run scores best.
  auto score = [](const EdgeSupport& s) { return s.all - 0.01 * s.mean_px; };
  const double needed = lifted.all + kMinGain;
  double best = -INFINITY;
  LiftedShape best_shape;
  auto consider = [&](const LiftedShape& c) {
    if (!(c.dimensions.minCoeff() >= min_extent_m)) return;
    const EdgeSupport s = cuboidEdgeSupport(c, cam, lookup, kMaxPx);
    if (s.all >= needed && score(s) > best) {
      best = score(s);
      best_shape = c;
    }
  };
  for (int axis = 0; axis < 2; ++axis)
    for (const double sign : {-1.0, 1.0}) {
      if (!faceSeen(shape.dimensions / 2, eye, axis, sign)) continue;
      LiftedShape c;
      for (double f = kMinDepth; f <= kMaxDepth + 1e-9; f += kDepthStep)
        if (cuboidWithExtentAt(shape, world_T_camera, axis, sign, f * shape.dimensions[axis], c))
          consider(c);
      for (double f = kMinFold; f <= kMaxFold + 1e-9; f += kFoldStep)
        if (cuboidWithFoldAt(shape, cam, world_T_camera, axis, sign, f * shape.dimensions.z(), c))
          consider(c);
    }
  if (!std::isfinite(best)) return false;
  shape = best_shape;  // a copy of `shape`: its reprojection error stays the lift's
  return true;
}

double polishRadiusOnColour(LiftedShape& shape, const Camera& cam, const ContactContrast& contrast,
                            double min_contrast) {
  if (shape.type != ShapeType::Cylinder) return -1;
  const double r0 = shape.dimensions.x();
  std::vector<std::pair<double, double>> scan;  // radius, generator contrast
  double best = -1;
  for (double r = 0.9 * r0; r <= 1.35 * r0; r *= 1.01) {
    LiftedShape c = shape;
    c.dimensions.x() = r;
    scan.push_back({r, generatorContrast(c, cam, contrast)});
    best = std::max(best, scan.back().second);
  }
  if (!(best >= min_contrast)) return best;
  // Print inside the label scores high too; the silhouette is the outermost strong plateau.
  // The probe compares points 3 px either side, so the plateau straddles the silhouette by
  // about that much, and its middle is taken.
  constexpr double kStrong = 0.8;  // of the best
  int outer = -1;
  for (int i = 0; i < int(scan.size()); ++i)
    if (scan[size_t(i)].second >= kStrong * best) outer = i;
  int inner = outer;
  while (inner > 0 && scan[size_t(inner - 1)].second >= kStrong * best) --inner;
  const double r = std::sqrt(scan[size_t(inner)].first * scan[size_t(outer)].first);
  // Only a clearly wider can: on correctly lifted ones the plateau's middle lies within
  // 0-9% of the lift (playground), and growing them by that was a loss.
  if (r > 1.1 * r0) shape.dimensions.x() = r;
  return best;
}

double baseOutlineMedian(const LiftedShape& l, const Camera& cam, const ContactContrast& contrast) {
  const bool cuboid = l.type == ShapeType::Cuboid;
  const double z = -0.5 * (cuboid ? l.dimensions.z() : l.dimensions.y());
  const Eigen::Vector3d centre_camera = l.camera_T_object * Eigen::Vector3d(0, 0, z);
  if (centre_camera.z() < 1e-3) return -1;
  const Eigen::Vector2d centre = cam.project(centre_camera);
  constexpr int kSamples = 36;  // along a cylinder's rim, or along each edge of a cuboid's base
  std::vector<double> values;
  double value = 0;
  if (cuboid) {
    const Eigen::Vector3d half = l.dimensions / 2;
    const Eigen::Vector3d eye = l.camera_T_object.inverse().translation();
    for (const BoxEdge& edge : visibleBoxEdges(half, eye)) {
      if (edge.from.z() > -1 || edge.to.z() > -1) continue;  // not on the ground
      const Eigen::Vector3d p0 = edge.from.cwiseProduct(half), p1 = edge.to.cwiseProduct(half);
      for (int k = 2; k < kSamples - 1; ++k) {
        if (!contactSample(l, cam, contrast, p0 + (p1 - p0) * (double(k) / kSamples), p1 - p0,
                           centre, value))
          return -1;
        values.push_back(value);
      }
    }
  } else {
    double phi = 0, half_angle = 0;
    if (!silhouetteGenerators(l, phi, half_angle)) return -1;
    const double r = l.dimensions.x();
    for (int k = 1; k < kSamples; ++k) {
      const double t = phi - half_angle + 2 * half_angle * k / kSamples;
      if (!contactSample(l, cam, contrast, Eigen::Vector3d(r * std::cos(t), r * std::sin(t), z),
                         Eigen::Vector3d(-std::sin(t), std::cos(t), 0), centre, value))
        return -1;
      values.push_back(value);
    }
  }
  if (values.empty()) return -1;
  return median(values);
}

double polishBaseOnColour(LiftedShape& shape, const Camera& cam, const Isometry3d& world_T_camera,
                          const ContactContrast& contrast, double min_contrast) {
  if (shape.type == ShapeType::Cone) return -1;
  const double h0 = shape.type == ShapeType::Cuboid ? shape.dimensions.z() : shape.dimensions.y();
  double best = -1;
  LiftedShape best_shape;
  for (double h = 0.75 * h0; h <= 1.33 * h0; h *= 1.015) {
    LiftedShape c;
    if (!shapeWithTopAt(shape, world_T_camera, h, c)) continue;
    const double value = baseOutlineMedian(c, cam, contrast);
    if (value > best) best = value, best_shape = c;
  }
  // A cuboid's lift already fits its bottom corners, and its polish on the edges its bottom
  // edges; its base moves only when the lifted one shows no colour edge (3x less than the
  // best). Playground at 400 ms, flaps within 1 cm and 10%: always moved 105 of 151, moved at
  // 1.5x 124 of 159, at 3x 131 of 159 (127 of 160 unmoved). A cylinder's lift ends where the
  // edges end, which is not where its base is, and it always moves (at 3x 113 of 118 cylinders
  // within 1 cm and 10%, always 115 of 117, the heights 1-4% nearer).
  const double factor = shape.type == ShapeType::Cuboid ? 3 : 0;
  if (!(best >= min_contrast) || !(best >= factor * baseOutlineMedian(shape, cam, contrast)))
    return best;
  const double rms = shape.reprojection_rms_px;
  shape = best_shape;
  shape.reprojection_rms_px = rms;
  return best;
}

bool liftCone(const Shape2D& s, const std::vector<Ellipse>& ellipses, const Primitives& prim,
              const Camera& cam, const Isometry3d& world_T_camera, LiftedShape& out) {
  if (s.type != ShapeType::Cone || s.ellipses[0] < 0) return false;
  const Isometry3d camera_T_world = world_T_camera.inverse();
  const Ellipse& eb = ellipses[s.ellipses[0]];
  Eigen::Vector2d c;
  double r;
  if (!backProjectCircle(cam, camera_T_world, eb, 0, c, r)) return false;
  const double h =
      heightAlongVertical(cam, world_T_camera, Eigen::Vector3d(c.x(), c.y(), 0), s.apex);
  if (!(h > 1e-4)) return false;
  const auto pb = arcPoints(eb, prim, 80);
  Eigen::VectorXd p(4);
  p << c.x(), c.y(), r, h;
  auto residuals = [&](const Eigen::VectorXd& q, Eigen::VectorXd& res) {
    if (q[2] <= 0 || q[3] <= 0) return false;
    Eigen::Matrix3d Cb;
    if (!circleImageConic(cam, camera_T_world, q[0], q[1], q[2], 0, Cb)) return false;
    Eigen::Vector2d apex;
    if (!projectWorld(cam, camera_T_world, Eigen::Vector3d(q[0], q[1], q[3]), apex)) return false;
    res.resize(Eigen::Index(pb.size() + 2));
    for (size_t k = 0; k < pb.size(); ++k) res[Eigen::Index(k)] = sampson(Cb, pb[k]);
    res.tail<2>() = apex - s.apex;
    return res.allFinite();
  };
  const double rms = levenbergMarquardt(p, residuals);
  if (!std::isfinite(rms)) return false;
  out.type = ShapeType::Cone;
  out.world_T_object = worldTObject(p[0], p[1], p[3] / 2, 0);
  out.dimensions = Eigen::Vector3d(p[2], p[3], 0);
  out.reprojection_rms_px = rms;
  out.camera_T_object = camera_T_world * out.world_T_object;
  return true;
}

Mesh makeCone(float radius, float height, int segments) {
  if (!(radius > 0) || !(height > 0) || !std::isfinite(radius) || !std::isfinite(height))
    throw Error("makeCone: radius and height must be positive and finite");
  if (segments < 3) throw Error("makeCone: needs at least 3 segments");
  Mesh m;
  m.name = "cone";
  const uint32_t S = uint32_t(segments);
  for (uint32_t k = 0; k < S; ++k) {
    const double t = 2 * kPi * k / S;
    m.vertices.emplace_back(float(radius * std::cos(t)), float(radius * std::sin(t)),
                            -0.5f * height);
  }
  m.vertices.emplace_back(0.f, 0.f, 0.5f * height);   // apex: S
  m.vertices.emplace_back(0.f, 0.f, -0.5f * height);  // base centre: S + 1
  const std::array<Eigen::Vector2f, 3> no_uv{Eigen::Vector2f::Zero(), Eigen::Vector2f::Zero(),
                                             Eigen::Vector2f::Zero()};
  for (uint32_t k = 0; k < S; ++k) {  // counter-clockwise seen from outside
    const uint32_t k1 = (k + 1) % S;
    m.triangles.push_back({k, k1, S});
    m.triangle_uvs.push_back(no_uv);
    m.triangle_face.push_back(k);
    m.face_textured.push_back(false);
  }
  for (uint32_t k = 0; k < S; ++k) {
    m.triangles.push_back({S + 1, (k + 1) % S, k});
    m.triangle_uvs.push_back(no_uv);
    m.triangle_face.push_back(S);
  }
  m.face_textured.push_back(false);
  return m;
}

Mesh shapeMesh(const LiftedShape& shape, int segments) {
  switch (shape.type) {
    case ShapeType::Cuboid:
      return makeBox(shape.dimensions.cast<float>());
    case ShapeType::Cylinder:
      return makeCylinder(float(shape.dimensions.x()), float(shape.dimensions.y()), segments);
    case ShapeType::Cone:
      return makeCone(float(shape.dimensions.x()), float(shape.dimensions.y()), segments);
  }
  throw Error("shapeMesh: unknown shape type");
}

std::vector<cv::Point2f> imageSilhouette(const Mesh& mesh, const Isometry3d& camera_T_object,
                                         const Camera& camera) {
  std::vector<cv::Point2f> points, hull;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    const Eigen::Vector2d p = camera.project(camera_T_object * v.cast<double>());
    points.emplace_back(float(p.x()), float(p.y()));
  }
  if (points.size() >= 3) cv::convexHull(points, hull);
  return hull;
}

bool hiddenBehind(const Silhouette& back, const Silhouette& front) {
  if (!(front.depth < back.depth) || back.hull.size() < 3 || front.hull.size() < 3) return false;
  const double area = cv::contourArea(back.hull);
  std::vector<cv::Point2f> overlap;
  return area > 0 && cv::intersectConvexConvex(back.hull, front.hull, overlap) > 0.5 * area;
}

}  // namespace blort::detector
