#include "blort/detector/primitives.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/core/math_constants.h"
#include "blort/imgproc/edges.h"

namespace blort::detector {
namespace {

// 4-neighbours first: following them keeps chains thin around diagonal staircase steps.
const int kDx[8] = {1, 0, -1, 0, 1, -1, -1, 1};
const int kDy[8] = {0, 1, 0, -1, 1, 1, -1, -1};

int neighbourCount(const cv::Mat& e, int x, int y) {
  int n = 0;
  for (int k = 0; k < 8; ++k) {
    const int u = x + kDx[k], v = y + kDy[k];
    if (u >= 0 && v >= 0 && u < e.cols && v < e.rows && e.at<uint8_t>(v, u)) ++n;
  }
  return n;
}

/// Follows unvisited edgels from p until none is left or a branch point was entered.
void follow(const cv::Mat& e, cv::Mat& visited, cv::Point p, std::vector<cv::Point>& out) {
  for (;;) {
    bool moved = false;
    for (int k = 0; k < 8 && !moved; ++k) {
      const int u = p.x + kDx[k], v = p.y + kDy[k];
      if (u < 0 || v < 0 || u >= e.cols || v >= e.rows) continue;
      if (!e.at<uint8_t>(v, u) || visited.at<uint8_t>(v, u)) continue;
      visited.at<uint8_t>(v, u) = 1;
      p = {u, v};
      out.push_back(p);
      moved = true;
    }
    if (!moved || neighbourCount(e, p.x, p.y) > 2) return;  // end or branch: stop here
  }
}

/// Recursive split of points [i, j] into straight pieces (explicit stack, no deep recursion).
std::vector<std::pair<int, int>> splitStraight(const std::vector<cv::Point>& pts, double tol) {
  std::vector<std::pair<int, int>> pieces, stack{{0, int(pts.size()) - 1}};
  while (!stack.empty()) {
    auto [i, j] = stack.back();
    stack.pop_back();
    const Eigen::Vector2d a(pts[i].x, pts[i].y), b(pts[j].x, pts[j].y);
    const Eigen::Vector2d d = b - a;
    const double len = d.norm();
    double worst = -1;
    int split = -1;
    for (int k = i + 1; k < j; ++k) {
      const Eigen::Vector2d p(pts[k].x, pts[k].y);
      const double dist =
          len > 1e-9 ? std::fabs(d.x() * (p - a).y() - d.y() * (p - a).x()) / len : (p - a).norm();
      if (dist > worst) worst = dist, split = k;
    }
    if (worst > tol && split > i && split < j) {
      stack.push_back({split, j});  // the left half is processed first (pieces stay in order)
      stack.push_back({i, split});
    } else {
      pieces.push_back({i, j});
    }
  }
  return pieces;
}

Eigen::Vector2d toVec(const cv::Point& p) { return {double(p.x), double(p.y)}; }

/// Total-least-squares line through the points, end points projected onto it.
LineSegment fitSegment(const std::vector<cv::Point>& pts, int i, int j) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int k = i; k <= j; ++k) mean += toVec(pts[k]);
  mean /= double(j - i + 1);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int k = i; k <= j; ++k) {
    const Eigen::Vector2d q = toVec(pts[k]) - mean;
    cov += q * q.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  Eigen::Vector2d dir = es.eigenvectors().col(1);
  if (dir.dot(toVec(pts[j]) - toVec(pts[i])) < 0) dir = -dir;
  LineSegment s;
  s.a = mean + dir * dir.dot(toVec(pts[i]) - mean);
  s.b = mean + dir * dir.dot(toVec(pts[j]) - mean);
  return s;
}

/// Largest radial distance (pixels) of the points from the ellipse (approximation that is good
/// for moderate eccentricity and cheap).
double ellipseResidual(const cv::RotatedRect& e, const std::vector<cv::Point2f>& pts) {
  const double a = e.size.width / 2.0, b = e.size.height / 2.0;
  if (!(a > 0.5) || !(b > 0.5)) return 1e9;
  const double c = std::cos(e.angle * kPi / 180), s = std::sin(e.angle * kPi / 180);
  double worst = 0;
  for (const auto& p : pts) {
    const double dx = p.x - e.center.x, dy = p.y - e.center.y;
    const double u = c * dx + s * dy, v = -s * dx + c * dy;
    const double r = std::hypot(u / a, v / b), q = std::hypot(u, v);
    if (r < 1e-9) return 1e9;
    worst = std::max(worst, std::fabs(r - 1) * q / r);
  }
  return worst;
}

/// Largest distance (pixels) of the points from their least-squares circle (Kasa's algebraic
/// fit): a short piece of an ellipse is close to a circle, and unlike a five-parameter conic
/// fit the three-parameter circle stays well conditioned on a few short pieces.
double circleResidual(const std::vector<cv::Point2f>& pts) {
  if (pts.size() < 3) return 1e9;
  // x^2 + y^2 + D x + E y + F = 0, in coordinates relative to the first point (conditioning).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  const double x0 = pts[0].x, y0 = pts[0].y;
  for (const auto& p : pts) {
    const double x = p.x - x0, y = p.y - y0;
    const Eigen::Vector3d row(x, y, 1.0);
    A += row * row.transpose();
    b -= row * (x * x + y * y);
  }
  const Eigen::Vector3d def = A.ldlt().solve(b);
  const double cx = -0.5 * def.x(), cy = -0.5 * def.y();
  const double r2 = cx * cx + cy * cy - def.z();
  if (!(r2 > 0) || !std::isfinite(r2)) return 1e9;
  const double r = std::sqrt(r2);
  double worst = 0;
  for (const auto& p : pts)
    worst = std::max(worst, std::fabs(std::hypot(p.x - x0 - cx, p.y - y0 - cy) - r));
  return worst;
}

double signedTurn(const Eigen::Vector2d& d0, const Eigen::Vector2d& d1) {
  return std::atan2(d0.x() * d1.y() - d0.y() * d1.x(), d0.dot(d1));
}

/// Splits one chain into lines and arcs.
void segmentChain(const std::vector<cv::Point>& pts, const PrimitiveOptions& o, Primitives& out) {
  const auto pieces = splitStraight(pts, o.line_tolerance);
  const int n = int(pieces.size());
  std::vector<Eigen::Vector2d> dir(n);
  std::vector<double> len(n);
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector2d d = toVec(pts[pieces[k].second]) - toVec(pts[pieces[k].first]);
    len[k] = d.norm();
    dir[k] = len[k] > 1e-9 ? Eigen::Vector2d(d / len[k]) : Eigen::Vector2d(1, 0);
  }
  std::vector<bool> in_arc(n, false);
  int k = 0;
  while (k < n) {
    // Grow an arc from piece k while the turning is steady, one-sided and curvature-like: a real
    // arc split at tolerance t into pieces of length L turns by about 8t/L per piece, a polygon
    // corner between long straight pieces turns much more.
    int end = k, sign = 0;
    double turning = 0;
    std::vector<cv::Point2f> group;
    for (int q = pieces[k].first; q <= pieces[k].second; ++q) group.emplace_back(pts[q]);
    while (end + 1 < n) {
      const double t = signedTurn(dir[end], dir[end + 1]);
      const double lmean = 0.5 * (len[end] + len[end + 1]);
      const double limit = std::min(65.0 * kPi / 180, 2.5 * 8 * o.line_tolerance / lmean);
      const double ratio =
          std::max(len[end], len[end + 1]) / std::max(1.0, std::min(len[end], len[end + 1]));
      if (std::fabs(t) < 2 * kPi / 180 || std::fabs(t) > limit || ratio > 3.5) break;
      const int s = t > 0 ? 1 : -1;
      if (sign && s != sign) break;
      std::vector<cv::Point2f> trial = group;
      for (int q = pieces[end + 1].first + 1; q <= pieces[end + 1].second; ++q)
        trial.emplace_back(pts[q]);
      // fitEllipseDirect (Fitzgibbon's direct fit): cv::fitEllipse returned wildly elongated
      // ellipses for short, nearly circular groups of two or three pieces (residuals of
      // 10-50 px on a clean 30 px rim), so top rims of cylinders never grew into arcs.
      // A group of short pieces may fit its circle but not its direct ellipse fit, which is
      // poorly conditioned there: accept either, both are arcs within tolerance. A plain
      // cylinder's rim is broken into such short chains wherever the shading stripes of its
      // side facets meet it. Playground at 400 ms: 344 / 38 -> 352 / 38 TP / FP, plain
      // cylinders 46 -> 59 of 60 (the circle only for groups of up to 3 pieces: 352 / 37, but
      // the rim of Detector.ARimCutByShadingStripesIsStillAnArc needs it on longer ones).
      if (trial.size() >= 6 && circleResidual(trial) > o.arc_tolerance &&
          ellipseResidual(cv::fitEllipseDirect(trial), trial) > o.arc_tolerance)
        break;
      group.swap(trial);
      sign = s;
      turning += std::fabs(t);
      ++end;
    }
    if (end - k + 1 >= 3 && turning >= o.min_arc_turning_deg * kPi / 180) {
      Arc arc;
      for (const auto& p : group) arc.points.emplace_back(p.x, p.y);
      arc.tangent0 = -dir[k];
      arc.tangent1 = dir[end];
      arc.turning_rad = turning;
      arc.turn_sign = sign;
      out.arcs.push_back(std::move(arc));
      for (int q = k; q <= end; ++q) in_arc[q] = true;
      k = end + 1;
    } else {
      ++k;
    }
  }
  int previous = -1;  // line made from piece q - 1, if any
  for (int q = 0; q < n; ++q) {
    const bool line = !in_arc[q] && len[q] >= o.min_line_length;
    if (line) {
      out.lines.push_back(fitSegment(pts, pieces[q].first, pieces[q].second));
      const int current = int(out.lines.size()) - 1;
      if (previous >= 0) out.chain_neighbours.push_back({previous, current});
      previous = current;
    } else {
      previous = -1;
    }
  }
}

/// Deletes edgels that only duplicate a diagonal connection (the inner corner of a staircase
/// step), so that the remaining chains are one pixel thin and branch points are real.
void removeStaircases(cv::Mat& e) {
  auto at = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < e.cols && y < e.rows && e.at<uint8_t>(y, x) != 0;
  };
  for (int y = 0; y < e.rows; ++y)
    for (int x = 0; x < e.cols; ++x) {
      if (!e.at<uint8_t>(y, x)) continue;
      const bool n = at(x, y - 1), s = at(x, y + 1), w = at(x - 1, y), ea = at(x + 1, y);
      if ((n && ea && !s && !w) || (ea && s && !n && !w) || (s && w && !n && !ea) ||
          (w && n && !s && !ea))
        e.at<uint8_t>(y, x) = 0;
    }
}

}  // namespace

std::vector<std::vector<cv::Point>> traceChains(const cv::Mat& edges, int min_length) {
  std::vector<std::vector<cv::Point>> chains;
  cv::Mat visited = cv::Mat::zeros(edges.size(), CV_8U);
  // Pass 0 starts at chain ends and branch points, pass 1 picks up closed loops.
  for (int pass = 0; pass < 2; ++pass)
    for (int y = 0; y < edges.rows; ++y)
      for (int x = 0; x < edges.cols; ++x) {
        if (!edges.at<uint8_t>(y, x) || visited.at<uint8_t>(y, x)) continue;
        if (pass == 0 && neighbourCount(edges, x, y) == 2) continue;
        visited.at<uint8_t>(y, x) = 1;
        std::vector<cv::Point> forward{{x, y}}, backward;
        follow(edges, visited, {x, y}, forward);
        if (neighbourCount(edges, x, y) <= 2) follow(edges, visited, {x, y}, backward);
        std::reverse(backward.begin(), backward.end());
        backward.insert(backward.end(), forward.begin(), forward.end());
        if (int(backward.size()) >= min_length) chains.push_back(std::move(backward));
      }
  return chains;
}

Primitives extractPrimitives(const cv::Mat& image, const PrimitiveOptions& o) {
  if (image.empty()) throw Error("detector: empty image");
  if (image.type() != CV_8UC1 && image.type() != CV_8UC3)
    throw Error("detector: image must be 8-bit grey or BGR");
  cv::Mat input = image;
  const bool grey_edges = image.channels() == 3 && !o.colour_edges;  // of a colour image
  const bool supplement = grey_edges && o.colour_supplement > 0;
  if (grey_edges && !supplement) cv::cvtColor(image, input, cv::COLOR_BGR2GRAY);
  Primitives out;
  AdaptiveCanny canny =
      supplement
          ? adaptiveCannyColourSupplemented(input, o.blur_sigma, o.high_quantile, o.low_ratio,
                                            o.min_high_threshold, o.colour_supplement)
          : adaptiveCanny(input, o.blur_sigma, o.high_quantile, o.low_ratio, o.min_high_threshold);
  out.edges = std::move(canny.edges);
  out.high_threshold = canny.high_threshold;
  out.low_threshold = canny.low_threshold;
  removeStaircases(out.edges);
  out.chains = traceChains(out.edges, o.min_chain_length);
  for (const auto& c : out.chains) segmentChain(c, o, out);
  return out;
}

}  // namespace blort::detector
