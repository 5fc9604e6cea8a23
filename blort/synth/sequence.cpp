#include "blort/synth/sequence.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/core/math_constants.h"
#include "blort/core/pose_io.h"
#include "blort/gl/renderer.h"

namespace blort::synth {
namespace fs = std::filesystem;
namespace {

// All randomness goes through cv::RNG: unlike std:: distributions its output is specified by
// OpenCV itself, so a seed gives the same sequence on every platform and compiler.
uint64_t mixSeed(unsigned seed, uint64_t stream) {
  uint64_t x = (uint64_t(seed) + 1) * 0x9E3779B97F4A7C15ull ^ (stream * 0xBF58476D1CE4E5B9ull);
  x ^= x >> 31;
  return x ? x : 1;  // cv::RNG treats state 0 specially
}

double uniform(cv::RNG& rng, double a, double b) { return rng.uniform(a, b); }

Eigen::Vector3d gauss3(cv::RNG& rng) {
  return {rng.gaussian(1.0), rng.gaussian(1.0), rng.gaussian(1.0)};
}

Eigen::Vector3d unit3(cv::RNG& rng) {
  for (;;) {
    const Eigen::Vector3d v = gauss3(rng);
    if (v.norm() > 1e-6) return v.normalized();
  }
}

/// BGR colour from hue [0,360), saturation and value in [0,1].
cv::Scalar hsv(double h, double s, double v) {
  h = std::fmod(std::fmod(h, 360.0) + 360.0, 360.0);
  const double c = v * s, x = c * (1 - std::fabs(std::fmod(h / 60.0, 2.0) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h / 60.0)) {
    case 0:
      r = c, g = x;
      break;
    case 1:
      r = x, g = c;
      break;
    case 2:
      g = c, b = x;
      break;
    case 3:
      g = x, b = c;
      break;
    case 4:
      r = x, b = c;
      break;
    default:
      r = c, b = x;
      break;
  }
  return cv::Scalar(255 * (b + m), 255 * (g + m), 255 * (r + m));
}

/// Mostly muted colours, like real rooms; now and then a saturated one (labels, toys).
cv::Scalar sceneColour(cv::RNG& rng) {
  const bool vivid = rng.uniform(0.0, 1.0) < 0.2;
  return hsv(rng.uniform(0.0, 360.0), vivid ? rng.uniform(0.5, 0.9) : rng.uniform(0.0, 0.4),
             rng.uniform(0.12, 0.95));
}

const char* const kWords[] = {"BLORT",       "TEA",         "MILK",   "Organic", "fresh",
                              "NET WT 250g", "Best before", "SALE",   "recycle", "Nr. 42",
                              "open here",   "ZURICH",      "wien",   "Lot 7A",  "100%",
                              "made in EU",  "keep dry",    "cereal", "COFFEE",  "Kitchen",
                              "label",       "Vision",      "robot"};
constexpr int kWordCount = sizeof(kWords) / sizeof(kWords[0]);
const int kFonts[] = {cv::FONT_HERSHEY_SIMPLEX, cv::FONT_HERSHEY_DUPLEX,
                      cv::FONT_HERSHEY_COMPLEX, cv::FONT_HERSHEY_TRIPLEX,
                      cv::FONT_HERSHEY_PLAIN,   cv::FONT_HERSHEY_SCRIPT_SIMPLEX};

const char* randomWord(cv::RNG& rng) { return kWords[rng.uniform(0, kWordCount)]; }
int randomFont(cv::RNG& rng) { return kFonts[rng.uniform(0, 6)]; }

/// Draws `patch` rotated by angle_deg about its centre with its centre at `centre`; pixels
/// outside the rotated patch stay untouched (BORDER_TRANSPARENT), so no mask is needed.
void stampRotated(cv::Mat& img, const cv::Mat& patch, cv::Point2d centre, double angle_deg) {
  cv::Mat M =
      cv::getRotationMatrix2D(cv::Point2f(patch.cols / 2.f, patch.rows / 2.f), angle_deg, 1.0);
  M.at<double>(0, 2) += centre.x - patch.cols / 2.0;
  M.at<double>(1, 2) += centre.y - patch.rows / 2.0;
  cv::warpAffine(patch, img, M, img.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
}

/// Text rotated at any angle: rendered into a mask, rotated, blended in `colour`.
void drawRotatedText(cv::Mat& img, const std::string& text, cv::Point2d centre, double angle_deg,
                     int font, double scale, int thickness, const cv::Scalar& colour) {
  int base = 0;
  const cv::Size ts = cv::getTextSize(text, font, scale, thickness, &base);
  if (ts.width <= 0 || ts.height <= 0) return;
  cv::Mat mask =
      cv::Mat::zeros(ts.height + base + 2 * thickness + 4, ts.width + 2 * thickness + 4, CV_8U);
  cv::putText(mask, text, {thickness + 2, ts.height + thickness + 2}, font, scale, 255, thickness,
              cv::LINE_AA);
  cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(mask.cols / 2.f, mask.rows / 2.f), angle_deg, 1);
  M.at<double>(0, 2) += centre.x - mask.cols / 2.0;
  M.at<double>(1, 2) += centre.y - mask.rows / 2.0;
  cv::Mat warped;
  cv::warpAffine(mask, warped, M, img.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  const cv::Rect box = cv::boundingRect(warped);
  if (box.area() == 0) return;
  cv::Mat roi = img(box), a = warped(box);
  for (int y = 0; y < roi.rows; ++y)
    for (int x = 0; x < roi.cols; ++x) {
      const float w = a.at<uint8_t>(y, x) / 255.f;
      if (w <= 0) continue;
      cv::Vec3b& p = roi.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) p[c] = cv::saturate_cast<uint8_t>((1 - w) * p[c] + w * colour[c]);
    }
}

/// Random simple polygon: vertices at sorted angles around a centre with random radii.
std::vector<cv::Point> randomPolygon(cv::RNG& rng, cv::Point2d c, double size) {
  const int n = rng.uniform(3, 8);
  std::vector<double> ang(n);
  for (double& a : ang) a = rng.uniform(0.0, 2 * kPi);
  std::sort(ang.begin(), ang.end());
  std::vector<cv::Point> pts;
  for (double a : ang) {
    const double r = size * rng.uniform(0.35, 1.0);
    pts.emplace_back(cvRound(c.x + r * std::cos(a)), cvRound(c.y + r * std::sin(a)));
  }
  return pts;
}

std::vector<cv::Point> rotatedRect(cv::Point2d c, double w, double h, double angle_deg) {
  cv::Point2f p[4];
  cv::RotatedRect(cv::Point2f(float(c.x), float(c.y)), cv::Size2f(float(w), float(h)),
                  float(angle_deg))
      .points(p);
  return {p[0], p[1], p[2], p[3]};
}

/// A small patch with a regular pattern (stripes, checker, dots): book spines, fabric, tiles.
cv::Mat patternPatch(cv::RNG& rng, int w, int h) {
  cv::Mat p(std::max(h, 4), std::max(w, 4), CV_8UC3, sceneColour(rng));
  const cv::Scalar c2 = sceneColour(rng);
  const int period = std::max(2, rng.uniform(3, 18));
  switch (rng.uniform(0, 3)) {
    case 0:
      for (int x = 0; x < p.cols; x += period)
        cv::rectangle(p, {x, 0}, {x + std::max(1, period / 2) - 1, p.rows - 1}, c2, cv::FILLED);
      break;
    case 1:
      for (int y = 0; y < p.rows; y += period)
        for (int x = ((y / period) % 2) * period; x < p.cols; x += 2 * period)
          cv::rectangle(p, {x, y}, {x + period - 1, y + period - 1}, c2, cv::FILLED);
      break;
    default:
      for (int y = period / 2; y < p.rows; y += period)
        for (int x = period / 2; x < p.cols; x += period)
          cv::circle(p, {x, y}, std::max(1, period / 3), c2, cv::FILLED, cv::LINE_AA);
      break;
  }
  return p;
}

/// One random clutter element of roughly `size` pixels.
void drawClutterShape(cv::Mat& img, cv::RNG& rng, double size) {
  const cv::Point2d c(rng.uniform(0.0, double(img.cols)), rng.uniform(0.0, double(img.rows)));
  const cv::Scalar col = sceneColour(rng);
  const int lt = rng.uniform(0, 2) ? cv::LINE_AA : cv::LINE_8;
  const bool filled = rng.uniform(0.0, 1.0) < 0.65;
  const int thick = filled ? cv::FILLED : std::max(1, cvRound(rng.uniform(1.0, 1 + size / 15)));
  switch (rng.uniform(0, 9)) {
    case 0:
    case 1: {  // rotated rectangle (boxes, books, frames)
      const auto pts = rotatedRect(c, size * rng.uniform(0.4, 2.0), size * rng.uniform(0.3, 1.5),
                                   rng.uniform(0.0, 180.0));
      if (filled)
        cv::fillConvexPoly(img, pts, col, lt);
      else
        cv::polylines(img, pts, true, col, thick, lt);
      break;
    }
    case 2: {
      const auto pts = randomPolygon(rng, c, size);
      if (filled)
        cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts}, col, lt);
      else
        cv::polylines(img, pts, true, col, thick, lt);
      break;
    }
    case 3: {  // ellipse or arc (cups, plates, cables)
      const cv::Size axes(std::max(1, cvRound(size * rng.uniform(0.2, 1.0))),
                          std::max(1, cvRound(size * rng.uniform(0.2, 1.0))));
      const double a0 = filled ? 0 : rng.uniform(0.0, 360.0);
      const double a1 = filled ? 360 : a0 + rng.uniform(60.0, 360.0);
      cv::ellipse(img, c, axes, rng.uniform(0.0, 180.0), a0, a1, col, thick, lt);
      break;
    }
    case 4: {  // straight line
      const double a = rng.uniform(0.0, kPi), l = size * rng.uniform(0.5, 3.0);
      cv::line(img, c, c + cv::Point2d(l * std::cos(a), l * std::sin(a)), col, rng.uniform(1, 5),
               lt);
      break;
    }
    case 5: {  // polyline (cables, drawings)
      std::vector<cv::Point> pts{c};
      double a = rng.uniform(0.0, 2 * kPi);
      for (int i = 0; i < rng.uniform(2, 6); ++i) {
        a += rng.uniform(-1.2, 1.2);
        const cv::Point2d next =
            cv::Point2d(pts.back()) + size * 0.6 * cv::Point2d(std::cos(a), std::sin(a));
        pts.push_back(next);
      }
      cv::polylines(img, pts, false, col, rng.uniform(1, 4), lt);
      break;
    }
    case 6: {  // text at any orientation
      const double angle = rng.uniform(0, 3) ? rng.uniform(-10.0, 10.0) : rng.uniform(0.0, 360.0);
      drawRotatedText(img, randomWord(rng), c, angle, randomFont(rng), std::max(0.35, size / 40.0),
                      rng.uniform(1, 3), col);
      break;
    }
    case 7: {  // patterned patch
      const cv::Mat p = patternPatch(rng, cvRound(size * rng.uniform(0.5, 1.6)),
                                     cvRound(size * rng.uniform(0.5, 1.6)));
      stampRotated(img, p, c, rng.uniform(0.0, 180.0));
      break;
    }
    default: {  // shaded rectangle (a gradient: soft intensity edges next to sharp ones)
      const int w = std::max(4, cvRound(size * rng.uniform(0.5, 1.8)));
      const int h = std::max(4, cvRound(size * rng.uniform(0.5, 1.8)));
      cv::Mat p(h, w, CV_8UC3);
      const cv::Scalar a = sceneColour(rng), b = sceneColour(rng);
      for (int x = 0; x < w; ++x) {
        const double t = double(x) / std::max(1, w - 1);
        p.col(x).setTo(a * (1 - t) + b * t);
      }
      stampRotated(img, p, c, rng.uniform(0.0, 180.0));
      break;
    }
  }
}

/// Pastes real photos (ViSP's test images) as posters into the collage.
void pastePhotos(cv::Mat& img, cv::RNG& rng, const std::string& photo_dir) {
  if (photo_dir.empty()) return;
  std::error_code ec;
  if (!fs::is_directory(photo_dir, ec)) return;
  const char* const candidates[] = {"Klimt/Klimt.png",
                                    "Solvay/Solvay_conference_1927_Version2_640x440.png",
                                    "calibration/grid36-01.pgm", "mire/mire.jpg"};
  std::vector<cv::Mat> photos;
  for (const char* c : candidates) {
    cv::Mat p = cv::imread((fs::path(photo_dir) / c).string(), cv::IMREAD_COLOR);
    if (!p.empty()) photos.push_back(p);
  }
  if (photos.empty()) return;
  // A random subset of 2-3 distinct photos (partial Fisher-Yates shuffle).
  const int n = std::min<int>(int(photos.size()), rng.uniform(2, 4));
  for (int i = 0; i < n; ++i) {
    std::swap(photos[i], photos[i + rng.uniform(0, int(photos.size()) - i)]);
    const cv::Mat& src = photos[i];
    const double longest = rng.uniform(0.22, 0.5) * std::max(img.cols, img.rows);
    const double s = longest / std::max(src.cols, src.rows);
    cv::Mat p;
    cv::resize(src, p, cv::Size(), s, s, cv::INTER_AREA);
    // Grey photos get a tint: printed posters under room light are rarely neutral.
    const cv::Scalar tint = hsv(rng.uniform(0.0, 360.0), rng.uniform(0.0, 0.25), 1.0);
    cv::multiply(p, tint, p, 1.0 / 255);
    cv::copyMakeBorder(p, p, 4, 4, 4, 4, cv::BORDER_CONSTANT, cv::Scalar(235, 235, 235));
    stampRotated(img, p, {rng.uniform(0.0, double(img.cols)), rng.uniform(0.0, double(img.rows))},
                 rng.uniform(-12.0, 12.0));
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

Variant parseVariant(const std::string& name) {
  if (name == "regular") return Variant::Regular;
  if (name == "light") return Variant::Light;
  if (name == "noise") return Variant::Noise;
  if (name == "occlusion") return Variant::Occlusion;
  throw Error("unknown sequence variant '" + name + "' (regular, light, noise, occlusion)");
}

const char* toString(Variant variant) {
  switch (variant) {
    case Variant::Regular:
      return "regular";
    case Variant::Light:
      return "light";
    case Variant::Noise:
      return "noise";
    case Variant::Occlusion:
      return "occlusion";
  }
  return "?";
}

void SequenceSpec::validate() const {
  auto bad = [](const std::string& what) { throw Error("SequenceSpec: " + what); };
  if (width < 16 || height < 16) bad("width and height must be at least 16");
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
    bad("fx and fy must be positive");
  if (frames < 1) bad("frames must be at least 1");
  if (!(distance_m > 0) || !std::isfinite(distance_m)) bad("distance_m must be positive");
  if (!(max_rot_deg_per_frame >= 0) || !std::isfinite(max_rot_deg_per_frame))
    bad("max_rot_deg_per_frame must be >= 0");
  if (!(max_trans_m_per_frame >= 0) || !std::isfinite(max_trans_m_per_frame))
    bad("max_trans_m_per_frame must be >= 0");
  if (!(burst_factor >= 1) || !std::isfinite(burst_factor)) bad("burst_factor must be >= 1");
  if (!(background_pan_px_per_frame >= 0) || background_pan_px_per_frame > 50)
    bad("background_pan_px_per_frame must be in [0, 50]");
  if (supersample < 1 || supersample > 4) bad("supersample must be in [1, 4]");
}

Camera SequenceSpec::camera() const {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = fx;
  K(1, 1) = fy;
  K(0, 2) = (width - 1) / 2.0;
  K(1, 2) = (height - 1) / 2.0;
  return Camera(width, height, K);
}

// ---------------------------------------------------------------------------------------------
// Trajectory

namespace {

/// Where the bounding-sphere centre may go: each image border (inset by a margin) together with
/// the camera centre spans a plane; the sphere is inside the image exactly when its centre is at
/// least r in front of all four planes. With the depth slab this is a convex polyhedron, so a
/// straight step towards an interior point never leaves it.
struct ViewRegion {
  std::array<Eigen::Vector3d, 4> normals;  // inward unit normals of the border planes
  double radius, z_min, z_max;

  ViewRegion(const Camera& cam, double margin_px, double radius_m, double z_lo, double z_hi)
      : radius(radius_m), z_min(z_lo), z_max(z_hi) {
    const double xl = (margin_px - cam.cx()) / cam.fx();
    const double xr = (cam.width() - 1 - margin_px - cam.cx()) / cam.fx();
    const double yt = (margin_px - cam.cy()) / cam.fy();
    const double yb = (cam.height() - 1 - margin_px - cam.cy()) / cam.fy();
    // Plane through the origin containing the border ray: inward normal is perpendicular to it.
    normals[0] = Eigen::Vector3d(1, 0, -xl).normalized();
    normals[1] = Eigen::Vector3d(-1, 0, xr).normalized();
    normals[2] = Eigen::Vector3d(0, 1, -yt).normalized();
    normals[3] = Eigen::Vector3d(0, -1, yb).normalized();
  }
  bool contains(const Eigen::Vector3d& p) const {
    if (p.z() < z_min || p.z() > z_max) return false;
    for (const auto& n : normals)
      if (n.dot(p) < radius) return false;
    return true;
  }
};

}  // namespace

Sequence makeTrajectory(const SequenceSpec& spec, const Mesh& mesh) {
  spec.validate();
  if (mesh.vertices.empty()) throw Error("makeTrajectory: mesh has no vertices");
  const Camera camera = spec.camera();
  const Eigen::Vector3d centre_obj = mesh.boundingCenter().cast<double>();
  const double r = mesh.boundingRadius();
  const double d = spec.distance_m;
  const double margin = 0.03 * std::min(spec.width, spec.height);
  const ViewRegion region(camera, margin, r, 0.8 * d, 1.25 * d);
  // Wander targets come from a smaller region so that the object mostly turns before it reaches
  // the image border instead of being pushed back there.
  const ViewRegion inner(camera, 2 * margin, 1.3 * r, 0.85 * d, 1.15 * d);
  const Eigen::Vector3d home(0, 0, d);
  if (!region.contains({0, 0, 0.8 * d}) || 0.8 * d <= 1.2 * r)
    throw Error(
        cv::format("makeTrajectory: the object (bounding radius %.3f m) does not fit in a "
                   "%dx%d view at %.3f m; increase distance_m",
                   r, spec.width, spec.height, 0.8 * d));

  cv::RNG rng(mixSeed(spec.seed, 1));
  const double max_rot = spec.max_rot_deg_per_frame * kPi / 180;
  const double max_trans = spec.max_trans_m_per_frame;
  const int F = spec.frames;

  // Speed multiplier per frame: 1 except a few bursts that rise smoothly to burst_factor.
  std::vector<double> burst(F, 1.0);
  if (F >= 30 && spec.burst_factor > 1) {
    const int n = std::max(1, F / 60);
    for (int b = 0; b < n; ++b) {
      const int len = rng.uniform(5, 9);
      const int start = rng.uniform(10, std::max(11, F - len - 1));
      for (int k = 0; k < len && start + k < F; ++k)
        burst[start + k] = std::max(burst[start + k],
                                    1 + (spec.burst_factor - 1) * std::sin(kPi * (k + 0.5) / len));
    }
  }

  auto sampleTarget = [&]() -> Eigen::Vector3d {
    for (int i = 0; i < 200; ++i) {
      const double z = uniform(rng, inner.z_min, inner.z_max);
      const Eigen::Vector3d q(uniform(rng, -0.5, 0.5) * z * spec.width / spec.fx,
                              uniform(rng, -0.5, 0.5) * z * spec.height / spec.fy, z);
      if (inner.contains(q)) return q;
    }
    return home;
  };

  // Random initial orientation (uniform on SO(3)); the centre starts near the image centre.
  Eigen::Quaterniond q0(rng.gaussian(1), rng.gaussian(1), rng.gaussian(1), rng.gaussian(1));
  if (q0.norm() < 1e-9) q0 = Eigen::Quaterniond::Identity();
  Eigen::Matrix3d R = q0.normalized().toRotationMatrix();
  Eigen::Vector3d p = home;
  Eigen::Vector3d target = sampleTarget();
  Eigen::Vector3d dir = (target - p).norm() > 1e-9 ? (target - p).normalized() : unit3(rng);
  Eigen::Vector3d axis = unit3(rng);
  double speed_t = 0.7, speed_r = 0.7, goal_t = 0.7, goal_r = 0.7;

  auto pose = [&]() {
    Isometry3d T = Isometry3d::Identity();
    T.linear() = R;
    T.translation() = p - R * centre_obj;  // rotation is about the bounding-sphere centre
    return T;
  };
  Sequence seq{camera, {}};
  seq.camera_T_object.reserve(F);
  seq.camera_T_object.push_back(pose());
  for (int t = 1; t < F; ++t) {
    // Speeds: bounded random walks, low-pass filtered so the motion has no jerks.
    goal_t = std::clamp(goal_t + 0.12 * rng.gaussian(1), 0.45, 1.0);
    goal_r = std::clamp(goal_r + 0.12 * rng.gaussian(1), 0.45, 1.0);
    speed_t = 0.85 * speed_t + 0.15 * goal_t;
    speed_r = 0.85 * speed_r + 0.15 * goal_r;
    const double ramp = std::min(1.0, t / 6.0);  // gentle start from the initial pose
    const double m = burst[t] * ramp;

    if ((target - p).norm() < 0.15 * r || t % 45 == 0) target = sampleTarget();
    const Eigen::Vector3d to_target = target - p;
    Eigen::Vector3d pull = to_target.norm() > 1e-9 ? to_target.normalized() : Eigen::Vector3d();
    dir = 0.85 * dir + 0.3 * gauss3(rng) + 0.35 * pull;
    dir.z() *= 0.7;  // depth changes are slower than lateral ones, as with a hand-held camera
    if (dir.norm() < 1e-9) dir = unit3(rng);
    dir.normalize();
    Eigen::Vector3d v = dir * (speed_t * m * max_trans);
    if (!region.contains(p + v)) {
      // Head back towards the centre with the same speed (stays inside: the region is convex).
      const Eigen::Vector3d back = home - p;
      v = back.norm() > 1e-12 ? Eigen::Vector3d(back.normalized() * std::min(v.norm(), back.norm()))
                              : Eigen::Vector3d::Zero().eval();
      if (v.norm() > 1e-12) dir = v.normalized();
    }
    p += v;

    axis = (axis + 0.18 * gauss3(rng)).normalized();
    R = Eigen::AngleAxisd(speed_r * m * max_rot, axis).toRotationMatrix() * R;
    R = Eigen::Quaterniond(R).normalized().toRotationMatrix();  // no drift from round-off
    seq.camera_T_object.push_back(pose());
  }
  return seq;
}

// ---------------------------------------------------------------------------------------------
// Background

cv::Mat makeClutter(int width, int height, unsigned seed, const std::string& photo_dir) {
  if (width < 1 || height < 1) throw Error("makeClutter: size must be positive");
  cv::RNG rng(mixSeed(seed, 2));
  const double dim = std::min(width, height);

  // 1. Low-frequency colour field: walls, floor, out-of-focus room.
  cv::Mat low(rng.uniform(3, 7), rng.uniform(3, 7), CV_8UC3);
  for (int y = 0; y < low.rows; ++y)
    for (int x = 0; x < low.cols; ++x) {
      const cv::Scalar c = sceneColour(rng);
      low.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(c[0]), uint8_t(c[1]), uint8_t(c[2]));
    }
  cv::Mat img;
  cv::resize(low, img, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);

  // 2. Far layer: large shapes, then a strong blur (depth of field).
  for (int i = 0; i < 18; ++i) drawClutterShape(img, rng, dim * rng.uniform(0.1, 0.4));
  cv::GaussianBlur(img, img, cv::Size(), 0.012 * dim + 2);

  // 3. Furniture: a table top with wood grain across the lower part, a shelf edge above.
  {
    const int top = cvRound(height * rng.uniform(0.55, 0.8));
    cv::Mat grain(8, std::max(8, width / 40), CV_8UC3);
    const cv::Scalar wood =
        hsv(rng.uniform(20.0, 40.0), rng.uniform(0.3, 0.6), rng.uniform(0.35, 0.75));
    for (int y = 0; y < grain.rows; ++y)
      for (int x = 0; x < grain.cols; ++x) {
        const double k = rng.uniform(0.8, 1.15);
        grain.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uint8_t>(wood[0] * k),
                                              cv::saturate_cast<uint8_t>(wood[1] * k),
                                              cv::saturate_cast<uint8_t>(wood[2] * k));
      }
    cv::Mat table;
    cv::resize(grain, table, cv::Size(width, height - top), 0, 0, cv::INTER_CUBIC);
    table.copyTo(img(cv::Rect(0, top, width, height - top)));
    cv::line(img, {0, top}, {width - 1, top}, hsv(30, 0.4, 0.2), 2, cv::LINE_AA);
    const int shelf = cvRound(height * rng.uniform(0.15, 0.4));
    cv::rectangle(img, {0, shelf}, {width - 1, shelf + cvRound(0.02 * dim) + 2}, sceneColour(rng),
                  cv::FILLED);
  }

  // 4. Real photos as posters (optional).
  pastePhotos(img, rng, photo_dir);

  // 5. Mid layer (slightly blurred) and near layer (sharp) clutter at log-uniform scales.
  const int n = std::max(20, width * height / 1500);
  for (int i = 0; i < n; ++i) {
    drawClutterShape(img, rng, std::exp(rng.uniform(std::log(4.0), std::log(0.2 * dim))));
    if (i == n / 2) cv::GaussianBlur(img, img, cv::Size(), 1.2);
  }

  // 6. Fine grain: real surfaces are never flat.
  cv::Mat grain(img.size(), CV_16SC3);
  rng.fill(grain, cv::RNG::NORMAL, 0, 3);
  cv::Mat img16;
  img.convertTo(img16, CV_16SC3);
  img16 += grain;
  img16.convertTo(img, CV_8UC3);
  cv::GaussianBlur(img, img, cv::Size(), 0.5);
  return img;
}

// ---------------------------------------------------------------------------------------------
// Object textures

namespace {

/// Writes `text` scaled to fit max_w (and at most max_h tall) centred at c.
void fittedText(cv::Mat& img, const std::string& text, cv::Point2d c, double max_w, double max_h,
                int font, const cv::Scalar& colour, int thickness) {
  int base = 0;
  const cv::Size ts = cv::getTextSize(text, font, 1.0, thickness, &base);
  const double s = std::min(max_w / std::max(1, ts.width), max_h / std::max(1, ts.height));
  const cv::Size t2 = cv::getTextSize(text, font, s, thickness, &base);
  cv::putText(img, text, {cvRound(c.x - t2.width / 2.0), cvRound(c.y + t2.height / 2.0)}, font, s,
              colour, thickness, cv::LINE_AA);
}

/// Packaging artwork for one side of size w x h pixels.
cv::Mat boxSide(cv::RNG& rng, int w, int h, double brand_hue, bool vertical, int side) {
  const cv::Scalar bg =
      hsv(brand_hue + rng.uniform(-15.0, 15.0), rng.uniform(0.45, 0.85), rng.uniform(0.55, 0.9));
  const cv::Scalar accent = hsv(brand_hue + 180 + rng.uniform(-30.0, 30.0), 0.8, 0.9);
  const cv::Scalar dark(30, 30, 30), light(245, 245, 245);
  cv::Mat img(h, w, CV_8UC3, bg);
  const double u = std::min(w, h) / 100.0;  // 1% of the shorter side
  for (int y = 0; y < h; ++y) {             // vertical shading gradient
    cv::Mat row = img.row(y);
    row *= 1.05 - 0.15 * y / h;
  }
  cv::rectangle(img, {cvRound(3 * u), cvRound(3 * u)}, {w - cvRound(3 * u), h - cvRound(3 * u)},
                light, std::max(1, cvRound(1.5 * u)), cv::LINE_AA);
  if (vertical) {
    // A band with the brand name, a round logo, small print and (one side) a barcode.
    const int band_y = cvRound(h * rng.uniform(0.15, 0.45)), band_h = cvRound(h * 0.22);
    cv::rectangle(img, {0, band_y}, {w - 1, band_y + band_h}, accent, cv::FILLED);
    fittedText(img, side % 2 ? "BLORT" : randomWord(rng), {w / 2.0, band_y + band_h / 2.0}, 0.8 * w,
               0.7 * band_h, cv::FONT_HERSHEY_TRIPLEX, dark, std::max(1, cvRound(u)));
    const cv::Point lc(cvRound(w * rng.uniform(0.2, 0.8)), cvRound(band_y + band_h + 0.2 * h));
    const int lr = cvRound(0.12 * std::min(w, h));
    cv::circle(img, lc, lr, light, cv::FILLED, cv::LINE_AA);
    cv::circle(img, lc, cvRound(lr * 0.65), accent, std::max(1, cvRound(1.5 * u)), cv::LINE_AA);
    const auto tri = rotatedRect(lc, lr * 0.7, lr * 0.7, rng.uniform(0.0, 90.0));
    cv::fillConvexPoly(img, tri, dark, cv::LINE_AA);
    const int lines = rng.uniform(2, 5);
    for (int i = 0; i < lines; ++i)
      cv::putText(img, randomWord(rng), {cvRound(6 * u), cvRound(h * (0.08 + 0.045 * i) + 4 * u)},
                  cv::FONT_HERSHEY_SIMPLEX, 0.25 * u, i % 2 ? dark : light,
                  std::max(1, cvRound(0.4 * u)), cv::LINE_AA);
    if (side == 1) {
      int x = cvRound(0.55 * w);
      const int y0 = cvRound(0.78 * h), y1 = cvRound(0.93 * h);
      cv::rectangle(img, {x - cvRound(2 * u), y0 - cvRound(2 * u)},
                    {cvRound(0.93 * w), y1 + cvRound(2 * u)}, light, cv::FILLED);
      while (x < 0.92 * w) {
        const int bw = std::max(1, cvRound(u * rng.uniform(0.3, 1.5)));
        cv::rectangle(img, {x, y0}, {x + bw - 1, y1}, dark, cv::FILLED);
        x += bw + std::max(1, cvRound(u * rng.uniform(0.3, 1.2)));
      }
    }
  } else {
    // Top/bottom: a grid of small print and a couple of arrows ("open here").
    const int rows = 6;
    for (int i = 0; i < rows; ++i)
      cv::putText(img, randomWord(rng), {cvRound(8 * u), cvRound(h * (i + 1.0) / (rows + 1))},
                  randomFont(rng), 0.3 * u, i % 2 ? dark : light, std::max(1, cvRound(0.5 * u)),
                  cv::LINE_AA);
    const cv::Point a(cvRound(0.75 * w), cvRound(0.5 * h));
    cv::arrowedLine(img, a - cv::Point(cvRound(12 * u), 0), a + cv::Point(cvRound(12 * u), 0),
                    accent, std::max(1, cvRound(2 * u)), cv::LINE_AA, 0, 0.4);
    cv::circle(img, {cvRound(0.75 * w), cvRound(0.25 * h)}, cvRound(8 * u), accent, cv::FILLED,
               cv::LINE_AA);
  }
  return img;
}

}  // namespace

cv::Mat makeBoxTexture(const Eigen::Vector3f& extents, unsigned seed, int cell_px) {
  if (!(extents.minCoeff() > 0) || cell_px < 16)
    throw Error("makeBoxTexture: extents must be positive and cell_px >= 16");
  cv::RNG rng(mixSeed(seed, 3));
  // Side sizes (width along the cell's image right, height along its image down), in the atlas
  // order of makeBox: +X, -X, +Y, -Y, +Z, -Z.
  const float ex = extents.x(), ey = extents.y(), ez = extents.z();
  const float dims[6][2] = {{ey, ez}, {ey, ez}, {ex, ez}, {ex, ez}, {ex, ey}, {ex, ey}};
  const double hue = rng.uniform(0.0, 360.0);
  cv::Mat atlas(2 * cell_px, 3 * cell_px, CV_8UC3);
  for (int f = 0; f < 6; ++f) {
    const double s = cell_px / std::max(dims[f][0], dims[f][1]);
    const int w = std::max(16, cvRound(dims[f][0] * s)), h = std::max(16, cvRound(dims[f][1] * s));
    const cv::Mat side = boxSide(rng, w, h, hue, f < 4, f);
    cv::resize(side, atlas(cv::Rect((f % 3) * cell_px, (f / 3) * cell_px, cell_px, cell_px)),
               cv::Size(cell_px, cell_px), 0, 0, cv::INTER_AREA);
  }
  return atlas;
}

cv::Mat makeCylinderTexture(unsigned seed, int width_px) {
  if (width_px < 32) throw Error("makeCylinderTexture: width_px must be >= 32");
  cv::RNG rng(mixSeed(seed, 4));
  const int W = width_px, H = width_px;
  cv::Mat atlas(H, W, CV_8UC3, cv::Scalar(180, 180, 180));
  // Side label (upper half): stripes, a band with repeated brand text, a few logos.
  const double hue = rng.uniform(0.0, 360.0);
  cv::Mat label = atlas(cv::Rect(0, 0, W, H / 2));
  label.setTo(hsv(hue, 0.7, 0.8));
  const int band_y = cvRound(0.3 * label.rows), band_h = cvRound(0.3 * label.rows);
  cv::rectangle(label, {0, band_y}, {W - 1, band_y + band_h}, cv::Scalar(240, 240, 240),
                cv::FILLED);
  for (int k = 0; k < 3; ++k)
    fittedText(label, k % 2 ? "BLORT" : randomWord(rng), {W * (k + 0.5) / 3, band_y + band_h / 2.0},
               0.28 * W, 0.7 * band_h, cv::FONT_HERSHEY_DUPLEX, hsv(hue + 180, 0.8, 0.4), 2);
  for (int x = 0; x < W; x += W / 24)
    cv::line(label, {x, cvRound(0.8 * label.rows)}, {x + W / 48, label.rows - 1},
             hsv(hue + 40, 0.9, 0.5), std::max(1, W / 200), cv::LINE_AA);
  for (int k = 0; k < 4; ++k)
    cv::circle(label, {cvRound(W * (k + 0.25) / 4), cvRound(0.15 * label.rows)},
               cvRound(0.08 * label.rows), hsv(hue + 180, 0.6, 0.9), cv::FILLED, cv::LINE_AA);
  // Caps (lower half): metal discs with concentric rings.
  for (int k = 0; k < 2; ++k) {
    const cv::Point c(cvRound(W * (0.25 + 0.5 * k)), cvRound(0.75 * H));
    const int r = W / 4;
    cv::circle(atlas, c, r, cv::Scalar(200, 200, 205), cv::FILLED, cv::LINE_AA);
    for (int ring = 1; ring < 5; ++ring)
      cv::circle(atlas, c, r * ring / 5, cv::Scalar(120, 120, 125), std::max(1, W / 256),
                 cv::LINE_AA);
    fittedText(atlas, k ? "LOT 7A" : "BLORT", c, 0.5 * r, 0.2 * r, cv::FONT_HERSHEY_SIMPLEX,
               cv::Scalar(40, 40, 40), 2);
  }
  return atlas;
}

cv::Mat makeCylinderLabelTexture(unsigned seed, int width_px) {
  cv::Mat atlas = makeCylinderTexture(seed, width_px);  // caps (lower half)
  cv::RNG rng(mixSeed(seed, 6));
  const double hue = rng.uniform(0.0, 360.0);
  const int W = width_px, H = width_px / 2;
  for (int k = 0, x = 0; k < 3; ++k) {
    const int w = k == 2 ? W - x : W / 3;
    boxSide(rng, w, H, hue, true, k).copyTo(atlas(cv::Rect(x, 0, w, H)));
    x += w;
  }
  return atlas;
}

Mesh makeTableScene(unsigned seed) {
  // Layout on a 13 x 9 cm plate whose top is z = 0 (metres): four boxes (one stacked, turned
  // 30 deg) and four cylinders (one lying), each with its own print. Cylinder segments are
  // chosen so the faces add up to the paper's 1536: 6 + 4 x 6 + 3 x 384 + 360 (a cylinder has
  // segments + 2 faces).
  struct BoxSpec {
    Eigen::Vector3f extents, centre;
    float yaw_deg;
  };
  const BoxSpec boxes[] = {
      {{0.13f, 0.09f, 0.008f}, {0.0f, 0.0f, -0.004f}, 0.0f},  // plate
      {{0.045f, 0.035f, 0.055f}, {-0.038f, 0.02f, 0.0275f}, 6.0f},
      {{0.04f, 0.03f, 0.025f}, {0.039f, -0.024f, 0.0125f}, -8.0f},
      {{0.045f, 0.022f, 0.015f}, {0.039f, -0.024f, 0.0325f}, 30.0f},  // lying on the previous
  };
  struct CylinderSpec {
    float radius, height;
    int segments;
    Eigen::Vector3f centre;
    bool lying;  // axis along y instead of z
  };
  const CylinderSpec cylinders[] = {
      {0.016f, 0.07f, 382, {0.045f, 0.025f, 0.035f}, false},
      {0.012f, 0.04f, 382, {-0.05f, -0.028f, 0.02f}, false},
      {0.018f, 0.025f, 382, {-0.014f, -0.026f, 0.0125f}, false},
      {0.01f, 0.05f, 358, {0.01f, 0.018f, 0.01f}, true},
  };
  std::vector<MeshPart> parts;
  unsigned part_seed = seed * 16u;
  for (const BoxSpec& b : boxes) {
    MeshPart part{makeBox(b.extents, makeBoxTexture(b.extents, ++part_seed, 128)),
                  Eigen::Isometry3f::Identity()};
    part.into_T_part.translate(b.centre);
    part.into_T_part.rotate(
        Eigen::AngleAxisf(static_cast<float>(b.yaw_deg * kPi / 180.0), Eigen::Vector3f::UnitZ()));
    parts.push_back(std::move(part));
  }
  for (const CylinderSpec& c : cylinders) {
    MeshPart part{
        makeCylinder(c.radius, c.height, c.segments, makeCylinderLabelTexture(++part_seed, 512)),
        Eigen::Isometry3f::Identity()};
    part.into_T_part.translate(c.centre);
    if (c.lying)
      part.into_T_part.rotate(
          Eigen::AngleAxisf(static_cast<float>(kPi / 2), Eigen::Vector3f::UnitX()));
    parts.push_back(std::move(part));
  }
  // Object origin at the centre of the bounding box, as for the other procedural models.
  Mesh scene = mergeMeshes(parts, "table_scene");
  const Eigen::Vector3f centre = scene.boundingCenter();
  for (Eigen::Vector3f& v : scene.vertices) v -= centre;
  return scene;
}

// ---------------------------------------------------------------------------------------------
// Sequence renderer

namespace {

/// Binds the context for a scope unless the caller already has it current (so we never release
/// a context out from under the caller).
class BindIfNeeded {
 public:
  explicit BindIfNeeded(gl::Context& c) : c_(c), bound_(!c.isCurrent()) {
    if (bound_) c_.makeCurrent();
  }
  ~BindIfNeeded() {
    if (bound_) c_.release();
  }
  BindIfNeeded(const BindIfNeeded&) = delete;
  BindIfNeeded& operator=(const BindIfNeeded&) = delete;

 private:
  gl::Context& c_;
  bool bound_;
};

/// The occluder as a sprite in its own frame: column axis = direction of advance (the leading
/// tip at column tip_col), row axis = lateral; placed per frame by a rigid 2D transform.
struct OccluderSprite {
  cv::Mat alpha;   // CV_32F [0,1]
  cv::Mat colour;  // CV_32FC3, BGR 0..255
  double tip_col = 0, centre_row = 0;
};

OccluderSprite makeHand(cv::RNG& rng, double px_per_m, int length_px) {
  const double k = 2 * px_per_m;  // drawn at 2x, area-downsampled for antialiased edges
  const double lateral_m = 0.16;
  OccluderSprite s;
  const int W = 2 * length_px, H = cvRound(lateral_m * k);
  cv::Mat m2 = cv::Mat::zeros(H, W, CV_8U);
  const double tip = W - 0.01 * k, mid = H / 2.0;
  const double flip = rng.uniform(0, 2) ? 1.0 : -1.0;  // left or right hand
  auto P = [&](double s_m, double l_m) { return cv::Point2d(tip + s_m * k, mid + flip * l_m * k); };
  const double sb = -0.080;  // finger base line, metres behind the middle fingertip
  const double lat[4] = {-0.0285, -0.0095, 0.0095, 0.0285}, len[4] = {0.072, 0.080, 0.076, 0.060};
  for (int i = 0; i < 4; ++i) {
    const double w = i == 3 ? 0.015 : 0.0175;
    cv::line(m2, P(sb + 0.01, lat[i]), P(sb + len[i] - w / 2, lat[i]), 255, cvRound(w * k),
             cv::LINE_AA);
  }
  cv::ellipse(m2, P(sb - 0.03, 0), cv::Size(cvRound(0.05 * k), cvRound(0.045 * k)), 0, 0, 360, 255,
              cv::FILLED, cv::LINE_AA);
  std::vector<cv::Point> palm = {P(sb + 0.012, -0.037), P(sb + 0.012, 0.037), P(sb - 0.06, 0.042),
                                 P(sb - 0.06, -0.042)};
  cv::fillConvexPoly(m2, palm, 255, cv::LINE_AA);
  std::vector<cv::Point> arm = {P(sb - 0.055, -0.034), P(sb - 0.055, 0.034),
                                cv::Point2d(0, mid + 0.042 * k), cv::Point2d(0, mid - 0.042 * k)};
  cv::fillConvexPoly(m2, arm, 255, cv::LINE_AA);
  cv::line(m2, P(sb - 0.055, -0.040), P(sb - 0.012, -0.064), 255, cvRound(0.021 * k), cv::LINE_AA);

  cv::Mat m;
  cv::resize(m2, m, cv::Size(W / 2, H / 2), 0, 0, cv::INTER_AREA);
  m.convertTo(s.alpha, CV_32F, 1.0 / 255);
  s.tip_col = tip / 2;
  s.centre_row = mid / 2;
  // Skin: a base tone, brighter along the middle of fingers and palm (roughly cylindrical
  // shading from the distance to the outline), plus blotchy low-frequency variation.
  const cv::Scalar tones[] = {{110, 145, 200}, {90, 120, 170}, {70, 95, 140}, {125, 160, 215}};
  const cv::Scalar tone = tones[rng.uniform(0, 4)];
  cv::Mat bin = m > 127, dist;
  cv::distanceTransform(bin, dist, cv::DIST_L2, 3);
  const double half_finger = 0.009 * px_per_m;
  cv::Mat blotch(std::max(2, m.rows / 12), std::max(2, m.cols / 12), CV_32F);
  rng.fill(blotch, cv::RNG::NORMAL, 0, 0.05);
  cv::resize(blotch, blotch, m.size(), 0, 0, cv::INTER_CUBIC);
  s.colour.create(m.size(), CV_32FC3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const double shade =
          (0.6 + 0.4 * std::sqrt(std::min(1.0, dist.at<float>(y, x) / half_finger))) *
          (1 + blotch.at<float>(y, x));
      s.colour.at<cv::Vec3f>(y, x) =
          cv::Vec3f(float(tone[0] * shade), float(tone[1] * shade), float(tone[2] * shade));
    }
  return s;
}

OccluderSprite makeCard(cv::RNG& rng, double px_per_m, int length_px) {
  const double k = px_per_m;
  const int W = length_px, H = cvRound(0.11 * k);
  OccluderSprite s;
  const double half = 0.04 * k, mid = H / 2.0, tip = W - 4;
  const double tilt = rng.uniform(-0.35, 0.35);  // leading edge not perpendicular to the motion
  // Leading corners (1x pixels); the card's body runs back to column 0.
  const cv::Point2d front_a(tip - std::max(0.0, tilt) * 2 * half, mid - half);
  const cv::Point2d front_b(tip + std::min(0.0, tilt) * 2 * half, mid + half);
  cv::Mat m2 = cv::Mat::zeros(2 * H, 2 * W, CV_8U);
  const std::vector<cv::Point> poly2 = {2 * front_a, 2 * front_b, cv::Point2d(0, 2 * (mid + half)),
                                        cv::Point2d(0, 2 * (mid - half))};
  cv::fillConvexPoly(m2, poly2, 255, cv::LINE_AA);
  cv::Mat m;
  cv::resize(m2, m, cv::Size(W, H), 0, 0, cv::INTER_AREA);
  m.convertTo(s.alpha, CV_32F, 1.0 / 255);
  s.tip_col = tip;
  s.centre_row = mid;
  // Printed card: paper colour, coloured stripes and text across, a darker cut edge.
  cv::Mat c(H, W, CV_8UC3, hsv(rng.uniform(0.0, 360.0), 0.08, 0.9));
  const cv::Scalar ink = hsv(rng.uniform(0.0, 360.0), 0.7, 0.5);
  for (int x = W - 1 - cvRound(0.02 * k); x > 0; x -= cvRound(0.03 * k))
    cv::rectangle(c, {x - cvRound(0.006 * k), 0}, {x, H - 1}, ink, cv::FILLED);
  for (int x = W - cvRound(0.09 * k); x > 0; x -= cvRound(0.12 * k))
    drawRotatedText(c, randomWord(rng), {double(x), mid}, 90, cv::FONT_HERSHEY_DUPLEX,
                    0.02 * k / 22, 1, cv::Scalar(30, 30, 30));
  cv::line(c, front_a, front_b, cv::Scalar(70, 70, 70), 2, cv::LINE_AA);
  c.convertTo(s.colour, CV_32FC3);
  return s;
}

/// Affine map sprite -> image: the tip goes to `tip`, sprite columns run along e.
cv::Mat spriteToImage(const OccluderSprite& s, cv::Point2d tip, cv::Point2d e) {
  const cv::Point2d l(-e.y, e.x);
  cv::Mat M = (cv::Mat_<double>(2, 3) << e.x, l.x, tip.x - s.tip_col * e.x - s.centre_row * l.x,
               e.y, l.y, tip.y - s.tip_col * e.y - s.centre_row * l.y);
  return M;
}

}  // namespace

struct SequenceRenderer::Impl {
  gl::Context& context;
  SequenceSpec spec;
  Camera camera, camera_ss;
  std::unique_ptr<gl::MeshRenderer> renderer;
  cv::Mat scene;     // CV_8UC3, image plus pan margins
  cv::Mat vignette;  // CV_32FC3 multiplicative falloff
  // Background pan: offset(t) = A sin(w t + phi) per axis.
  double pan_ax = 0, pan_ay = 0, pan_wx = 0, pan_wy = 0, pan_px = 0, pan_py = 0;
  // Light variant schedule.
  double gain_period = 1, gain_phase = 0, abrupt_step = 0, light_az0 = 0;
  int abrupt_frame = 0;
  // Occlusion variant schedule.
  OccluderSprite sprite;
  cv::Point2d occ_dir{1, 0};
  double occ_lateral_bias = 0, occ_peak = 0.38;
  int occ_approach = 0, occ_start = 0, occ_end = 0, occ_leave = 0;
  FrameInfo info;

  Impl(gl::Context& c, const SequenceSpec& s)
      : context(c), spec(s), camera(s.camera()), camera_ss(camera.scaled(s.supersample)) {}

  double gainAt(int t) const;
  Eigen::Vector3f lightAt(int t) const;
  double occlusionTarget(int t) const;
  void addOccluder(int t, cv::Mat& frame);
};

double SequenceRenderer::Impl::gainAt(int t) const {
  if (spec.variant != Variant::Light) return 1.0;
  // A full slow cycle 0.6..1.3 (the period is shorter than the sequence), plus a step of
  // +-0.3 at abrupt_frame (a lamp switched on or off), kept inside 0.5..1.4.
  const double slow = 0.95 + 0.35 * std::sin(2 * kPi * t / gain_period + gain_phase);
  return std::clamp(slow + (t >= abrupt_frame ? abrupt_step : 0.0), 0.5, 1.4);
}

Eigen::Vector3f SequenceRenderer::Impl::lightAt(int t) const {
  if (spec.variant != Variant::Light) return Eigen::Vector3f(0.3f, -0.5f, -1.0f).normalized();
  // The light circles around the viewing direction at 55 degrees from it: shading of every face
  // changes over the sequence, as when a person walks past a lamp.
  const double az = light_az0 + 1.5 * kPi * t / std::max(1, spec.frames);
  const double el = 55 * kPi / 180;
  return Eigen::Vector3f(float(std::sin(el) * std::cos(az)), float(std::sin(el) * std::sin(az)),
                         float(-std::cos(el)));
}

double SequenceRenderer::Impl::occlusionTarget(int t) const {
  if (spec.variant != Variant::Occlusion || t < occ_start || t > occ_end) return 0;
  const double u = double(t - occ_start) / std::max(1, occ_end - occ_start);
  const double ramp = std::min({1.0, u / 0.3, (1 - u) / 0.3});
  return std::min(0.4, ramp * (0.34 + 0.04 * std::sin(2 * kPi * 3 * u)));
}

void SequenceRenderer::Impl::addOccluder(int t, cv::Mat& frame) {
  const cv::Size size = frame.size();
  info.occluder_alpha = cv::Mat::zeros(size, CV_32F);
  info.occluded_fraction = 0;
  if (spec.variant != Variant::Occlusion || t < occ_approach || t > occ_leave) return;
  const cv::Point2d e = occ_dir, l(-e.y, e.x);
  // Object pixel statistics along the advance direction e and the lateral direction l.
  double sum = 0, sum_l = 0, s_min = 1e18, s_max = -1e18, l_min = 1e18, l_max = -1e18;
  const cv::Mat& oa = info.object_alpha;
  for (int y = 0; y < oa.rows; ++y)
    for (int x = 0; x < oa.cols; ++x) {
      const float a = oa.at<float>(y, x);
      if (a <= 0) continue;
      const double s = x * e.x + y * e.y, lv = x * l.x + y * l.y;
      sum += a;
      sum_l += a * lv;
      if (a > 0.5) {
        s_min = std::min(s_min, s), s_max = std::max(s_max, s);
        l_min = std::min(l_min, lv), l_max = std::max(l_max, lv);
      }
    }
  if (sum < 20 || s_max < s_min) return;  // object (almost) out of view: nothing to occlude
  const double l_c =
      sum_l / sum + (occ_lateral_bias + 0.1 * std::sin(0.15 * t)) * 0.5 * (l_max - l_min);
  // The image edge the occluder enters from: the smallest s over the image corners.
  double s_edge = 1e18;
  for (cv::Point2d c : {cv::Point2d(0, 0), cv::Point2d(size.width, 0), cv::Point2d(0, size.height),
                        cv::Point2d(size.width, size.height)})
    s_edge = std::min(s_edge, c.x * e.x + c.y * e.y);
  auto tipAt = [&](double s) { return s * e + l_c * l; };
  const cv::Rect box = cv::boundingRect(oa > 0);

  auto coverage = [&](double s_tip) {
    cv::Mat M = spriteToImage(sprite, tipAt(s_tip), e);
    M.at<double>(0, 2) -= box.x;
    M.at<double>(1, 2) -= box.y;
    cv::Mat a;
    cv::warpAffine(sprite.alpha, a, M, box.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    return oa(box).dot(a) / sum;
  };

  double s_tip;
  if (t < occ_start) {  // entering the image towards the object
    const double u = double(t - occ_approach + 1) / std::max(1, occ_start - occ_approach + 1);
    s_tip = s_edge + u * (s_min - s_edge);
  } else if (t > occ_end) {  // withdrawing
    const double u = double(t - occ_end) / std::max(1, occ_leave - occ_end + 1);
    s_tip = s_min + u * (s_edge - s_min);
  } else {
    // Bisection on the tip position: coverage grows monotonically as the tip advances.
    const double target = occlusionTarget(t);
    double lo = s_min - 1, hi = s_max + 1;
    if (coverage(hi) <= target) {
      lo = hi;
    } else {
      for (int it = 0; it < 22 && hi - lo > 0.05; ++it) {
        const double mid = 0.5 * (lo + hi);
        (coverage(mid) < target ? lo : hi) = mid;
      }
    }
    s_tip = lo;
  }

  const cv::Mat M = spriteToImage(sprite, tipAt(s_tip), e);
  cv::Mat alpha, colour;
  cv::warpAffine(sprite.alpha, alpha, M, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cv::warpAffine(sprite.colour, colour, M, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  // Soft contact shadow, offset down-right (light from the upper left/front).
  cv::Mat shadow;
  const double sh = 0.012 * std::min(size.width, size.height);
  cv::Mat Ms = M.clone();
  Ms.at<double>(0, 2) += sh;
  Ms.at<double>(1, 2) += 1.4 * sh;
  cv::warpAffine(sprite.alpha, shadow, Ms, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cv::GaussianBlur(shadow, shadow, cv::Size(), sh);
  cv::Mat keep = 1.0 - 0.35 * shadow, keep3, alpha3, inv3;
  cv::merge(std::vector<cv::Mat>{keep, keep, keep}, keep3);
  cv::merge(std::vector<cv::Mat>{alpha, alpha, alpha}, alpha3);
  frame = frame.mul(keep3);
  cv::merge(std::vector<cv::Mat>{1.0 - alpha, 1.0 - alpha, 1.0 - alpha}, inv3);
  frame = colour.mul(alpha3) + frame.mul(inv3);
  info.occluder_alpha = alpha;
  info.occluded_fraction = oa.dot(alpha) / sum;
}

SequenceRenderer::SequenceRenderer(gl::Context& context, const Mesh& mesh, const SequenceSpec& spec)
    : impl_(std::make_unique<Impl>(context, spec)) {
  spec.validate();
  Impl& d = *impl_;
  cv::RNG rng(mixSeed(spec.seed, 5));
  const int W = spec.width, H = spec.height, F = std::max(1, spec.frames);

  // Pan: a slow sway whose peak speed is background_pan_px_per_frame (half of it vertically).
  d.pan_wx = 2 * kPi / (std::max(60, F) * rng.uniform(0.8, 1.3));
  d.pan_wy = 2 * kPi / (std::max(60, F) * rng.uniform(0.6, 1.1));
  d.pan_ax = spec.background_pan_px_per_frame / d.pan_wx;
  d.pan_ay = 0.5 * spec.background_pan_px_per_frame / d.pan_wy;
  d.pan_px = rng.uniform(0.0, 2 * kPi);
  d.pan_py = rng.uniform(0.0, 2 * kPi);
  const int mx = int(std::ceil(d.pan_ax)) + 4, my = int(std::ceil(d.pan_ay)) + 4;
  if (!spec.background_image.empty()) {
    cv::Mat photo = cv::imread(spec.background_image, cv::IMREAD_COLOR);
    if (photo.empty()) throw Error(spec.background_image + ": cannot read background image");
    // Scale to cover the panned scene, then centre-crop.
    const double s = std::max(double(W + 2 * mx) / photo.cols, double(H + 2 * my) / photo.rows);
    cv::resize(photo, photo, cv::Size(), s, s, s < 1 ? cv::INTER_AREA : cv::INTER_CUBIC);
    d.scene = photo(cv::Rect((photo.cols - W - 2 * mx) / 2, (photo.rows - H - 2 * my) / 2,
                             W + 2 * mx, H + 2 * my))
                  .clone();
  } else {
    d.scene = makeClutter(W + 2 * mx, H + 2 * my, spec.seed, spec.photo_dir);
  }

  // Mild vignetting (cos^4-like falloff to ~80% in the corners).
  cv::Mat v(H, W, CV_32F);
  const double cx = (W - 1) / 2.0, cy = (H - 1) / 2.0, r2max = cx * cx + cy * cy;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      v.at<float>(y, x) = float(1 - 0.2 * ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2max);
  cv::merge(std::vector<cv::Mat>{v, v, v}, d.vignette);

  // Light: slow gain cycle plus one abrupt switch mid-sequence, darker when it is bright then
  // and brighter when it is dark, so the gain stays within 0.5..1.4.
  d.gain_period = F * rng.uniform(0.55, 0.85);
  d.gain_phase = rng.uniform(0.0, 2 * kPi);
  d.abrupt_frame = cvRound(F * rng.uniform(0.45, 0.7));
  d.abrupt_step =
      std::sin(2 * kPi * d.abrupt_frame / d.gain_period + d.gain_phase) > 0 ? -0.3 : 0.3;
  d.light_az0 = rng.uniform(0.0, 2 * kPi);

  // Occluder: a hand or a card at ~0.7x the object distance, entering from a random side.
  const double occ_angle = rng.uniform(0, 4) * kPi / 2 + rng.uniform(-0.45, 0.45);
  d.occ_dir = cv::Point2d(std::cos(occ_angle), std::sin(occ_angle));
  d.occ_lateral_bias = rng.uniform(-0.35, 0.35);
  const double px_per_m = spec.fx / (0.7 * spec.distance_m);
  const int length_px = cvRound(std::hypot(W, H)) + 64;
  d.sprite =
      rng.uniform(0, 2) ? makeHand(rng, px_per_m, length_px) : makeCard(rng, px_per_m, length_px);
  d.occ_approach = cvRound(0.25 * F);
  d.occ_start = cvRound(0.33 * F);
  d.occ_end = cvRound(0.73 * F);
  d.occ_leave = cvRound(0.81 * F);

  BindIfNeeded bind(context);
  d.renderer = std::make_unique<gl::MeshRenderer>(context, mesh);
}

SequenceRenderer::~SequenceRenderer() {
  if (impl_ && impl_->renderer) {
    BindIfNeeded bind(impl_->context);  // GL objects must be deleted with the context current
    impl_->renderer.reset();
  }
}

const FrameInfo& SequenceRenderer::lastFrameInfo() const { return impl_->info; }
const cv::Mat& SequenceRenderer::backgroundScene() const { return impl_->scene; }

cv::Mat SequenceRenderer::renderFrame(int index, const Isometry3d& camera_T_object) {
  Impl& d = *impl_;
  const int W = d.spec.width, H = d.spec.height, ss = d.spec.supersample;
  FrameInfo& info = d.info;

  // Background: a sub-pixel crop of the static scene (the camera pans over it).
  info.background_offset = {d.pan_ax * std::sin(d.pan_wx * index + d.pan_px),
                            d.pan_ay * std::sin(d.pan_wy * index + d.pan_py)};
  const cv::Point2f centre(float((d.scene.cols - 1) / 2.0 + info.background_offset.x),
                           float((d.scene.rows - 1) / 2.0 + info.background_offset.y));
  cv::Mat bg8, frame;
  cv::getRectSubPix(d.scene, cv::Size(W, H), centre, bg8);
  bg8.convertTo(frame, CV_32FC3);

  // Object: rendered at ss x over its projected bounds, area-downsampled to coverage + colour.
  info.object_alpha = cv::Mat::zeros(H, W, CV_32F);
  info.light_direction = d.lightAt(index);
  const cv::Rect roi =
      gl::MeshRenderer::projectedBounds(d.renderer->mesh(), d.camera, camera_T_object, 2);
  if (roi.area() > 0) {
    gl::ShadingOptions shading;
    shading.light_textured = true;
    shading.light_direction = info.light_direction;
    shading.ambient = 0.45f;
    const cv::Rect roi_ss(roi.x * ss, roi.y * ss, roi.width * ss, roi.height * ss);
    gl::RenderedView view;
    {
      BindIfNeeded bind(d.context);
      view = d.renderer->render(d.camera_ss, camera_T_object, shading, roi_ss);
    }
    cv::Mat colour, mask;
    view.colour.convertTo(colour, CV_32FC3);
    cv::Mat(view.face_id >= 0).convertTo(mask, CV_32F, 1.0 / 255);
    if (ss > 1) {
      cv::resize(colour, colour, roi.size(), 0, 0, cv::INTER_AREA);
      cv::resize(mask, mask, roi.size(), 0, 0, cv::INTER_AREA);
    }
    // The render's background is black, so its colour is already premultiplied by coverage.
    cv::Mat inv, inv3;
    inv = 1.0 - mask;
    cv::merge(std::vector<cv::Mat>{inv, inv, inv}, inv3);
    cv::Mat f = frame(roi);
    cv::Mat blended = colour + f.mul(inv3);
    blended.copyTo(f);
    mask.copyTo(info.object_alpha(roi));
  }

  d.addOccluder(index, frame);

  // Camera: optics blur, vignetting and illumination gain, then sensor noise.
  const bool noisy = d.spec.variant == Variant::Noise;
  cv::GaussianBlur(frame, frame, cv::Size(), noisy ? 1.1 : 0.55);
  info.gain = d.gainAt(index);
  frame = frame.mul(d.vignette) * info.gain;
  cv::RNG rng(mixSeed(d.spec.seed, 1000 + uint64_t(index)));
  cv::Mat noise(frame.size(), CV_32FC3);
  rng.fill(noise, cv::RNG::NORMAL, 0, noisy ? 8.0 : 1.5);
  frame += noise;
  cv::Mat out;
  frame.convertTo(out, CV_8UC3);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Files

void writeSequence(const std::string& dir, gl::Context& context, const Mesh& mesh,
                   const SequenceSpec& spec, const Sequence& sequence) {
  spec.validate();
  if (sequence.camera.width() != spec.width || sequence.camera.height() != spec.height)
    throw Error("writeSequence: sequence camera size differs from the spec");
  const fs::path root(dir);
  std::error_code ec;
  fs::create_directories(root / "frames", ec);
  if (ec) throw Error(dir + ": cannot create directory (" + ec.message() + ")");

  sequence.camera.save((root / "camera.yaml").string());
  saveMeshObj(mesh, (root / "model.obj").string());
  {
    cv::FileStorage fsw((root / "spec.yaml").string(), cv::FileStorage::WRITE);
    if (!fsw.isOpened()) throw Error(dir + "/spec.yaml: cannot write");
    fsw << "width" << spec.width << "height" << spec.height << "fx" << spec.fx << "fy" << spec.fy
        << "frames" << int(sequence.camera_T_object.size()) << "distance_m" << spec.distance_m
        << "max_rot_deg_per_frame" << spec.max_rot_deg_per_frame << "max_trans_m_per_frame"
        << spec.max_trans_m_per_frame << "burst_factor" << spec.burst_factor << "variant"
        << toString(spec.variant) << "seed" << int(spec.seed) << "background_image"
        << spec.background_image << "photo_dir" << spec.photo_dir << "background_pan_px_per_frame"
        << spec.background_pan_px_per_frame << "supersample" << spec.supersample;
  }

  std::ofstream gt(root / "groundtruth.csv"), side(root / "frames.csv");
  if (!gt || !side) throw Error(dir + ": cannot write groundtruth.csv / frames.csv");
  gt << "frame,tx,ty,tz,qx,qy,qz,qw\n";
  side << "frame,gain,occluded_fraction,background_dx,background_dy\n";
  SequenceRenderer renderer(context, mesh, spec);
  char name[32];
  for (size_t i = 0; i < sequence.camera_T_object.size(); ++i) {
    const Isometry3d& pose = sequence.camera_T_object[i];
    const cv::Mat frame = renderer.renderFrame(int(i), pose);
    std::snprintf(name, sizeof name, "%04zu.png", i);
    const std::string path = (root / "frames" / name).string();
    if (!cv::imwrite(path, frame, {cv::IMWRITE_PNG_COMPRESSION, 3}))
      throw Error(path + ": cannot write frame");
    const FrameInfo& fi = renderer.lastFrameInfo();
    gt << i << ',' << formatPose(pose) << '\n';
    side << i << ','
         << cv::format("%.4f,%.4f,%.3f,%.3f", fi.gain, fi.occluded_fraction, fi.background_offset.x,
                       fi.background_offset.y)
         << '\n';
  }
  if (!gt || !side) throw Error(dir + ": write error in groundtruth.csv / frames.csv");
}

Sequence generateSequence(const std::string& dir, gl::Context& context, const Mesh& mesh,
                          const SequenceSpec& spec) {
  Sequence seq = makeTrajectory(spec, mesh);
  writeSequence(dir, context, mesh, spec, seq);
  return seq;
}

}  // namespace blort::synth
