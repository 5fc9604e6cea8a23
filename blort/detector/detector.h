#pragma once
// Public API of the basic-shape detector: finds cuboids, cylinders and cones standing on a known
// ground plane in one image, by anytime incremental perceptual grouping, and returns each as a
// closed 3D mesh with camera_T_object ready for the tracker.
//
//   blort::detector::Detector det(camera);
//   auto result = det.detect(image, world_T_camera);          // runs config.budget_ms
//   // or, anytime:
//   auto session = det.start(image, world_T_camera);
//   session.runUntil(150); auto early = session.result();
//   session.runUntil(400); auto later = session.result();
#include <memory>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/detector/grouping.h"
#include "blort/detector/lifting.h"
#include "blort/detector/primitives.h"

namespace blort::detector {

/// Detector parameters. load() reads the same names from an OpenCV FileStorage YAML; every
/// field is optional there.
struct DetectorConfig {
  PrimitiveOptions primitives;
  GroupingOptions grouping;
  double budget_ms = 300;  ///< budget_ms: processing time per image incl. edge detection
  int target_shapes = 0;   ///< target_shapes: stop early once this many shapes are found (0: off)
  /// max_search_steps: stop once the search lines have grown this many pixels in all (0: off),
  /// a budget that gives the same result on every machine (tests, reproducible benchmarks).
  int max_search_steps = 0;
  /// max_reprojection_px: a hypothesis is kept only when its 3D model on the ground plane
  /// reprojects onto its image evidence with at most this RMS error (pixels).
  double max_reprojection_px = 2.5;
  /// min_outline_support: a cuboid is kept only when edgels (within 3 px) support at least
  /// this share of its projected outline; its significance is scaled by that share.
  double min_outline_support = 0.7;
  /// min_cuboid_score: a cuboid is kept only with a significance (closeness^2 x parallelism x
  /// the grouping's factor x outline support) of at least this: the weakest explanations of
  /// a few lines are what the search hallucinates late. Playground at 400 ms: one of 256 true
  /// cuboids scored below 0.15 (a folded outline), 7 of 22 false ones did (sheets and mats
  /// with a line at a corner, mostly as one face and a hanging edge); TP / FP 367 / 35 at 0,
  /// 366 / 28 at 0.15, 359 / 26 at 0.2.
  double min_cuboid_score = 0.15;
  /// min_round_score: the same floor for cylinders and cones (significance x round outline
  /// support). Playground at 400 ms: the five true positives below 0.12 (one-rim cylinders
  /// whose side lines ran on into the contact shadow or a neighbour) were all lifted 19-47% off
  /// in size, and five false positives scored below it (discs printed on the ground, cones
  /// from a rim and two stray lines): TP / FP 396 / 30 -> 391 / 25 with the TPs within 1 cm
  /// and 10% unchanged (325); 0.15: 390 / 25, 324.
  double min_round_score = 0.12;
  /// min_top_edge_score: the floor for one-face cuboids (a top quad and one vertical edge
  /// hanging from it, the grouping with the least evidence). Playground at 400 ms: its 14 true
  /// positives scored 0.29-0.40, three of its five false positives (sheets and mats with a line
  /// at a corner) 0.20-0.22; TP / FP 391 / 25 -> 391 / 22.
  double min_top_edge_score = 0.25;
  /// min_outline_contrast: outline samples without an edgel count against a cuboid only where
  /// the smoothed image differs across the outline by at least this many grey levels (0..255)
  /// 4 px either side, i.e. where an edge could have been seen (a dark side over its dark
  /// contact shadow shows none), as long as most of the outline is observable; 0 counts them
  /// all.
  double min_outline_contrast = 8;
  /// min_round_outline_support: the same for cylinders (top rim, silhouette generators, near
  /// half of the bottom rim) and cones (generators, visible base rim). Stricter than for
  /// cuboids: a round outline is smooth and fully edged on a real object, while an ellipse
  /// from a print or a sheet joined to two unrelated lines matches it only in part.
  /// Playground at 400 ms, cylinders (one rim) TP / FP: 0.7: 86 / 35; 0.8: 84 / 30;
  /// 0.9: 88 / 15.
  double min_round_outline_support = 0.9;
  /// max_edge_continuation: a cuboid is dropped when image edges run on where it must end,
  /// more than this share on average (within 2 px, over 30% of each edge's image length):
  /// below the ground corners of its vertical silhouette edges (its bottom is then a printed
  /// band or shading edge partway down a taller object) or beyond the silhouette ends of its
  /// visible bottom edges (an occluder's edge hides the real bottom); a cylinder likewise
  /// below its silhouette generators (one-rim cylinders 92 / 27 -> 101 / 14). For cuboids
  /// with a closed side quad (flaps, three-face cuboids) the vertical edges are judged by
  /// max_closed_side_continuation instead. 1 disables. Cuboids, playground at 400 ms, an
  /// early version: 218 TP / 101 FP without; vertical edges only: 219 / 89 at 0.75 (0.5:
  /// 204 / 91, 0.7: 217 / 89, 0.8: 218 / 92); both: 220 / 84 at 0.75 (0.6: 216 / 86, 0.85:
  /// 218 / 85).
  double max_edge_continuation = 0.75;
  /// max_single_edge_continuation: the same test on the single edge that runs on most. A flap
  /// whose side closed at a printed line has one silhouette edge running on fully below its
  /// "ground" corner while the other, against its own shaded face, does not, so the mean
  /// stays under max_edge_continuation. Applied to each edge group (vertical, bottom,
  /// cylinder generators). 1 disables. Playground at 400 ms, vertical edges only: off 302 TP /
  /// 75 FP; 0.8: 289 / 61; 0.9: 301 / 59; 0.95: 302 / 59; every group at 0.9: 297 / 51.
  double max_single_edge_continuation = 0.9;
  /// max_closed_side_continuation: a cuboid with a closed side quad is dropped only when one
  /// of its vertical silhouette edges runs on below its ground corner over more than this
  /// share (the side closed at a printed band or a shading step, not at the ground). Its side
  /// has found its bottom edge, and below that contact shadows and ground print run on as
  /// often for real boxes as for wrong ones. Playground at 400 ms: the mean and single-edge
  /// tests as for the others 331 TP / 39 FP; this test at 0.9: 336 / 39, 0.99: 338 / 39; no
  /// vertical test for them: 345 / 40, but then a textured cube's side closed at its printed
  /// frame outranks the cube (Detector.RenderedCubeOnTheGroundIsDetectedAndLifted).
  double max_closed_side_continuation = 0.99;
  /// taller_min_support, taller_min_ratio: an unmasked cuboid is reported as a masked one with
  /// the same top face in the image (corners within 10% of its shortest top side, >= 4 px)
  /// instead when that one is at least taller_min_ratio x as tall, has an outline support of at
  /// least taller_min_support and within 0.03 of the winner's, and less image edge running on
  /// below its vertical silhouette edges: the winner's bottom was then a printed band or a
  /// shading step partway down the box. taller_min_support > 1 disables. Playground at 400 ms:
  /// off 297 TP / 49 FP; ratio 1.12: 302 / 45, 1.25: 304 / 42, 1.5: 308 / 37, 2: 308 / 38;
  /// support 0.85 / 0.9 / 0.95 made no difference (with the winner's support as a hard floor:
  /// 305 / 44, since the band quad's closed outline is often fully supported).
  double taller_min_support = 0.95;
  double taller_min_ratio = 1.5;
  /// flap_reprojection_factor: two-face cuboids (top + one side) must fit within this fraction
  /// of max_reprojection_px.
  double flap_reprojection_factor = 0.5;
  /// top_edge_reprojection_factor: one-face cuboids (a top and one vertical edge hanging from
  /// it) must fit within this fraction of max_reprojection_px. Their fit has the fewest
  /// redundant observations (four top corners and one base point for six parameters), and
  /// real boxes fit them to 0.1-0.2 px where printed quads on the ground with a stray line
  /// mostly reach 0.4-1.2 px (docs/detector.md, for the measured variants).
  double top_edge_reprojection_factor = 0.16;
  /// Rim-only cylinders (GroupingOptions::rim_only_cylinders): a top rim fixes a cylinder only
  /// up to its height, which is searched from min_size_m to max_size_m in 2% steps; each
  /// height's outline (rim, generators, near half of the bottom rim) is scored by edgels within
  /// 3 px that also run along it (gradient within rim_only_orientation_deg of the outline's
  /// normal: a textured ground has edgels everywhere, but not along a cylinder's silhouette),
  /// heights whose generators run on below their feet (a printed band) are skipped, and the
  /// tallest within 0.02 of the best score is taken if that best score is at least
  /// rim_only_min_support. The fit must then be within rim_only_reprojection_factor x
  /// max_reprojection_px: the base points come from the search, so the residual is the rim's
  /// own, which is an exact conic on a real rim (true ones 0.24-0.37 px on the playground,
  /// prints and clutter mostly 0.3-2.4 px). Playground at 400 ms (TP / FP; without rim-only
  /// cylinders 369 / 28): orientation off, no band skip: 378 / 80; 25 deg: 372 / 43; with the
  /// band skip 377 / 34; with the grouping factor 0.3 instead of 0.5 381 / 33; fit bound 0.4 px:
  /// 381 / 30; min support 0.8 instead of 0.7: 380 / 28.
  double rim_only_orientation_deg = 25;
  double rim_only_min_support = 0.8;
  double rim_only_reprojection_factor = 0.16;
  /// polish_on_edges: a cuboid that passed every test is polished on the image edges before it
  /// is reported (polishCuboidOnEdges: all its visible edges, also those its hypothesis did
  /// not group, paired with the edgels running along them). The lift fits only the grouped
  /// corners, so a flap's unseen depth or a height taken at a shadow's edge stays off by
  /// 10-30%.
  int polish_on_edges = 1;
  /// fold_from_colour: after that polish, a cuboid whose fold between top and a seen side is
  /// a strong colour edge (a printed band across a box seen face-on, where every fold height
  /// gives nearly the same outline) has its fold re-read where the family of equally
  /// consistent boxes has a fold line of pure shading (polishFoldOnColour), and is polished
  /// again there (read on the lift itself when polish_on_edges is 0). 0: off. Colour input
  /// only. Playground at 400 ms, TPs within 1 cm and 10%: 368 of 406 -> 379 of 405.
  int fold_from_colour = 1;
  /// cuboid_from_support: then a polished cuboid whose silhouette or inner edges have edgels
  /// along them at under 70% of their samples is re-searched among the boxes keeping one of
  /// its seen vertical faces (that face's depth, its fold height) for the best-supported one
  /// (resizeCuboidOnEdgeSupport), and polished again. 0: off (needs polish_on_edges).
  /// Playground at 400 ms, TPs within 1 cm and 10%: 379 -> 385 of 405.
  int cuboid_from_support = 1;
  /// base_from_colour: a reported shape's height is re-read where its base shows the
  /// strongest colour contrast to the ground (polishBaseOnColour), not a change of brightness
  /// alone: a contact shadow continues the silhouette below the base and a printed band draws
  /// an outline above it, and the lift's height ended at either (cylinders 15-25% too tall).
  /// Bit 1: cylinders, bit 2: cuboids (3: both, 0: off). Colour input only; a grey image is
  /// lifted as before. Playground at 400 ms, TPs within 1 cm and 10% size: off 323 of 390,
  /// cylinders 351 of 392, both 355 of 391 (cylinders 115 of 120, flaps 131 of 159). A
  /// cylinder's radius is re-read first at the colour edge of its silhouette
  /// (polishRadiusOnColour: a printed ring on the cap grouped as its top rim): one more
  /// playground cylinder within 10%, single cans 18 -> 19 of 20.
  int base_from_colour = 3;
  /// min_base_contrast: a shape whose base is read (base_from_colour) is reported only if, at
  /// some height its top allows, the base differs from the ground in colour by at least this
  /// median log-chromaticity contrast (0: off). Playground at 400 ms: every true positive
  /// 0.07 or more, two false positives 0.009-0.01 (a one-face cuboid from a cube's top and a
  /// ground line, a rim printed on the ground): 392 / 20 -> 392 / 18; one-colour playground
  /// 359 / 22 -> 359 / 19. An object whose base has the ground's colour (a green box on a
  /// green table) is dropped too, so the floor sits well below the true bases seen.
  double min_base_contrast = 0.03;
  /// max_ground_difference: a shape is reported only if the image just outside its base looks
  /// like the ground around it: the median log-chromaticity distance between the points 4 px
  /// outside its base outline and the ground's median colour on a ring around it is at most
  /// this (0: off; colour input only). Outside a base that is really a printed band (a flap
  /// closed at a band, a can's label read as its foot) lies more of the object. Playground:
  /// TPs within 1 cm and 10% reach 0.50, most false positives on a band or a mat 0.6-1.1;
  /// at 400 ms 392 / 18 -> 389 / 15 (the TPs lost were mostly lifted wrong), at 150 ms
  /// 384 / 18 -> 387 / 12; 0.5: 386 / 15, one-colour playground 359 / 19 -> 354 / 13.
  double max_ground_difference = 0.6;
  double min_size_m = 0.015;  ///< min_size_m: smallest accepted extent / diameter / height
  double max_size_m = 1.0;    ///< max_size_m: largest accepted extent / diameter / height
  int mesh_segments = 32;     ///< mesh_segments: side faces of cylinder and cone meshes
  /// Throws blort::Error naming the file/field on unreadable files or out-of-range values.
  static DetectorConfig load(const std::string& path);
  void validate() const;
};

/// One detected object.
struct DetectedShape {
  ShapeType type = ShapeType::Cuboid;
  Isometry3d camera_T_object = Isometry3d::Identity();  ///< object origin at the shape centre
  Isometry3d world_T_object = Isometry3d::Identity();
  Eigen::Vector3d dimensions = Eigen::Vector3d::Zero();  ///< see LiftedShape
  double score = 0;                                      ///< significance of the 2D hypothesis
  double found_ms = 0;         ///< processing time at which it was first hypothesised
  double reprojection_px = 0;  ///< RMS of the 3D fit
  Mesh mesh;                   ///< closed triangle mesh in the object frame
  Shape2D image_shape;         ///< the 2D hypothesis (for overlays)
};

/// What one detection run produced (at the moment result() was taken).
struct DetectionResult {
  std::vector<DetectedShape> shapes;  ///< unmasked, ranked by decreasing score
  double elapsed_ms = 0;              ///< processing time so far
  long long search_steps = 0;         ///< search-line pixels drawn
  size_t lines = 0, arcs = 0, junctions = 0, quads = 0, ellipses = 0;
  size_t hypotheses = 0;  ///< shapes formed (masked ones included) that lifted to 3D
};

class Detector;

/// An anytime detection on one image: grows the grouping on demand, results at any moment.
class DetectionSession {
 public:
  /// Continues processing until `total_ms` since the session started (edge detection
  /// included), until the configured target count is reached or until max_search_steps have
  /// been grown. Returns false when all search lines have left the image (nothing more can be
  /// found).
  bool runUntil(double total_ms);
  /// Ranked, masked, 3D-lifted shapes found so far.
  DetectionResult result() const;
  double elapsedMs() const;
  const Grouper& grouper() const;
  const Primitives& primitives() const;

  DetectionSession(DetectionSession&&) noexcept;
  DetectionSession& operator=(DetectionSession&&) noexcept;
  ~DetectionSession();

 private:
  friend class Detector;
  struct State;  // heap-allocated so the grouper's callbacks survive moves of the session
  DetectionSession(const Detector& detector, const cv::Mat& image,
                   const Isometry3d& world_T_camera);
  std::unique_ptr<State> state_;
};

/// Basic-shape detector for one camera.
class Detector {
 public:
  explicit Detector(const Camera& camera, const DetectorConfig& config = {});
  /// Starts an anytime session: edge detection and segmentation happen here. The image is BGR or
  /// grey, of the camera's size, already undistorted. world_T_camera: camera pose over the
  /// ground (world z = 0 is the ground, z up). Throws blort::Error on bad input.
  DetectionSession start(const cv::Mat& image, const Isometry3d& world_T_camera) const;
  /// start() + runUntil(config.budget_ms) + result().
  DetectionResult detect(const cv::Mat& image, const Isometry3d& world_T_camera) const;

  const Camera& camera() const { return camera_; }
  const DetectorConfig& config() const { return config_; }

 private:
  Camera camera_;
  DetectorConfig config_;
};

/// Reads world_T_camera (4x4 opencv-matrix, rigid) from an OpenCV FileStorage YAML file; throws
/// blort::Error naming the file and the problem.
Isometry3d loadWorldTCamera(const std::string& path);
/// Writes `world_T_camera` in the same format.
void saveWorldTCamera(const std::string& path, const Isometry3d& world_T_camera);

/// Draws the detected shapes (projected 3D wire frames, labels) over the image (BGR copy).
cv::Mat drawDetections(const cv::Mat& image, const Camera& camera, const DetectionResult& result,
                       const Primitives* primitives = nullptr);

}  // namespace blort::detector
