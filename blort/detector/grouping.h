#pragma once
// Incremental perceptual grouping (Zillich-style indexing in the image): search lines grown
// pixel by pixel from segment ends into an index image create junctions; junctions trigger
// closures, rectangles, ellipses, and in turn cuboids, cylinders and cones. Anytime: run() can
// stop at any moment and the ranked, masked shapes found so far are available.
#include <Eigen/Core>
#include <array>
#include <chrono>
#include <deque>
#include <functional>
#include <queue>
#include <set>
#include <unordered_set>
#include <vector>

#include "blort/detector/primitives.h"

namespace blort::detector {

/// Kinds of pairwise junctions between primitives.
enum class JunctionType {
  L,          ///< two line ends meeting at a corner
  Collinear,  ///< two line ends continuing each other
  T,          ///< a line end running into the body of another line
  ArcArc,     ///< two arc ends meeting (candidates for one ellipse)
  Ellipse,    ///< a line end meeting a major-axis vertex of an ellipse
};

/// A junction between element a (end ea) and element b (end eb). For Ellipse junctions a is the
/// ellipse and ea its vertex (0/1), b the line and eb its end; for T junctions b is the line
/// whose body was hit (eb = -1).
struct Junction {
  JunctionType type;
  int a, ea, b, eb;
  Eigen::Vector2d point;  ///< corner / meeting point (pixels)
  double gap = 0;         ///< pixels the primitives had to be extended to meet
  bool split = false;     ///< Collinear between two pieces of one bent edge (joinBentPieces)
};

/// A closed convex contour of four sides (a perspective image of a rectangle).
struct Quad {
  std::array<Eigen::Vector2d, 4> corners{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero(),
                                         Eigen::Vector2d::Zero(),
                                         Eigen::Vector2d::Zero()};  ///< in contour order
  std::vector<int> lines;   ///< line segments of the closure
  double significance = 0;  ///< in (0, 1]: closeness x parallelism
};

/// An ellipse grouped from convex arcs.
struct Ellipse {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double major = 0, minor = 0;                           ///< semi-axes (pixels)
  Eigen::Vector2d major_dir = Eigen::Vector2d::UnitX();  ///< unit direction of the major axis
  std::array<Eigen::Vector2d, 2> vertices{Eigen::Vector2d::Zero(),
                                          Eigen::Vector2d::Zero()};  ///< ends of the major axis
  std::vector<int> arcs;
  double coverage = 0;      ///< share of the perimeter covered by edgels, [0, 1]
  double significance = 0;  ///< coverage x fit quality
};

enum class ShapeType { Cuboid, Cylinder, Cone };
const char* toString(ShapeType type);

/// A basic-shape hypothesis in the image.
struct Shape2D {
  ShapeType type = ShapeType::Cuboid;
  double significance = 0;
  std::vector<int> lines, arcs;  ///< constituent low-level features (for masking)
  /// Cuboid: the three visible faces; the first corner of each face is the shared (inner)
  /// vertex. A two-face cuboid (face_count 2, a "flap": the top and one side seen, the other
  /// side too foreshortened to close) uses faces 0 and 1, each ordered shared vertex A, shared
  /// vertex B, private corner next to B, private corner next to A.
  /// A one-face cuboid (face_count 1) is its top, faces[0], with corner 0 above the vertical
  /// silhouette edge whose lower end is base[0].
  /// An outline cuboid (face_count 0) is a closed convex hexagon, `outline` in contour order:
  /// the silhouette of a box whose inner edges show no contrast (plain sides of one shade).
  /// A folded outline (face_count 0, outline_corners 4 or 5) is a closed quad or pentagon taken
  /// as the silhouette of the top and one side of one shade: the edge between them is invisible
  /// and the silhouette bends too little where it crosses from the side to the top to make a
  /// corner (at both ends of that edge, or at one).
  std::array<Quad, 3> faces;
  int face_count = 3;
  std::array<Eigen::Vector2d, 6> outline{};
  int outline_corners = 6;  ///< corners used in `outline` (6; 4 or 5 for a folded outline)
  /// Folded outline: points along its closure's segments (ends and midpoints), which the 3D fit
  /// puts on the projected six-corner silhouette (the quad's corners are biased by the folds).
  std::vector<Eigen::Vector2d> outline_points;
  /// Cylinder: ellipses 0 and 1 (or ellipse 0, the top rim, and `base`); cone: ellipse 0 and
  /// the apex.
  std::array<int, 2> ellipses{-1, -1};
  Eigen::Vector2d apex = Eigen::Vector2d::Zero();
  /// One-rim cylinder (ellipses[1] == -1): the lower ends of its two side lines, where the
  /// hidden or faint bottom rim touches them (on the ground). One-face cuboid: base[0].
  std::array<Eigen::Vector2d, 2> base{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  /// Rim-only cylinder (ellipses[1] == -1, no lines): the top rim alone, whose side silhouettes
  /// formed no lines (cut into short pieces by print, or broken where the ground's texture
  /// meets them). The acceptor finds `base` from the image edges along the silhouette.
  bool rim_only = false;
  double found_ms = 0;  ///< processing time at which the hypothesis was formed
  bool masked = false;  ///< true when a more significant shape owns one of its features
  int user_index = -1;  ///< free for the acceptor (the detector stores its 3D model index)
};

/// Grouping parameters (pixels / degrees). There are deliberately no search-line lengths: the
/// time budget decides how far search lines grow.
struct GroupingOptions {
  double collinear_angle_deg = 15;   ///< max angle between collinear lines
  double min_corner_angle_deg = 25;  ///< L junctions need at least this angle between the lines
  double parallel_deg = 28;          ///< max deviation of opposite quad sides / cylinder sides
  double min_side_px = 10;           ///< quads with a shorter side are ignored
  int max_closure_lines = 12;
  /// Quads tried per new L junction, shortest closures first. Playground at 400 ms (TP / FP):
  /// 1: 340 / 40, 2: 343 / 40, 3: 344 / 37, 4: 343 / 38; 150 ms: 331 / 37, 338 / 38,
  /// 336 / 39, 335 / 38.
  int max_quads_per_junction = 3;
  double ellipse_tolerance = 2.0;  ///< max edgel distance from a grouped ellipse
  double min_ellipse_coverage = 0.35;
  int max_arcs_per_ellipse = 6;
  /// Closures with six corners become outline cuboids (a box's silhouette hexagon, for boxes
  /// whose sides have one shade and show no inner edge).
  bool outline_cuboids = true;
  /// Every closed quad, and every convex five-corner closure, is also tried as a folded outline
  /// (Shape2D::outline_corners 4 or 5): a plain box whose top and seen side have one shade
  /// closes only around both, and where its silhouette crosses from the side to the top it
  /// bends too little to make a corner. Playground at 400 ms (TP / FP): 354 / 34 without,
  /// 366 / 34 with (quads only: 363 / 33).
  bool folded_outlines = true;
  /// A folded outline's segments must cover at least this share of its perimeter: a plain box's
  /// silhouette is edged nearly all round, a quad bridged over gaps in clutter is not.
  /// Playground at 400 ms, quads only: 0.6: 365 / 35, 0.7: 363 / 33, 0.8: 361 / 32.
  double folded_min_closeness = 0.7;
  /// Collinear junctions between the pieces of one bent edge (Grouper::joinBentPieces); the
  /// folded outlines need them (quads only, without: 355 / 35).
  bool join_split_pieces = true;
  /// Every ellipse is also tried as the top rim of a cylinder on its own (Shape2D::rim_only).
  bool rim_only_cylinders = true;
  /// Cones also from an L junction (the apex) whose two lines run down tangent to an ellipse
  /// and end near it (Grouper::tryConeAtApex), not only from lines met at the ellipse's major
  /// axis' ends, which a squat cone's sides never reach (rendered r 45 x h 70 mm cones: 0 -> 5
  /// of 6 grounds).
  bool apex_cones = true;
};

/// The incremental grouping engine over one image's primitives.
class Grouper {
 public:
  /// A new shape is kept only when accept(shape) is true (e.g. it lifts to a valid 3D object).
  /// The acceptor may query the Grouper: shapes raised while it is being constructed (rim-only
  /// cylinders of the closed arcs' ellipses) are judged at the first run().
  using Acceptor = std::function<bool(Shape2D&)>;
  Grouper(const Primitives& primitives, int width, int height, const GroupingOptions& options,
          Acceptor accept = nullptr);

  /// Grows search lines until `deadline`, until `target_shapes` unmasked shapes exist (0: no
  /// target), until `max_steps` search-line steps have been drawn in all (0: no cap; a
  /// machine-independent budget) or until every search line has left the image. Can be called
  /// repeatedly to continue. Returns false when nothing is left to grow.
  bool run(std::chrono::steady_clock::time_point deadline, int target_shapes = 0,
           long long max_steps = 0);

  /// All accepted shapes, ranked by decreasing significance, with masking applied.
  std::vector<Shape2D> rankedShapes() const;
  /// Number of shapes that rankedShapes() would report unmasked.
  int unmaskedCount() const;

  const Primitives& primitives() const { return prim_; }
  const std::vector<Junction>& junctions() const { return junctions_; }
  const std::vector<Quad>& quads() const { return quads_; }
  const std::vector<Ellipse>& ellipses() const { return ellipses_; }
  long long steps() const { return steps_; }
  /// Milliseconds spent inside run() so far (the detector adds its edge-detection time).
  double groupingMs() const { return grouping_ms_; }
  void setTimeOffsetMs(double ms) { time_offset_ms_ = ms; }

 private:
  enum class SlKind : uint8_t { Tangent, NormalLeft, NormalRight, Body, ArcTangent, EllipseAxis };
  struct SearchLine {
    SlKind kind;
    int owner;                              // line, arc or ellipse index
    int end;                                // end (lines, arcs) or vertex (ellipses); -1 for bodies
    int x, y, x1, y1, dx, dy, sx, sy, err;  // incremental Bresenham state towards (x1, y1)
    int steps = 0;
    double weight;  // grows proportionally to this (the owner's length)
    bool done = false;
  };
  struct Entry {
    int line;
    int next;
  };

  void addSearchLine(SlKind kind, int owner, int end, const Eigen::Vector2d& from,
                     const Eigen::Vector2d& dir, double weight);
  void drawBody(int line);
  /// Advances one search line by one pixel (4-connected: diagonal steps mark an extra pixel).
  void grow(int sl);
  void visit(int sl, int x, int y);
  void meet(int s_old, int s_new, int x, int y);
  void addLineJunction(JunctionType type, int a, int ea, int b, int eb, const Eigen::Vector2d& p,
                       bool split = false);
  /// Two pieces of one edge split at a slight bend end side by side, so their tangential search
  /// lines start in neighbouring bins, run apart and never meet: each only hits the other's
  /// body. Ends (line, end) and (other, other_end) within kSplitPieceReachPx, running the same
  /// way within collinear_angle_deg and bent (kMinBendDeg, or side by side by a pixel), get a
  /// Collinear junction marked `split`. Called for consecutive pieces of a chain and when a
  /// tangential search line hits a body near its end. True when joined (now or before).
  bool joinBentPieces(int line, int end, int other, int other_end);
  static constexpr double kSplitPieceReachPx = 3.0;
  /// Smallest angle between two such pieces that makes their junction a bend (Junction::split).
  static constexpr double kMinBendDeg = 3.0;
  void onLineJunction(int j);
  void onArcJunction(int a, int b);
  void onEllipseJunction(int e, int vertex, int line, int end);
  void tryEllipse(std::vector<int> arcs);
  /// The corners of a closure with `corners` corners when it is a convex polygon inside the
  /// image with sides of at least min_side_px and corners of at least min_corner_angle_deg;
  /// closeness = share of its perimeter covered by its segments.
  bool convexPolygon(const std::vector<std::pair<int, int>>& closure, size_t corners,
                     std::vector<Eigen::Vector2d>& corner, double& closeness) const;
  /// True the first time this set of lines closes under this reading (0: a face; negative
  /// markers tell the other readings apart: -4 folded quad, -5 pentagon, -6 hexagon).
  bool firstClosure(const std::vector<std::pair<int, int>>& closure, int reading);
  /// closure: (line, 1 if the junction entering it is a corner) in order. A closure with a
  /// bent side (through a split-piece junction) is no face: only a folded outline.
  void tryQuad(const std::vector<std::pair<int, int>>& closure, bool bent_side);
  void tryCuboids(int quad);
  void tryFlap(int quad, int side, int other, int other_side);
  void tryTopAndEdge(int quad);
  /// Appends to `chain` the line that continues its last line beyond end `far_end` (starting
  /// within 4 px of it, within collinear_angle_deg) and reaches farthest; updates far_end to
  /// the new line's far end. False when no line continues it.
  bool extendCollinear(std::vector<int>& chain, int& far_end) const;
  /// Least angle (degrees) between a hanging vertical edge and either of the top's sides at its
  /// corner, as directions from the corner (a continuation of a side beyond it is 180 deg).
  /// Seen from above, the edge hanging from a far corner runs within 10-15 deg of the top's
  /// receding side (playground at 400 ms, with the reach below: 14 deg 351 / 40 TP / FP,
  /// 10 deg 353 / 40).
  static constexpr double kMinHangingAngleDeg = 10;
  /// How far (pixels) from the top's corner the hanging edge may start: where three edges meet
  /// at a box's corner the edge detector loses the first edgels of the weakest, often 7-8 px.
  static constexpr double kHangingEdgeReachPx = 9;
  /// A closed convex six-corner closure: an outline cuboid hypothesis.
  void tryHexagon(const std::vector<std::pair<int, int>>& closure);
  /// A quad as a folded outline cuboid hypothesis (GroupingOptions::folded_outlines).
  void tryFoldedOutline(const Quad& quad, double closeness);
  /// A closed convex five-corner closure as a folded outline (one fold made a corner).
  void tryFoldedPentagon(const std::vector<std::pair<int, int>>& closure);
  void addFoldedOutline(const std::vector<Eigen::Vector2d>& corners, const std::vector<int>& lines,
                        double closeness);
  void tryCylindersAndCones(int ellipse);
  /// A cone from an L junction (its apex, `junction`) whose two lines run down tangent to the
  /// ellipse `ellipse` (its base), end near it and each cover at least half the way from the
  /// apex to the rim (GroupingOptions::apex_cones).
  void tryConeAtApex(int ellipse, int junction);
  /// True when run() is past its deadline (never outside run()).
  bool pastDeadline() const { return std::chrono::steady_clock::now() >= deadline_; }
  /// A new hypothesis (once per set of features): judged by the acceptor now, or queued for
  /// the next run() when this one is past its deadline.
  void addShape(Shape2D shape);
  /// Judges a hypothesis and keeps it when accepted.
  void admitShape(Shape2D shape);
  double nowMs() const;

  bool constructed_ = false;  ///< false while the constructor runs (shapes then wait)
  const Primitives& prim_;
  int width_, height_;
  GroupingOptions opt_;
  Acceptor accept_;
  std::vector<SearchLine> sls_;
  std::vector<int> head_;  // per pixel: first index entry
  std::vector<Entry> entries_;
  std::vector<Junction> junctions_;
  std::vector<std::vector<int>> line_junctions_;     // per (line*2+end): junction ids (L/collinear)
  std::vector<std::vector<int>> ellipse_junctions_;  // per (ellipse*2+vertex): junction ids
  std::vector<int> l_junctions_;                     // ids of the L junctions (cone apices)
  std::vector<std::vector<int>> arc_links_;          // per arc: arcs met
  std::unordered_set<long long> pair_seen_;          // element pairs that already met
  std::chrono::steady_clock::time_point deadline_ = std::chrono::steady_clock::time_point::max();
  std::deque<Shape2D> pending_shapes_;  // raised past a deadline, judged in the next run()
  std::vector<std::vector<int>> line_ellipse_junctions_;  // per (line*2+end): junction ids
  std::vector<std::vector<int>> quad_neighbours_;         // quads sharing a side with each quad
  std::vector<Quad> quads_;
  std::set<std::vector<int>> quad_keys_, ellipse_keys_, shape_keys_;
  std::vector<Ellipse> ellipses_;
  std::vector<Shape2D> shapes_;
  // Growth order: the search line with the smallest steps/weight grows next.
  std::priority_queue<std::pair<double, int>, std::vector<std::pair<double, int>>, std::greater<>>
      heap_;
  long long steps_ = 0;
  double grouping_ms_ = 0, time_offset_ms_ = 0;
  std::chrono::steady_clock::time_point run_start_;
};

}  // namespace blort::detector
