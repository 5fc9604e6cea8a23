#pragma once
// From 2D shape hypotheses to 3D objects standing on the ground plane (world z = 0, z up):
// view rays are intersected with the plane for position and unambiguous size, the unseen back
// is filled in by symmetry, and the result is refined by minimising the reprojection error.
#include <Eigen/Core>
#include <functional>
#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/detector/grouping.h"

namespace blort::detector {

/// A shape lifted to 3D. Object frame: origin at the shape's centre, z along the world's up
/// axis; for cuboids x and y along the box edges.
struct LiftedShape {
  ShapeType type = ShapeType::Cuboid;
  Isometry3d camera_T_object = Isometry3d::Identity();
  Isometry3d world_T_object = Isometry3d::Identity();
  /// Cuboid: x, y, z extents; cylinder and cone: radius, height, 0 (metres).
  Eigen::Vector3d dimensions = Eigen::Vector3d::Zero();
  double reprojection_rms_px = 0;  ///< of the fitted 3D model against the image evidence
};

/// Intersection of the view ray through pixel `uv` with the plane z = z_world; false when the
/// ray is parallel to it or the point lies behind the camera.
bool intersectGround(const Camera& camera, const Isometry3d& world_T_camera,
                     const Eigen::Vector2d& uv, double z_world, Eigen::Vector3d& point_world);

/// Lifts a cuboid from its three faces (the first corner of each is the shared inner vertex):
/// tries each face as the top and both orders of the sides, initialises from the ground
/// intersection of the three visible bottom corners and refines x, y, yaw, extents by
/// Levenberg-Marquardt on the seven visible vertices. A two-face shape (face_count 2) is lifted
/// as top + one side from its six vertices. False when no labelling gives a box.
bool liftCuboid(const Shape2D& shape, const Camera& camera, const Isometry3d& world_T_camera,
                LiftedShape& out);
/// An edge of a box centred at its origin, its end corners as signs: multiples (+-1) of the
/// half extents along each axis.
struct BoxEdge {
  Eigen::Vector3d from, to;
  bool silhouette = false;  ///< between a face towards the camera and one away from it
};

/// The edges of a box with half extents `half` (centred at its origin) that a camera at `eye`
/// (same frame) sees: between two faces of which at least one faces the camera; inner edges
/// (both faces towards it) have silhouette = false. Along x, then y, then z.
std::vector<BoxEdge> visibleBoxEdges(const Eigen::Vector3d& half, const Eigen::Vector3d& eye);

/// True when a camera at `eye` (in the frame of a box centred at its origin with half extents
/// `half`) sees the box's face on `axis` (0: x, 1: y, 2: z) at `sign` (+1 / -1) from the front.
inline bool faceSeen(const Eigen::Vector3d& half, const Eigen::Vector3d& eye, int axis,
                     double sign) {
  return sign * eye[axis] > half[axis];
}

/// Calls sample(point, direction, silhouette) along the visible edges (visibleBoxEdges) of the
/// cuboid `box` as they project, only its silhouette edges when silhouette_only: on the edges
/// projected at least 10 px long, every step_px from 10% to 90% of their length, `direction`
/// the edge's unit image direction. Returns false (after the samples taken so far) when such an
/// edge has an end behind the camera or projects longer than max_len_px: no view to judge.
template <class Sample>
bool sampleVisibleEdges(const LiftedShape& box, const Camera& camera, bool silhouette_only,
                        double step_px, double max_len_px, Sample&& sample) {
  const Eigen::Vector3d half = box.dimensions / 2;
  for (const BoxEdge& edge : visibleBoxEdges(half, box.camera_T_object.inverse().translation())) {
    if (silhouette_only && !edge.silhouette) continue;
    const Eigen::Vector3d c0 = box.camera_T_object * edge.from.cwiseProduct(half),
                          c1 = box.camera_T_object * edge.to.cwiseProduct(half);
    if (c0.z() < 1e-3 || c1.z() < 1e-3) return false;
    const Eigen::Vector2d u0 = camera.project(c0), u1 = camera.project(c1);
    const double len = (u1 - u0).norm();
    if (len < 10) continue;
    if (!(len <= max_len_px)) return false;
    const Eigen::Vector2d dir = (u1 - u0) / len;
    for (double t = 0.1; t <= 0.9; t += step_px / len)
      sample(Eigen::Vector2d(u0 + t * (u1 - u0)), dir, edge.silhouette);
  }
  return true;
}

/// The image edgel an outline sample corresponds to: given a projected outline point and the
/// outline's unit image direction there, sets `edgel` (pixels) and returns true when an edgel
/// running along that direction lies within `max_px`.
using EdgelLookup =
    std::function<bool(const Eigen::Vector2d& point, const Eigen::Vector2d& direction,
                       double max_px, Eigen::Vector2d& edgel)>;

/// Polishes a lifted cuboid on the image edges, ICP-style: every visible edge of the box (its
/// silhouette and the inner edges between seen faces, also those its hypothesis did not group)
/// is sampled every 3 px, each sample is paired with the edgel along it (`lookup`, within 4,
/// then 3, then 2 px), and centre, yaw and extents are refined by Levenberg-Marquardt on the
/// point-to-edge distances, tethered weakly to the start's projected corners. Returns the
/// number of paired samples of the last round, or 0 when `shape` was left as it was: fewer
/// than `min_pairs` samples paired up, or an extent would change by more than 30% (the polish
/// locked onto other edges). The reported reprojection_rms_px stays the lift's.
int polishCuboidOnEdges(LiftedShape& shape, const Camera& camera, const Isometry3d& world_T_camera,
                        const EdgelLookup& lookup, int min_pairs = 12);

/// Lifts a cylinder from its two ellipses: the bottom one back-projected onto the ground gives
/// centre and radius, the top one the height; refined on the arcs' edgels (Sampson distance to
/// the projected rims). Tries both ellipses as the bottom.
bool liftCylinder(const Shape2D& shape, const std::vector<Ellipse>& ellipses,
                  const Primitives& primitives, const Camera& camera,
                  const Isometry3d& world_T_camera, LiftedShape& out);
/// The cylinder of height `height` (metres) whose top rim projects to `top`: the ellipse read
/// as a circle in the plane z = height, the base on the ground below it. A top rim alone fixes
/// a cylinder only up to this height (a scale about the camera centre). False when the ellipse
/// is no circle's image in that plane.
bool cylinderFromTopRim(const Ellipse& top, double height, const Camera& camera,
                        const Isometry3d& world_T_camera, LiftedShape& out);
/// Where a lifted cylinder's or cone's two silhouette generators touch its base rim, as polar
/// angles phi +- half_angle in the object frame (phi: azimuth of the camera). For a cylinder
/// the view ray grazes the side there (cos = r / d); for a cone the tangent plane along the
/// generator contains the eye, n(t) . (eye - B(t)) = 0 with n(t) ~ (h cos t, h sin t, r).
/// False when the camera is over the top (d <= r) or a cone shows no generators (seen from
/// above its apex cone); half_angle is then pi.
bool silhouetteGenerators(const LiftedShape& shape, double& phi, double& half_angle);
/// The cylinder or cuboid whose top (rim or face) projects where `shape`'s does, `height`
/// (metres) tall: a top alone fixes the object only up to a scale about the camera centre
/// (cylinderFromTopRim), so its centre and horizontal extents scale with the top's distance
/// from the camera; orientation is kept. False for a cone, or when the camera is not above
/// both tops.
bool shapeWithTopAt(const LiftedShape& shape, const Isometry3d& world_T_camera, double height,
                    LiftedShape& out);

/// The cuboid, `height` (metres) tall, that keeps the bottom edge of `shape`'s vertical face on
/// `axis` (0: x, 1: y) at `sign` (+1 / -1, object frame), its yaw and width, and its top's
/// far edge (opposite that face) on the image line where it projects (the view ray of that
/// edge's middle meets the plane z = height there): where the fold between the top and that
/// face lies is what a box seen face-on leaves open. False when the far edge projects from
/// behind the camera, its view ray does not reach that height, or meets it at or in front of
/// the face (no depth left).
bool cuboidWithFoldAt(const LiftedShape& shape, const Camera& camera,
                      const Isometry3d& world_T_camera, int axis, double sign, double height,
                      LiftedShape& out);

/// Contrast across a ground-contact outline point `point` (pixels), between the image a few
/// pixels inside and outside along the unit image direction `outward`, in a measure that a
/// shadow (a darkening of the ground) does not produce; 0 where it cannot be measured.
using ContactContrast =
    std::function<double(const Eigen::Vector2d& point, const Eigen::Vector2d& outward)>;

/// Median of `contrast` along where a lifted cylinder or cuboid meets the ground in the image,
/// outwards from the base's projected centre: a cylinder's or cone's base rim between the feet
/// of its silhouette generators (35 samples), a cuboid's visible bottom edges (33 samples
/// each, the ends left out); -1 when none is visible or the base leaves the image plane.
double baseOutlineMedian(const LiftedShape& shape, const Camera& camera,
                         const ContactContrast& contrast);

/// Re-reads a lifted cylinder's or cuboid's height where its base meets the ground. Along the
/// family its top allows (shapeWithTopAt, 0.75 to 1.33 x the lifted height in 1.5% steps) the
/// base's visible outline (a cylinder's near half rim, a cuboid's visible bottom edges) is
/// sampled (35 points on a rim, 33 on each edge, their ends left out) and scored by the median
/// `contrast` across it; the height whose base scores highest is taken when that median is at least
/// `min_contrast`, and for a cuboid 3x the lifted base's. Edge evidence alone cannot place a base
/// that stands on its own contact shadow: the shadow's edge continues the silhouette and draws an
/// outline of its own below the base, and a printed band draws one above it. Object against ground
/// differs in colour; shadow against ground does not. Returns the highest median contrast over
/// the family (whether or not `shape` moved to it), -1 when no height could be measured (a
/// cone, a base off the image plane). The reported reprojection_rms_px stays the lift's.
double polishBaseOnColour(LiftedShape& shape, const Camera& camera,
                          const Isometry3d& world_T_camera, const ContactContrast& contrast,
                          double min_contrast);

/// Re-reads where a lifted cuboid's top meets a seen vertical face when the lifted fold is a
/// strong colour edge. A box seen nearly face-on shows nearly the same outline for every fold
/// height along its front (cuboidWithFoldAt: the front's bottom edge and the top's far edge
/// stay on their image lines), so a flap whose top closed at a printed band across its front
/// lifts too deep and too low, and the edges cannot tell (their fit differs by a fraction of
/// a pixel; polished at each fold height, the band's box often fits better). Colour can: where
/// the same material bends over a fold, only the shading changes, so log chromaticity is the
/// same either side (`contrast`, as for a contact shadow), while a band is printed in another
/// colour. When the lifted fold's median `contrast` is at least 0.9, the fold heights 0.5 to
/// 2.5 x the lifted one (2% steps) whose fold line has edgels (`lookup`, within 1.5 px) at 90%
/// of its samples are read (only where the contrast probes lie inside the image), and the one
/// of least contrast, if under 0.25, becomes the shape (every extent at least min_extent_m;
/// its reprojection_rms_px stays the lift's). Returns true when the shape moved. A box whose
/// top and front differ in colour at the fold itself is left as lifted.
bool polishFoldOnColour(LiftedShape& shape, const Camera& camera, const Isometry3d& world_T_camera,
                        const EdgelLookup& lookup, const ContactContrast& contrast,
                        double min_extent_m);

/// Share of a cuboid's visible edges' samples (edges projected at least 10 px long, sampled
/// every 2 px, their ends left out) that `lookup` pairs with an edgel running along them within
/// max_px: silhouette edges, inner edges, all; -1 where there are none, all of them -1 when the
/// box leaves the image plane or an edge projects longer than twice the image's width plus
/// height. mean_px: the paired samples' mean distance to their edgels across the edge (pixels;
/// 0 when none paired).
struct EdgeSupport {
  double silhouette = -1, inner = -1, all = -1;
  double mean_px = 0;
};
EdgeSupport cuboidEdgeSupport(const LiftedShape& shape, const Camera& camera,
                              const EdgelLookup& lookup, double max_px);
/// The cuboid that keeps `shape`'s vertical face (axis 0: x, 1: y; sign +1 / -1, object frame)
/// where it is, and everything else but its extent along `axis`, which becomes `extent`
/// (metres): the face's depth. False for a shape that is no cuboid, another axis or sign, or an
/// extent that is not positive and finite.
bool cuboidWithExtentAt(const LiftedShape& shape, const Isometry3d& world_T_camera, int axis,
                        double sign, double extent, LiftedShape& out);
/// Re-searches a polished cuboid whose edges the image does not show. A lift fits only the
/// grouped corners, and a flap's top can close at the wrong line: at a neighbouring face of the
/// same shade (a cube lifted 72% too deep) or at a printed band (the fold family of
/// cuboidWithFoldAt). When under 70% of its silhouette samples or of its inner edges' samples
/// have an edgel along them (cuboidEdgeSupport, within 2 px), the boxes that keep one of its
/// seen vertical faces are scored by the same support: that face's depth 0.4 to 1.6 x the
/// lifted extent in 2% steps (cuboidWithExtentAt) and its fold family at 0.5 to 2 x the lifted
/// height in 2.5% steps. Of those whose share is at least 0.1 above the lift's (every extent at
/// least min_extent_m), the one of the highest share less 0.01 x its mean edgel distance (px:
/// the middle of a run of members within the 2 px) becomes the shape; reprojection_rms_px stays
/// the lift's. Returns true when the shape moved; false also when nothing of the lift can be
/// judged (no edge projects 10 px long).
bool resizeCuboidOnEdgeSupport(LiftedShape& shape, const Camera& camera,
                               const Isometry3d& world_T_camera, const EdgelLookup& lookup,
                               double min_extent_m);

/// Re-reads a lifted cylinder's radius (centre and height kept) at the colour edge of its
/// silhouette: a printed ring on the cap, concentric with the rim, can be grouped as the top
/// rim, and the can is then lifted 15-35% too narrow. The two silhouette generators are
/// sampled for radii 0.9 to 1.35 x the lifted one (1% steps), each scored by the median
/// `contrast` across them; print inside the label scores high too, so the outermost plateau
/// of scores within 0.8 of the best is the silhouette, and its middle is taken when it is more
/// than 1.1 x the lifted radius and the best reaches `min_contrast`. Returns the best score,
/// -1 when the shape is no cylinder or shows no generators.
double polishRadiusOnColour(LiftedShape& shape, const Camera& camera,
                            const ContactContrast& contrast, double min_contrast);

/// Lifts a cone from its base ellipse (on the ground) and apex.
bool liftCone(const Shape2D& shape, const std::vector<Ellipse>& ellipses,
              const Primitives& primitives, const Camera& camera, const Isometry3d& world_T_camera,
              LiftedShape& out);

/// Closed cone mesh: base disc (one polygon) at z = -height/2, apex at +height/2, `segments`
/// side faces; untextured.
Mesh makeCone(float radius, float height, int segments);
/// The closed mesh of a lifted shape in its object frame.
Mesh shapeMesh(const LiftedShape& shape, int segments = 32);

/// A reported shape's outline in the image and its distance from the camera (metres).
struct Silhouette {
  std::vector<cv::Point2f> hull;  ///< convex, pixels
  double depth = 0;
};

/// Convex hull of the projected mesh (pixels).
std::vector<cv::Point2f> imageSilhouette(const Mesh& mesh, const Isometry3d& camera_T_object,
                                         const Camera& camera);

/// True when most of `back` (more than half its area) lies inside `front` and `front` is
/// nearer to the camera: standing behind it, the shape could not have been seen, and its image
/// evidence belongs to the front one. Typically a short box lifted from a true box's top and a
/// printed band on its side: through the same top face it lands farther back on the ground,
/// so the two footprints do not overlap.
bool hiddenBehind(const Silhouette& back, const Silhouette& front);

}  // namespace blort::detector
