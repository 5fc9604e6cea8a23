#include "blort/detector/detector.h"

#include <Eigen/Dense>
#include <array>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "blort/core/config_file.h"
#include "blort/core/error.h"
#include "blort/core/math_constants.h"

namespace blort::detector {

using Clock = std::chrono::steady_clock;

// ---- configuration -------------------------------------------------------------------------

void DetectorConfig::validate() const {
  auto bad = [](const std::string& what) { throw Error("detector config: " + what); };
  if (!(budget_ms > 0) || !std::isfinite(budget_ms)) bad("budget_ms must be positive");
  if (target_shapes < 0) bad("target_shapes must be >= 0");
  if (max_search_steps < 0) bad("max_search_steps must be >= 0");
  if (!(max_reprojection_px > 0)) bad("max_reprojection_px must be positive");
  if (!(min_outline_support >= 0 && min_outline_support <= 1))
    bad("min_outline_support must be in [0, 1]");
  if (!(min_cuboid_score >= 0 && min_cuboid_score <= 1)) bad("min_cuboid_score must be in [0, 1]");
  if (!(min_round_score >= 0 && min_round_score <= 1)) bad("min_round_score must be in [0, 1]");
  if (base_from_colour < 0 || base_from_colour > 3) bad("base_from_colour must be 0, 1, 2 or 3");
  if (fold_from_colour != 0 && fold_from_colour != 1) bad("fold_from_colour must be 0 or 1");
  if (cuboid_from_support != 0 && cuboid_from_support != 1)
    bad("cuboid_from_support must be 0 or 1");
  if (!(min_base_contrast >= 0) || !std::isfinite(min_base_contrast))
    bad("min_base_contrast must be >= 0");
  if (!(max_ground_difference >= 0) || !std::isfinite(max_ground_difference))
    bad("max_ground_difference must be >= 0");
  if (!(primitives.colour_supplement >= 0) || !std::isfinite(primitives.colour_supplement))
    bad("colour_supplement must be >= 0");
  if (!(min_top_edge_score >= 0 && min_top_edge_score <= 1))
    bad("min_top_edge_score must be in [0, 1]");
  if (!(min_outline_contrast >= 0 && min_outline_contrast <= 255))
    bad("min_outline_contrast must be in [0, 255]");
  if (!(min_round_outline_support >= 0 && min_round_outline_support <= 1))
    bad("min_round_outline_support must be in [0, 1]");
  if (!(max_edge_continuation >= 0 && max_edge_continuation <= 1))
    bad("max_edge_continuation must be in [0, 1]");
  if (!(max_single_edge_continuation >= 0 && max_single_edge_continuation <= 1))
    bad("max_single_edge_continuation must be in [0, 1]");
  if (!(max_closed_side_continuation >= 0 && max_closed_side_continuation <= 1))
    bad("max_closed_side_continuation must be in [0, 1]");
  if (!(taller_min_support >= 0)) bad("taller_min_support must be >= 0");
  if (!(taller_min_ratio >= 1)) bad("taller_min_ratio must be >= 1");
  if (!(flap_reprojection_factor > 0 && flap_reprojection_factor <= 1))
    bad("flap_reprojection_factor must be in (0, 1]");
  if (!(top_edge_reprojection_factor > 0 && top_edge_reprojection_factor <= 1))
    bad("top_edge_reprojection_factor must be in (0, 1]");
  if (!(rim_only_orientation_deg > 0 && rim_only_orientation_deg <= 90))
    bad("rim_only_orientation_deg must be in (0, 90]");
  if (!(rim_only_min_support >= 0 && rim_only_min_support <= 1))
    bad("rim_only_min_support must be in [0, 1]");
  if (!(rim_only_reprojection_factor > 0 && rim_only_reprojection_factor <= 1))
    bad("rim_only_reprojection_factor must be in (0, 1]");
  if (!(min_size_m > 0) || !(max_size_m > min_size_m)) bad("need 0 < min_size_m < max_size_m");
  if (mesh_segments < 3) bad("mesh_segments must be >= 3");
  if (!(primitives.high_quantile > 0 && primitives.high_quantile < 1))
    bad("high_quantile must be in (0, 1)");
  if (!(primitives.low_ratio > 0 && primitives.low_ratio <= 1)) bad("low_ratio must be in (0, 1]");
  if (!(primitives.line_tolerance > 0)) bad("line_tolerance must be positive");
  if (grouping.max_quads_per_junction < 1) bad("max_quads_per_junction must be >= 1");
  if (!(grouping.folded_min_closeness >= 0 && grouping.folded_min_closeness <= 1))
    bad("folded_min_closeness must be in [0, 1]");
}

namespace {

template <typename Visitor>
void visitFields(DetectorConfig& c, Visitor&& v) {
  v("budget_ms", c.budget_ms);
  v("target_shapes", c.target_shapes);
  v("max_search_steps", c.max_search_steps);
  v("max_reprojection_px", c.max_reprojection_px);
  v("min_outline_support", c.min_outline_support);
  v("min_cuboid_score", c.min_cuboid_score);
  v("min_round_score", c.min_round_score);
  v("min_top_edge_score", c.min_top_edge_score);
  v("min_outline_contrast", c.min_outline_contrast);
  v("min_round_outline_support", c.min_round_outline_support);
  v("max_edge_continuation", c.max_edge_continuation);
  v("max_single_edge_continuation", c.max_single_edge_continuation);
  v("max_closed_side_continuation", c.max_closed_side_continuation);
  v("taller_min_support", c.taller_min_support);
  v("taller_min_ratio", c.taller_min_ratio);
  v("flap_reprojection_factor", c.flap_reprojection_factor);
  v("top_edge_reprojection_factor", c.top_edge_reprojection_factor);
  v("rim_only_orientation_deg", c.rim_only_orientation_deg);
  v("rim_only_min_support", c.rim_only_min_support);
  v("rim_only_reprojection_factor", c.rim_only_reprojection_factor);
  v("polish_on_edges", c.polish_on_edges);
  v("fold_from_colour", c.fold_from_colour);
  v("cuboid_from_support", c.cuboid_from_support);
  v("base_from_colour", c.base_from_colour);
  v("min_base_contrast", c.min_base_contrast);
  v("max_ground_difference", c.max_ground_difference);
  v("min_size_m", c.min_size_m);
  v("max_size_m", c.max_size_m);
  v("mesh_segments", c.mesh_segments);
  v("blur_sigma", c.primitives.blur_sigma);
  v("colour_edges", c.primitives.colour_edges);
  v("colour_supplement", c.primitives.colour_supplement);
  v("high_quantile", c.primitives.high_quantile);
  v("low_ratio", c.primitives.low_ratio);
  v("line_tolerance", c.primitives.line_tolerance);
  v("min_line_length", c.primitives.min_line_length);
  v("parallel_deg", c.grouping.parallel_deg);
  v("collinear_angle_deg", c.grouping.collinear_angle_deg);
  v("outline_cuboids", c.grouping.outline_cuboids);
  v("folded_outlines", c.grouping.folded_outlines);
  v("folded_min_closeness", c.grouping.folded_min_closeness);
  v("join_split_pieces", c.grouping.join_split_pieces);
  v("rim_only_cylinders", c.grouping.rim_only_cylinders);
  v("apex_cones", c.grouping.apex_cones);
  v("max_quads_per_junction", c.grouping.max_quads_per_junction);
}

}  // namespace

DetectorConfig DetectorConfig::load(const std::string& path) {
  return loadConfigFile<DetectorConfig>(path, "detector config",
                                        [](auto& c, auto&& v) { visitFields(c, v); });
}

// ---- ground pose -----------------------------------------------------------------------------

Isometry3d loadWorldTCamera(const std::string& path) {
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception&) {
  }
  if (!fs.isOpened()) throw Error(path + ": cannot read ground pose file");
  cv::Mat m;
  try {
    fs["world_T_camera"] >> m;
  } catch (const cv::Exception&) {
    throw Error(path + ": world_T_camera is not an opencv-matrix");
  }
  if (m.empty()) throw Error(path + ": missing world_T_camera (4x4 opencv-matrix)");
  if (m.rows != 4 || m.cols != 4 || m.channels() != 1)
    throw Error(path + ": world_T_camera must be 4x4");
  m.convertTo(m, CV_64F);
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = m.at<double>(r, c);
  if (!M.allFinite()) throw Error(path + ": world_T_camera has non-finite values");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 || R.determinant() < 0 ||
      (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
    throw Error(path + ": world_T_camera is not a rigid transform");
  Isometry3d T = Isometry3d::Identity();
  // Re-orthonormalise so small rounding in the file does not skew the geometry.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  T.linear() = svd.matrixU() * svd.matrixV().transpose();
  T.translation() = M.block<3, 1>(0, 3);
  if (T.translation().z() <= 0)
    throw Error(path + ": the camera is not above the ground (world_T_camera z <= 0)");
  return T;
}

void saveWorldTCamera(const std::string& path, const Isometry3d& world_T_camera) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw Error(path + ": cannot write ground pose file");
  cv::Mat m(4, 4, CV_64F);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.at<double>(r, c) = world_T_camera.matrix()(r, c);
  fs << "world_T_camera" << m;
}

// ---- sessions --------------------------------------------------------------------------------

namespace {

/// Per pixel the label of the nearest edgel, per label the unit image gradient there.
struct EdgelOrientation {
  cv::Mat nearest;                        // CV_32S: label of the nearest edgel per pixel
  std::vector<Eigen::Vector2f> normal;    // per label: unit gradient at the edgel
  std::vector<Eigen::Vector2f> position;  // per label: the edgel's pixel
};

/// How far image edges run on past where an object must end, over several of its edges:
/// each edge's share of continuation samples near an edgel (0..1).
struct Continuation {
  double sum = 0, largest = 0;
  int edges = 0;
  /// Adds one edge's share; negative shares (edge too short or leaving the image) are skipped.
  void add(double share) {
    if (share < 0) return;
    sum += share, ++edges, largest = std::max(largest, share);
  }
  double mean() const { return edges ? sum / edges : 0.0; }
};

}  // namespace

struct DetectionSession::State {
  const Detector* detector;
  Isometry3d world_T_camera;
  Primitives primitives;
  std::vector<LiftedShape> lifted;
  /// Per lifted shape, what its image evidence said of it.
  struct Evidence {
    double support = 0;  ///< share of its projected outline on edgels
    double runs_on = 1;  ///< mean continuation below its vertical silhouette edges (cuboids)
  };
  std::vector<Evidence> evidence;
  std::unique_ptr<Grouper> grouper;
  Clock::time_point start;
  double preprocess_ms = 0;

  cv::Mat edge_distance;       // CV_32F: pixels to the nearest edgel
  cv::Mat smooth_grey;         // CV_8U, Gaussian sigma 1.5: contrast across predicted edges
  cv::Mat colour;              // CV_8UC3 copy of a colour input; empty for a grey one
  mutable cv::Mat log_colour;  // CV_32FC3 log(BGR + 8), sigma 1.5; built on first use

  /// log_colour, built on first use (only shapes that are reported read colour).
  const cv::Mat& logColour() const {
    if (log_colour.empty() && !colour.empty()) {
      // +8 keeps the logarithm of dark, noisy pixels from dominating.
      colour.convertTo(log_colour, CV_32FC3, 1.0, 8.0);
      cv::GaussianBlur(log_colour, log_colour, cv::Size(0, 0), 1.5);
      cv::log(log_colour, log_colour);
    }
    return log_colour;
  }

  /// Log chromaticity (log B, G, R less their mean) at the pixel nearest to u; false off the
  /// image or for grey input.
  bool logChromaticity(const Eigen::Vector2d& u, Eigen::Vector3f& chroma) const {
    const cv::Mat& l = logColour();
    const int x = int(std::lround(u.x())), y = int(std::lround(u.y()));
    if (l.empty() || x < 0 || y < 0 || x >= l.cols || y >= l.rows) return false;
    const cv::Vec3f v = l.at<cv::Vec3f>(y, x);
    const float mean = (v[0] + v[1] + v[2]) / 3;
    chroma = Eigen::Vector3f(v[0] - mean, v[1] - mean, v[2] - mean);
    return true;
  }

  /// Contrast between the colours 3 px either side of u along `normal` in log chromaticity,
  /// so that a change of brightness alone (a shadow, shading) scores 0 and a change of hue or
  /// saturation does not; 0 off the image or for grey input.
  double chromaAcross(const Eigen::Vector2d& u, const Eigen::Vector2d& normal) const {
    Eigen::Vector3f a, b;
    if (!logChromaticity(u + 3 * normal, a) || !logChromaticity(u - 3 * normal, b)) return 0;
    return double((a - b).norm());
  }
  mutable EdgelOrientation edgel_orientation;  // built on first use (edgelOrientation())

  /// Grey-level difference 4 px either side of u along `normal` (255 where off the image).
  int contrastAcross(const Eigen::Vector2d& u, const Eigen::Vector2d& normal) const {
    const Eigen::Vector2d a = u + 4 * normal, b = u - 4 * normal;
    const int ax = int(std::lround(a.x())), ay = int(std::lround(a.y()));
    const int bx = int(std::lround(b.x())), by = int(std::lround(b.y()));
    const cv::Rect image(0, 0, smooth_grey.cols, smooth_grey.rows);
    if (!image.contains({ax, ay}) || !image.contains({bx, by})) return 255;
    return std::abs(int(smooth_grey.at<uint8_t>(ay, ax)) - int(smooth_grey.at<uint8_t>(by, bx)));
  }

  /// True when the pixel nearest to `u` lies inside the image within `max_px` of an edgel.
  bool nearEdgel(const Eigen::Vector2d& u, float max_px) const {
    const int x = int(std::lround(u.x())), y = int(std::lround(u.y()));
    return x >= 0 && y >= 0 && x < edge_distance.cols && y < edge_distance.rows &&
           edge_distance.at<float>(y, x) <= max_px;
  }

  /// True when the edgel nearest to `u` lies within `max_px` and runs along the unit image
  /// direction `tangent`: its gradient within max_deg of the normal. Texture edgels near an
  /// outline run any way; the object's own outline edgels run along it.
  bool nearEdgelAlong(const Eigen::Vector2d& u, const Eigen::Vector2d& tangent, float max_px,
                      double max_deg) const {
    Eigen::Vector2d edgel;
    return nearestEdgelAlong(u, tangent, max_px, max_deg, edgel);
  }

  /// nearEdgelAlong, also giving the edgel's pixel.
  bool nearestEdgelAlong(const Eigen::Vector2d& u, const Eigen::Vector2d& tangent, float max_px,
                         double max_deg, Eigen::Vector2d& edgel) const {
    if (!nearEdgel(u, max_px)) return false;
    const EdgelOrientation& o = edgelOrientation();
    const int label = o.nearest.at<int>(int(std::lround(u.y())), int(std::lround(u.x())));
    if (label <= 0 || size_t(label) >= o.normal.size()) return false;
    const Eigen::Vector2f& n = o.normal[size_t(label)];
    if (std::fabs(n.x() * tangent.y() - n.y() * tangent.x()) < std::cos(max_deg * kPi / 180))
      return false;
    edgel = o.position[size_t(label)].cast<double>();
    return true;
  }

  /// The nearest-edgel orientation table, built when an oriented outline test first needs it
  /// (a labelled distance transform, about 10 ms at 640x480 here, and a 3x3 Sobel gradient at
  /// each edgel of the smoothed image).
  const EdgelOrientation& edgelOrientation() const {
    EdgelOrientation& o = edgel_orientation;
    if (!o.nearest.empty()) return o;
    cv::Mat distance;
    cv::distanceTransform(255 - primitives.edges, distance, o.nearest, cv::DIST_L2, 3,
                          cv::DIST_LABEL_PIXEL);
    double max_label = 0;
    cv::minMaxLoc(o.nearest, nullptr, &max_label);
    o.normal.assign(size_t(max_label) + 1, Eigen::Vector2f::Zero());
    o.position.assign(size_t(max_label) + 1, Eigen::Vector2f::Zero());
    const cv::Mat& g = smooth_grey;
    for (int y = 1; y + 1 < g.rows; ++y)
      for (int x = 1; x + 1 < g.cols; ++x) {
        if (!primitives.edges.at<uint8_t>(y, x)) continue;
        o.position[size_t(o.nearest.at<int>(y, x))] = Eigen::Vector2f(float(x), float(y));
        auto at = [&](int dx, int dy) { return float(g.at<uint8_t>(y + dy, x + dx)); };
        const Eigen::Vector2f grad(
            at(1, -1) + 2 * at(1, 0) + at(1, 1) - at(-1, -1) - 2 * at(-1, 0) - at(-1, 1),
            at(-1, 1) + 2 * at(0, 1) + at(1, 1) - at(-1, -1) - 2 * at(0, -1) - at(1, -1));
        if (grad.norm() > 1e-6f) o.normal[size_t(o.nearest.at<int>(y, x))] = grad.normalized();
      }
    return o;
  }

  /// How far (deg) an edgel's gradient may turn from an outline's normal to pair with it in the
  /// polish. Playground at 400 ms, TPs within 1 cm and 10% size: 25 deg 322, 20 deg 324,
  /// 15 deg 325 (without the polish 317).
  static constexpr double kPolishOrientationDeg = 15;

  /// The least median log-chromaticity contrast along a shape's base for polishBaseOnColour
  /// to move it (object against ground on the playground: 0.1-1.3 at the true base; a contact
  /// shadow's edge 0.01-0.05).
  static constexpr double kMinBaseChroma = 0.05;

  /// A lifted shape as reported (polished()) and the colour readings taken on it.
  struct Polished {
    LiftedShape shape;
    /// The strongest median colour contrast its base showed over the heights its top allows
    /// (polishBaseOnColour); -1 where it was not read.
    double base_contrast = -1;
    /// groundDifference() of the polished shape; -1 where it was not read.
    double ground_difference = -1;
  };
  /// Per lifted shape, once asked for (polished()).
  mutable std::vector<std::optional<Polished>> polished_cache;

  /// How unlike the ground the image just outside a shape's base is: the median, over its base
  /// outline (baseOutlineMedian), of the log-chromaticity distance between the point 4 px
  /// outside and the ground's colour (the per-channel median over 48 points on the ground
  /// around the shape, 1.6 x its footprint radius + 1 cm from its centre, outside its image
  /// silhouette). Below a real base lies ground; below a base that is really a printed band
  /// lies more of the object. -1 when fewer than 8 ground points are in view or there is no
  /// colour.
  double groundDifference(const LiftedShape& l) const {
    if (colour.empty()) return -1;
    const Camera& cam = detector->camera();
    const std::vector<cv::Point2f> hull = imageSilhouette(shapeMesh(l, 16), l.camera_T_object, cam);
    const double reach = 1.6 * (l.type == ShapeType::Cuboid ? 0.5 * l.dimensions.head<2>().norm()
                                                            : l.dimensions.x()) +
                         0.01;
    const Eigen::Vector3d centre = l.world_T_object.translation();
    const Isometry3d camera_T_world = world_T_camera.inverse();
    std::array<std::vector<float>, 3> ground;
    for (int k = 0; k < 48; ++k) {
      const double a = 2 * kPi * k / 48;
      const Eigen::Vector3d p =
          camera_T_world *
          Eigen::Vector3d(centre.x() + reach * std::cos(a), centre.y() + reach * std::sin(a), 0);
      if (p.z() < 1e-3) continue;
      const Eigen::Vector2d u = cam.project(p);
      // Points 4 px or more outside the silhouette only (the shape may hide the ground there).
      if (cv::pointPolygonTest(hull, cv::Point2f(float(u.x()), float(u.y())), true) > -4) continue;
      Eigen::Vector3f c;
      if (!logChromaticity(u, c)) continue;
      for (int i = 0; i < 3; ++i) ground[size_t(i)].push_back(c[i]);
    }
    if (ground[0].size() < 8) return -1;
    Eigen::Vector3f g;
    for (int i = 0; i < 3; ++i) {
      std::vector<float>& v = ground[size_t(i)];
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      g[i] = v[v.size() / 2];
    }
    const ContactContrast distance = [&](const Eigen::Vector2d& u, const Eigen::Vector2d& out) {
      Eigen::Vector3f c;
      return logChromaticity(u + 4 * out, c) ? double((c - g).norm()) : 0.0;
    };
    return baseOutlineMedian(l, cam, distance);
  }

  /// The lifted shape `index` as reported: polished on the image edges
  /// (DetectorConfig::polish_on_edges; cuboids), its fold re-read on colour (fold_from_colour),
  /// re-searched when its edges are poorly supported (cuboid_from_support), and its height
  /// re-read at the colour edge of its base (base_from_colour, which also gives base_contrast)
  /// once it has been chosen for a result, with its ground difference (max_ground_difference). Only
  /// reported shapes are polished, after every decision about them was taken on the lift, so the
  /// polish changes where a shape is, not whether it is found; only min_base_contrast and
  /// max_ground_difference may then still drop it.
  const Polished& polished(size_t index) const {
    if (polished_cache.size() < lifted.size()) polished_cache.resize(lifted.size());
    std::optional<Polished>& cached = polished_cache[index];
    if (cached) return *cached;
    Polished p{lifted[index]};
    const EdgelLookup lookup = [this](const Eigen::Vector2d& u, const Eigen::Vector2d& dir,
                                      double max_px, Eigen::Vector2d& edgel) {
      return nearestEdgelAlong(u, dir, float(max_px), kPolishOrientationDeg, edgel);
    };
    const bool polish = p.shape.type == ShapeType::Cuboid && detector->config().polish_on_edges;
    if (polish) polishCuboidOnEdges(p.shape, detector->camera(), world_T_camera, lookup);
    // The fold is read on the polished box: the lift's fold line can lie pixels off its edge.
    if (p.shape.type == ShapeType::Cuboid && !colour.empty() &&
        detector->config().fold_from_colour) {
      const ContactContrast contrast = [this](const Eigen::Vector2d& u,
                                              const Eigen::Vector2d& normal) {
        return chromaAcross(u, normal);
      };
      if (polishFoldOnColour(p.shape, detector->camera(), world_T_camera, lookup, contrast,
                             detector->config().min_size_m) &&
          polish)
        polishCuboidOnEdges(p.shape, detector->camera(), world_T_camera, lookup);
    }
    if (polish && detector->config().cuboid_from_support &&
        resizeCuboidOnEdgeSupport(p.shape, detector->camera(), world_T_camera, lookup,
                                  detector->config().min_size_m))
      polishCuboidOnEdges(p.shape, detector->camera(), world_T_camera, lookup);
    if (!colour.empty() &&
        detector->config().base_from_colour & (p.shape.type == ShapeType::Cuboid ? 2 : 1)) {
      const ContactContrast contrast = [this](const Eigen::Vector2d& u,
                                              const Eigen::Vector2d& outward) {
        return chromaAcross(u, outward);
      };
      // A cylinder's radius first: its base is then searched along the right top's family.
      polishRadiusOnColour(p.shape, detector->camera(), contrast, kMinBaseChroma);
      p.base_contrast =
          polishBaseOnColour(p.shape, detector->camera(), world_T_camera, contrast, kMinBaseChroma);
    }
    if (detector->config().max_ground_difference > 0)
      p.ground_difference = groundDifference(p.shape);
    cached = std::move(p);
    return *cached;
  }

  /// A silhouette generator of a lifted cylinder or cone in its object frame: from its foot on
  /// the base rim to its top (on the top rim; a cone's apex).
  struct Generator {
    Eigen::Vector3d foot, top;
  };

  /// The two silhouette generators (silhouetteGenerators), at phi - half_angle and then at
  /// phi + half_angle; false when there are none.
  static bool generatorLines(const LiftedShape& l, std::array<Generator, 2>& lines) {
    double phi = 0, half_angle = 0;
    if (!silhouetteGenerators(l, phi, half_angle)) return false;
    const double r = l.dimensions.x(), h = l.dimensions.y();
    for (int side = 0; side < 2; ++side) {
      const double t = phi + (side ? half_angle : -half_angle);
      const Eigen::Vector3d foot(r * std::cos(t), r * std::sin(t), -0.5 * h);
      lines[size_t(side)] = {foot, l.type == ShapeType::Cone
                                       ? Eigen::Vector3d(0, 0, 0.5 * h)
                                       : Eigen::Vector3d(foot.x(), foot.y(), 0.5 * h)};
    }
    return true;
  }

  /// Share of the lifted box's projected outline (edges between a front- and a back-facing
  /// face, projected longer than 10 px) that has an edgel within 3 px (0..1), of the part
  /// where the image shows contrast across it. A box whose
  /// outline runs where the image has no edges (a quad that closed over a neighbouring object
  /// or a ground pattern, a flap whose top overshoots) scores low.
  double outlineSupport(const LiftedShape& l) const {
    const DetectorConfig& cfg = detector->config();
    int all_hits = 0, all_samples = 0, unseen = 0;
    const bool judged =
        sampleVisibleEdges(l, detector->camera(), true, 2.0, INFINITY,
                           [&](const Eigen::Vector2d& u, const Eigen::Vector2d& dir, bool) {
                             ++all_samples;
                             if (nearEdgel(u, 3.0f))
                               ++all_hits;
                             else
                               unseen += contrastAcross(u, Eigen::Vector2d(-dir.y(), dir.x())) <
                                         cfg.min_outline_contrast;
                           });
    if (!judged) return 0;
    if (!all_samples) return 1.0;
    // Where the image shows no contrast across the outline (a dark side over its dark contact
    // shadow, two sides of one shade) no edge could have been seen: those samples do not
    // count against the box, as long as most of its outline was observable (otherwise a quad
    // over a blank area would be supported by default). Playground at 400 ms: 352 / 34 ->
    // 357 / 34 TP / FP (without that guard 356 / 35; min_outline_contrast 5 or 14 instead of
    // 8: 356 / 36).
    const int observable = all_samples - unseen;
    if (2 * observable < all_samples) return double(all_hits) / all_samples;
    return double(all_hits) / observable;
  }

  /// Share of a lifted cylinder's or cone's projected outline that has an edgel within 3 px
  /// (0..1): the cylinder's top rim, its two silhouette generators and the near half of its
  /// bottom rim, where it stands on the ground; the cone's two silhouette generators and the
  /// visible part of its base rim. An ellipse on a texture or a sheet joined to two unrelated
  /// lines has no edge where the rest of such an outline would be. With max_deg < 90 an
  /// edgel supports a sample only if it also runs along the outline (nearEdgelAlong).
  double roundOutlineSupport(const LiftedShape& l, double max_deg = 90) const {
    const double r = l.dimensions.x(), h = l.dimensions.y();
    // Camera over the top: not a view the detector forms hypotheses in.
    if (!(l.camera_T_object.inverse().translation().head<2>().norm() > r)) return 0;
    const bool cone = l.type == ShapeType::Cone;
    double phi = 0, half_angle = kPi;
    const bool generators = silhouetteGenerators(l, phi, half_angle);
    int hits = 0, samples = 0;
    const Camera& cam = detector->camera();
    // An outline point and the outline's direction there (object frame).
    auto sample = [&](const Eigen::Vector3d& p_object, const Eigen::Vector3d& along) {
      const Eigen::Vector3d c = l.camera_T_object * p_object;
      if (c.z() < 1e-3) return;
      ++samples;
      const Eigen::Vector2d u = cam.project(c);
      if (max_deg >= 90) {
        hits += nearEdgel(u, 3.0f);
        return;
      }
      const Eigen::Vector2d t = cam.project(l.camera_T_object * (p_object + 1e-3 * along)) - u;
      hits += t.norm() > 1e-9 && nearEdgelAlong(u, t.normalized(), 3.0f, max_deg);
    };
    auto rimPoint = [&](double t, double z) {
      return Eigen::Vector3d(r * std::cos(t), r * std::sin(t), z);
    };
    auto rimTangent = [](double t) { return Eigen::Vector3d(-std::sin(t), std::cos(t), 0); };
    constexpr int kRimSamples = 72;
    if (!cone)
      for (int k = 0; k < kRimSamples; ++k) {
        const double t = 2 * kPi * k / kRimSamples;
        sample(rimPoint(t, 0.5 * h), rimTangent(t));
      }
    const int base_samples = kRimSamples / 2;
    for (int k = 0; k <= base_samples; ++k) {  // visible part of the bottom rim
      const double t = phi - half_angle + 2 * half_angle * k / base_samples;
      sample(rimPoint(t, -0.5 * h), rimTangent(t));
    }
    std::array<Generator, 2> lines;
    if (generators && generatorLines(l, lines))
      for (const Generator& g : lines)  // their ends left out (the rims judge those)
        for (int k = 1; k < 20; ++k) sample(g.foot + (g.top - g.foot) * (k / 20.0), g.top - g.foot);
    return samples ? double(hits) / samples : 0.0;
  }

  /// Share of the image continuation of the segment a -> b beyond b (by `extension` of its
  /// image length, starting 3 px past b so that b's own edgels do not count) that lies within
  /// 2 px of an edgel; -1 when the segment is too short or the continuation leaves the image.
  /// Samples within 2 px of one of the `own` image segments (the shape's own projected edges
  /// at b, from b to each of own_ends) are left out: seen with a side nearly edge-on, that
  /// side's bottom edge points in the image almost along its vertical silhouette edge, and its
  /// continuation would measure the box's own outline (a 59 mm plain cube lifted to 0.12 px
  /// was dropped so). Playground at 400 ms: 380 / 28 -> 384 / 27 TP / FP for bottom edges;
  /// for vertical edges too (edgeContinuation) 397 / 29.
  double continuationSupport(const Eigen::Vector3d& a_camera, const Eigen::Vector3d& b_camera,
                             double extension,
                             const std::vector<Eigen::Vector3d>& own_ends = {}) const {
    if (a_camera.z() < 1e-3 || b_camera.z() < 1e-3) return -1;
    const Camera& cam = detector->camera();
    const Eigen::Vector2d a = cam.project(a_camera), b = cam.project(b_camera);
    const double len = (b - a).norm();
    if (len < 10) return -1;
    const Eigen::Vector2d dir = (b - a) / len;
    std::vector<Eigen::Vector2d> own;
    for (const Eigen::Vector3d& e : own_ends)
      if (e.z() > 1e-3) own.push_back(cam.project(e));
    auto onOwnEdge = [&](const Eigen::Vector2d& u) {
      for (const Eigen::Vector2d& e : own) {
        const Eigen::Vector2d d = e - b;
        const double t = std::clamp((u - b).dot(d) / std::max(1e-9, d.squaredNorm()), 0.0, 1.0);
        if ((b + t * d - u).norm() <= 2.0) return true;
      }
      return false;
    };
    int hits = 0, samples = 0;
    for (double t = 3; t <= 3 + extension * len; t += 1.0) {
      const Eigen::Vector2d u = b + t * dir;
      const int x = int(std::lround(u.x())), y = int(std::lround(u.y()));
      if (x < 0 || y < 0 || x >= edge_distance.cols || y >= edge_distance.rows) break;
      if (onOwnEdge(u)) continue;
      ++samples;
      hits += edge_distance.at<float>(y, x) <= 2.0f;
    }
    return samples < 4 ? -1 : double(hits) / samples;
  }

  /// How far image edges run on where a lifted box must end: `vertical` below the ground
  /// corners of its vertical silhouette edges, `bottom` beyond the outer (silhouette) ends of
  /// the bottom edges of its visible sides (each the mean and the largest share over its
  /// edges, 0 when none is visible). A real box ends at the ground and at its silhouette. Where
  /// a vertical edge runs on, the hypothesis' bottom is a printed band or shading edge partway
  /// down a taller object; where a bottom edge runs on, it is an occluder's edge hiding the real
  /// bottom.
  void edgeContinuation(const LiftedShape& l, double extension, Continuation& vertical,
                        Continuation& bottom) const {
    const Eigen::Vector3d half = l.dimensions / 2;
    const Eigen::Vector3d eye = l.camera_T_object.inverse().translation();
    const Isometry3d& T = l.camera_T_object;
    auto corner = [&](double sx, double sy, double sz) {
      return T * Eigen::Vector3d(sx * half.x(), sy * half.y(), sz * half.z());
    };
    vertical = bottom = Continuation{};
    for (int e = 0; e < 4; ++e) {
      const double sx = e & 1 ? 1 : -1, sy = e & 2 ? 1 : -1;
      const bool x_side = sx * eye.x() > half.x(), y_side = sy * eye.y() > half.y();
      if (x_side == y_side) continue;  // not a silhouette edge
      // The box's own edges at the foot, which a continuation may run along in the image.
      const std::vector<Eigen::Vector3d> own{corner(sx, sy, 1), corner(sx, -sy, -1),
                                             corner(-sx, sy, -1)};
      // Below the foot a bottom edge can point downwards in the image too. But a sheet on the
      // ground lifted as a low box then lost the continuation of its print lines that rejects
      // it, so a box lower than 0.6 x its shorter side keeps them (playground at 400 ms: own
      // edges left out for every box 390 / 36, for boxes at least 0.4 / 0.6 x their shorter
      // side tall 392 / 34 and 397 / 29, never 384 / 27).
      const bool tall = l.dimensions.z() >= 0.6 * std::min(l.dimensions.x(), l.dimensions.y());
      vertical.add(continuationSupport(corner(sx, sy, 1), corner(sx, sy, -1), extension,
                                       tall ? own : std::vector<Eigen::Vector3d>{}));
      // The visible side at this silhouette edge; its bottom edge runs from the far corner
      // (along the other axis) to this one and must stop here. Beyond the foot it may run, in
      // the image, along the box's own vertical edge or other bottom edge there.
      const Eigen::Vector3d from = x_side ? corner(sx, -sy, -1) : corner(-sx, sy, -1);
      bottom.add(continuationSupport(from, corner(sx, sy, -1), extension, own));
    }
  }

  /// How far image edges run on below the ground ends of a lifted cylinder's two silhouette
  /// generators (as edgeContinuation's `vertical`): where they do, its bottom is a printed band
  /// or shading step partway down a taller cylinder.
  Continuation generatorContinuation(const LiftedShape& l, double extension) const {
    Continuation c;
    std::array<Generator, 2> lines;
    if (!generatorLines(l, lines)) return c;
    for (const Generator& g : lines)
      c.add(continuationSupport(l.camera_T_object * g.top, l.camera_T_object * g.foot, extension));
    return c;
  }

  /// True when edges run on where the object must end: on average over its edges more than
  /// max_edge_continuation, or along any one edge more than max_single_edge_continuation.
  static bool runsOn(const Continuation& c, const DetectorConfig& cfg) {
    return c.mean() > cfg.max_edge_continuation || c.largest > cfg.max_single_edge_continuation;
  }

  /// The image corners of a lifted cuboid's top face.
  std::array<Eigen::Vector2d, 4> topCornersPx(const LiftedShape& l) const {
    const Eigen::Vector3d half = l.dimensions / 2;
    std::array<Eigen::Vector2d, 4> out;
    for (int k = 0; k < 4; ++k)
      out[size_t(k)] = detector->camera().project(
          l.camera_T_object *
          Eigen::Vector3d((k & 1 ? 1 : -1) * half.x(), (k & 2 ? 1 : -1) * half.y(), half.z()));
    return out;
  }

  /// Index in `ranked` of the shape to report for the unmasked cuboid `winner`: a masked
  /// cuboid with the same top face in the image that stands clearly taller, is as fully
  /// supported by image edges and ends where the image edges end, or the winner itself. A
  /// closed quad between the top edge and a printed band (or a shading step) partway down a
  /// box's side often outranks the side's full quad, whose lower silhouette is broken by the
  /// contact shadow and the ground texture; the taller box explains the band as print, the
  /// short one cannot explain the silhouette running on below it.
  size_t tallerExplanation(const std::vector<Shape2D>& ranked, const Shape2D& winner) const {
    const size_t self = size_t(&winner - ranked.data());
    const DetectorConfig& cfg = detector->config();
    if (winner.type != ShapeType::Cuboid || !(cfg.taller_min_support <= 1)) return self;
    const size_t w = size_t(winner.user_index);
    const LiftedShape& a = lifted[w];
    const std::array<Eigen::Vector2d, 4> top = topCornersPx(a);
    double shortest = 1e18;
    for (int k = 0; k < 4; ++k)
      for (int j = k + 1; j < 4; ++j)
        shortest = std::min(shortest, (top[size_t(k)] - top[size_t(j)]).norm());
    const double tolerance = std::max(4.0, 0.1 * shortest);
    size_t best = self;
    for (size_t i = 0; i < ranked.size(); ++i) {
      const Shape2D& c = ranked[i];
      if (!c.masked || c.user_index < 0 || c.type != ShapeType::Cuboid) continue;
      const size_t k = size_t(c.user_index);
      const LiftedShape& b = lifted[k];
      if (!(b.dimensions.z() >= cfg.taller_min_ratio * a.dimensions.z())) continue;
      const std::array<Eigen::Vector2d, 4> other = topCornersPx(b);
      bool same_top = true;
      for (const Eigen::Vector2d& p : top) {
        double nearest = 1e18;
        for (const Eigen::Vector2d& q : other) nearest = std::min(nearest, (p - q).norm());
        same_top &= nearest <= tolerance;
      }
      if (!same_top) continue;
      if (!(evidence[k].support >= std::max(cfg.taller_min_support, evidence[w].support - 0.03)))
        continue;
      if (!(evidence[k].runs_on < evidence[w].runs_on)) continue;
      if (best == self || c.significance > ranked[best].significance) best = i;
    }
    return best;
  }

  /// A rim-only cylinder's base points (Shape2D::base), from a search over the heights its top
  /// rim allows (DetectorConfig::rim_only_orientation_deg and the keys after it): the tallest
  /// height whose outline runs along image edges within 0.02 as well as the best one's,
  /// skipping heights whose generators run on below their feet. Below a printed band the true
  /// base is about as well supported and lower; past the base the outline runs over ground
  /// texture, whose edgels do not run along it. False when no height shows generators as long
  /// as the rim's minor axis (and min_side_px) with an oriented support of at least
  /// rim_only_min_support.
  bool placeRimOnlyBase(Shape2D& s) const {
    const Camera& cam = detector->camera();
    const DetectorConfig& cfg = detector->config();
    const Ellipse& top = grouper->ellipses()[size_t(s.ellipses[0])];
    const double min_generator_px = std::max(cfg.grouping.min_side_px, top.minor);
    double best = -1;
    for (double h = cfg.min_size_m; h <= cfg.max_size_m; h *= 1.02) {
      LiftedShape c;
      std::array<Generator, 2> lines;
      if (!cylinderFromTopRim(top, h, cam, world_T_camera, c) || !generatorLines(c, lines))
        continue;
      std::array<Eigen::Vector2d, 2> feet;
      bool long_enough = true;
      for (size_t side = 0; side < 2; ++side) {
        feet[side] = cam.project(c.camera_T_object * lines[side].foot);
        const Eigen::Vector2d head = cam.project(c.camera_T_object * lines[side].top);
        long_enough = long_enough && (feet[side] - head).norm() >= min_generator_px;
      }
      if (!long_enough || runsOn(generatorContinuation(c, 0.3), cfg)) continue;
      const double support = roundOutlineSupport(c, cfg.rim_only_orientation_deg);
      best = std::max(best, support);
      // Heights rise: a later height within 0.02 of the best so far replaces the choice, and
      // one that raises the best by more than 0.02 does too.
      if (support >= best - 0.02) s.base = feet;
    }
    return best >= cfg.rim_only_min_support;
  }

  /// Grouper acceptor: a hypothesis survives only as a plausible object on the ground.
  bool accept(Shape2D& s) {
    const Camera& cam = detector->camera();
    const DetectorConfig& cfg = detector->config();
    LiftedShape l;
    bool ok = false;
    switch (s.type) {
      case ShapeType::Cuboid:
        ok = liftCuboid(s, cam, world_T_camera, l);
        break;
      case ShapeType::Cylinder:
        ok = (!s.rim_only || placeRimOnlyBase(s)) &&
             liftCylinder(s, grouper->ellipses(), primitives, cam, world_T_camera, l);
        break;
      case ShapeType::Cone:
        ok = liftCone(s, grouper->ellipses(), primitives, cam, world_T_camera, l);
        break;
    }
    if (!ok || !(l.reprojection_rms_px <= cfg.max_reprojection_px)) return false;
    if (s.rim_only &&
        !(l.reprojection_rms_px <= cfg.rim_only_reprojection_factor * cfg.max_reprojection_px))
      return false;
    double support = 0, runs_on = 1;
    // A flap has fewer redundant vertices than a full cuboid, so a fit that is merely
    // acceptable for seven vertices is suspicious for six.
    if (s.type == ShapeType::Cuboid && s.face_count < 3 &&
        !(l.reprojection_rms_px <= cfg.flap_reprojection_factor * cfg.max_reprojection_px))
      return false;
    if (s.type == ShapeType::Cuboid && s.face_count == 1 &&
        !(l.reprojection_rms_px <= cfg.top_edge_reprojection_factor * cfg.max_reprojection_px))
      return false;
    if (s.type == ShapeType::Cuboid) {
      support = outlineSupport(l);
      if (support < cfg.min_outline_support) return false;
      s.significance *= support;  // of two explanations of one box, the better-fitting wins
      if (s.significance < cfg.min_cuboid_score) return false;
      if (s.face_count == 1 && s.significance < cfg.min_top_edge_score) return false;
      Continuation vertical, bottom;
      edgeContinuation(l, 0.3, vertical, bottom);
      // Below a closed side quad, contact shadows and ground print run on as often for real
      // boxes as for wrong ones: such cuboids are rejected only when one vertical silhouette
      // edge runs on almost entirely (a side closed at a printed band); the others, whose
      // bottom nothing else confirms, by the mean as well.
      if (s.face_count >= 2 ? vertical.largest > cfg.max_closed_side_continuation
                            : runsOn(vertical, cfg))
        return false;
      if (runsOn(bottom, cfg)) return false;
      runs_on = vertical.mean();
    } else {
      support = roundOutlineSupport(l);
      if (support < cfg.min_round_outline_support) return false;
      s.significance *= support;
      if (s.significance < cfg.min_round_score) return false;
    }
    if (s.type == ShapeType::Cylinder) {
      // With both rims seen, the bottom has been found, as for a cuboid with a closed side:
      // one generator running on is then mostly a contact shadow (a band's ellipse has the
      // silhouette running on at both), so only the mean and an almost complete single
      // continuation count. Playground at 400 ms: 367 / 28 -> 369 / 28.
      const Continuation g = generatorContinuation(l, 0.3);
      const bool two_rims = s.ellipses[1] >= 0;
      if (two_rims
              ? g.mean() > cfg.max_edge_continuation || g.largest > cfg.max_closed_side_continuation
              : runsOn(g, cfg))
        return false;
    }
    const Eigen::Vector3d size =
        s.type == ShapeType::Cuboid
            ? l.dimensions
            : Eigen::Vector3d(2 * l.dimensions.x(), l.dimensions.y(), 2 * l.dimensions.x());
    if (!(size.minCoeff() >= cfg.min_size_m) || !(size.maxCoeff() <= cfg.max_size_m)) return false;
    s.user_index = int(lifted.size());
    lifted.push_back(l);
    evidence.push_back({support, runs_on});
    return true;
  }
};

namespace {

/// The ground area a shape covers, in millimetres of world x, y (a cylinder's as its bounding
/// square).
cv::RotatedRect footprint(ShapeType type, const Isometry3d& world_T_object,
                          const Eigen::Vector3d& dimensions) {
  const Eigen::Vector3d c = world_T_object.translation() * 1000;
  const Eigen::Vector3d x = world_T_object.linear().col(0);
  const float angle = float(std::atan2(x.y(), x.x()) * 180 / M_PI);
  const cv::Size2f size =
      type == ShapeType::Cuboid
          ? cv::Size2f(float(1000 * dimensions.x()), float(1000 * dimensions.y()))
          : cv::Size2f(float(2000 * dimensions.x()), float(2000 * dimensions.x()));
  return cv::RotatedRect(cv::Point2f(float(c.x()), float(c.y())), size, angle);
}

}  // namespace

DetectionSession::DetectionSession(const Detector& detector, const cv::Mat& image,
                                   const Isometry3d& world_T_camera)
    : state_(std::make_unique<State>()) {
  State& st = *state_;
  st.detector = &detector;
  st.world_T_camera = world_T_camera;
  st.start = Clock::now();
  const Camera& cam = detector.camera();
  if (image.empty()) throw Error("detector: empty image");
  if (image.cols != cam.width() || image.rows != cam.height())
    throw Error(cv::format("detector: image is %dx%d but the camera is %dx%d", image.cols,
                           image.rows, cam.width(), cam.height()));
  if (!world_T_camera.matrix().allFinite()) throw Error("detector: world_T_camera is not finite");
  cv::Mat input;
  if (image.type() == CV_8UC4)
    cv::cvtColor(image, input, cv::COLOR_BGRA2BGR);
  else if (image.type() == CV_8UC3 || image.type() == CV_8UC1)
    input = image;
  else
    throw Error("detector: image must be 8-bit grey, BGR or BGRA");
  st.primitives = extractPrimitives(input, detector.config().primitives);
  if (input.channels() == 3) {
    cv::cvtColor(input, st.smooth_grey, cv::COLOR_BGR2GRAY);
    st.colour = input.clone();  // the caller may reuse its buffer before result() is asked
  } else
    st.smooth_grey = input.clone();
  cv::GaussianBlur(st.smooth_grey, st.smooth_grey, cv::Size(0, 0), 1.5);
  cv::distanceTransform(255 - st.primitives.edges, st.edge_distance, cv::DIST_L2, 3);
  State* raw = state_.get();
  st.grouper = std::make_unique<Grouper>(st.primitives, cam.width(), cam.height(),
                                         detector.config().grouping,
                                         [raw](Shape2D& s) { return raw->accept(s); });
  st.preprocess_ms = std::chrono::duration<double, std::milli>(Clock::now() - st.start).count();
  st.grouper->setTimeOffsetMs(st.preprocess_ms);
}

DetectionSession::DetectionSession(DetectionSession&&) noexcept = default;
DetectionSession& DetectionSession::operator=(DetectionSession&&) noexcept = default;
DetectionSession::~DetectionSession() = default;

const Grouper& DetectionSession::grouper() const { return *state_->grouper; }
const Primitives& DetectionSession::primitives() const { return state_->primitives; }

double DetectionSession::elapsedMs() const {
  return std::chrono::duration<double, std::milli>(Clock::now() - state_->start).count();
}

bool DetectionSession::runUntil(double total_ms) {
  const auto deadline =
      state_->start + std::chrono::microseconds(static_cast<long long>(total_ms * 1000));
  const DetectorConfig& config = state_->detector->config();
  return state_->grouper->run(deadline, config.target_shapes, config.max_search_steps);
}

DetectionResult DetectionSession::result() const {
  const State& st = *state_;
  DetectionResult r;
  r.elapsed_ms = elapsedMs();
  r.search_steps = st.grouper->steps();
  r.lines = st.primitives.lines.size();
  r.arcs = st.primitives.arcs.size();
  r.junctions = st.grouper->junctions().size();
  r.quads = st.grouper->quads().size();
  r.ellipses = st.grouper->ellipses().size();
  r.hypotheses = st.lifted.size();
  const std::vector<Shape2D> ranked = st.grouper->rankedShapes();
  std::vector<Silhouette> silhouettes;  // of r.shapes, index by index
  for (const Shape2D& ranked_shape : ranked) {
    if (ranked_shape.masked || ranked_shape.user_index < 0) continue;
    const Shape2D& s = ranked[size_t(st.tallerExplanation(ranked, ranked_shape))];
    const LiftedShape& l = st.lifted[size_t(s.user_index)];
    // Masking works on shared image features; two hypotheses built from disjoint features of
    // one object (e.g. its silhouette and a printed frame on it, or a two-face box reaching
    // over a neighbour) are caught in 3D instead: solid objects cannot share ground.
    bool duplicate = false;
    const cv::RotatedRect foot = footprint(l.type, l.world_T_object, l.dimensions);
    for (const DetectedShape& k : r.shapes) {
      const cv::RotatedRect other = footprint(k.type, k.world_T_object, k.dimensions);
      std::vector<cv::Point2f> overlap;
      if (cv::rotatedRectangleIntersection(foot, other, overlap) == cv::INTERSECT_NONE ||
          overlap.size() < 3)
        continue;
      const double smaller = std::min(foot.size.area(), other.size.area());
      duplicate |= cv::contourArea(overlap) > 0.1 * smaller;
    }
    if (duplicate) continue;
    Mesh mesh = shapeMesh(l, st.detector->config().mesh_segments);
    silhouettes.push_back({imageSilhouette(mesh, l.camera_T_object, st.detector->camera()),
                           l.camera_T_object.translation().norm()});
    DetectedShape d;
    d.type = s.type;
    d.camera_T_object = l.camera_T_object;
    d.world_T_object = l.world_T_object;
    d.dimensions = l.dimensions;
    d.score = s.significance;
    d.found_ms = s.found_ms;
    d.reprojection_px = l.reprojection_rms_px;
    d.mesh = std::move(mesh);
    d.image_shape = s;
    r.shapes.push_back(std::move(d));
  }
  // A shape standing behind another and mostly covered by it in the image could not have been
  // seen: its evidence is the front one's. The front one may rank lower (a short cylinder
  // lifted from the print on a tall one's top outranks it), so each shape is judged against
  // all others that are still in, down to half its significance.
  std::vector<bool> keep(r.shapes.size(), true);
  for (size_t i = 0; i < r.shapes.size(); ++i)
    for (size_t j = 0; j < r.shapes.size() && keep[i]; ++j)
      if (j != i && keep[j] && r.shapes[j].score >= 0.5 * r.shapes[i].score)
        keep[i] = !hiddenBehind(silhouettes[i], silhouettes[j]);
  std::vector<DetectedShape> visible;
  for (size_t i = 0; i < r.shapes.size(); ++i)
    if (keep[i]) visible.push_back(std::move(r.shapes[i]));
  r.shapes.clear();
  for (DetectedShape& d : visible) {
    const size_t index = size_t(d.image_shape.user_index);
    const DetectionSession::State::Polished& polished = st.polished(index);
    const LiftedShape& p = polished.shape;
    // An object stands on the ground with a base of its own colour at some height its top
    // allows; an outline lifted from ground print, or from a sheet's corner and a stray line,
    // has the ground on both sides of every such base.
    const double base = polished.base_contrast;
    if (base >= 0 && base < st.detector->config().min_base_contrast) continue;
    // And just outside its base lies the ground; outside a base that is a printed band (a
    // flap closed at a band, a can's label read as its foot) lies more of the object.
    const double ground = polished.ground_difference;
    if (ground >= 0 && ground > st.detector->config().max_ground_difference) continue;
    d.camera_T_object = p.camera_T_object;
    d.world_T_object = p.world_T_object;
    d.dimensions = p.dimensions;
    d.mesh = shapeMesh(p, st.detector->config().mesh_segments);
    r.shapes.push_back(std::move(d));
  }
  return r;
}

// ---- detector --------------------------------------------------------------------------------

Detector::Detector(const Camera& camera, const DetectorConfig& config)
    : camera_(camera), config_(config) {
  config_.validate();
}

DetectionSession Detector::start(const cv::Mat& image, const Isometry3d& world_T_camera) const {
  return DetectionSession(*this, image, world_T_camera);
}

DetectionResult Detector::detect(const cv::Mat& image, const Isometry3d& world_T_camera) const {
  DetectionSession s = start(image, world_T_camera);
  s.runUntil(config_.budget_ms);
  return s.result();
}

// ---- overlay ---------------------------------------------------------------------------------

cv::Mat drawDetections(const cv::Mat& image, const Camera& camera, const DetectionResult& result,
                       const Primitives* primitives) {
  cv::Mat out;
  if (image.channels() == 1)
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else
    out = image.clone();
  if (primitives)
    for (const auto& l : primitives->lines)
      cv::line(out, cv::Point2d(l.a.x(), l.a.y()), cv::Point2d(l.b.x(), l.b.y()),
               cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
  const cv::Scalar colours[3] = {cv::Scalar(0, 255, 0), cv::Scalar(255, 160, 0),
                                 cv::Scalar(0, 200, 255)};
  int index = 0;
  for (const DetectedShape& s : result.shapes) {
    const cv::Scalar col = colours[int(s.type)];
    for (const GeometryEdge& e : creaseEdges(s.mesh, 20 * M_PI / 180)) {
      const Eigen::Vector3d a = s.camera_T_object * e.a.cast<double>();
      const Eigen::Vector3d b = s.camera_T_object * e.b.cast<double>();
      if (a.z() <= 1e-3 || b.z() <= 1e-3) continue;
      const Eigen::Vector2d pa = camera.project(a), pb = camera.project(b);
      cv::line(out, cv::Point2d(pa.x(), pa.y()), cv::Point2d(pb.x(), pb.y()), col, 2, cv::LINE_AA);
    }
    const Eigen::Vector2d c = camera.project(s.camera_T_object.translation());
    const std::string label =
        s.type == ShapeType::Cuboid
            ? cv::format("#%d cuboid %.0fx%.0fx%.0f mm", index, 1000 * s.dimensions.x(),
                         1000 * s.dimensions.y(), 1000 * s.dimensions.z())
            : cv::format("#%d %s r%.0f h%.0f mm", index, toString(s.type), 1000 * s.dimensions.x(),
                         1000 * s.dimensions.y());
    cv::putText(out, label, cv::Point2d(c.x() - 60, c.y()), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(out, label, cv::Point2d(c.x() - 60, c.y()), cv::FONT_HERSHEY_SIMPLEX, 0.45, col, 1,
                cv::LINE_AA);
    ++index;
  }
  return out;
}

}  // namespace blort::detector
