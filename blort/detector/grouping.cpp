#include "blort/detector/grouping.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <tuple>
#include <unordered_map>

#include "blort/core/math_constants.h"

namespace blort::detector {
namespace {

double deg(double d) { return d * kPi / 180; }
double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}
/// Acute angle between two undirected lines (radians, [0, pi/2]).
double lineAngle(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::acos(std::min(1.0, std::fabs(a.normalized().dot(b.normalized()))));
}
/// Whether direction d lies strictly inside the convex cone spanned by a and b (angle < pi).
bool pointsBetween(const Eigen::Vector2d& d, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const double den = cross(a, b);
  if (std::fabs(den) < 1e-12) return false;
  // d = s a + t b: inside when both coefficients are positive.
  return cross(d, b) / den > 0 && cross(a, d) / den > 0;
}
/// Angle between two directions (radians, [0, pi]).
double directedAngle(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0));
}
/// Intersection of the infinite lines p + s*u and q + t*v; false when (nearly) parallel.
bool intersect(const Eigen::Vector2d& p, const Eigen::Vector2d& u, const Eigen::Vector2d& q,
               const Eigen::Vector2d& v, Eigen::Vector2d& out) {
  const double den = cross(u, v);
  if (std::fabs(den) < 1e-9) return false;
  out = p + u * (cross(q - p, v) / den);
  return true;
}

/// Weighted total-least-squares line through a side's segments: point + unit direction.
void fitSide(const std::vector<LineSegment>& segs, Eigen::Vector2d& point, Eigen::Vector2d& dir) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  double wsum = 0;
  for (const auto& s : segs) {
    mean += s.length() * (s.a + s.b) / 2;
    wsum += s.length();
  }
  mean /= wsum;
  // Second moment of each segment as a uniform mass along it.
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& s : segs) {
    const Eigen::Vector2d m = (s.a + s.b) / 2 - mean, d = s.b - s.a;
    cov += s.length() * (m * m.transpose() + d * d.transpose() / 12.0);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  point = mean;
  dir = es.eigenvectors().col(1);
}

long long pairKey(long long a, long long b) {
  if (a > b) std::swap(a, b);
  return a * 4000000LL + b;
}

/// The distinct values of v, sorted.
std::vector<int> sortedUnique(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

}  // namespace

const char* toString(ShapeType type) {
  switch (type) {
    case ShapeType::Cuboid:
      return "cuboid";
    case ShapeType::Cylinder:
      return "cylinder";
    case ShapeType::Cone:
      return "cone";
  }
  return "?";
}

Grouper::Grouper(const Primitives& primitives, int width, int height,
                 const GroupingOptions& options, Acceptor accept)
    : prim_(primitives), width_(width), height_(height), opt_(options), accept_(std::move(accept)) {
  head_.assign(size_t(width_) * height_, -1);
  const int nl = int(prim_.lines.size());
  line_junctions_.resize(2 * nl);
  line_ellipse_junctions_.resize(2 * nl);
  arc_links_.resize(prim_.arcs.size());
  run_start_ = std::chrono::steady_clock::now();
  // Bodies first, so that search lines find them (T junctions, ellipse junctions).
  for (int l = 0; l < nl; ++l) drawBody(l);
  for (int l = 0; l < nl; ++l) {
    const LineSegment& s = prim_.lines[l];
    const Eigen::Vector2d d = s.direction(), n(-d.y(), d.x());
    for (int e = 0; e < 2; ++e) {
      addSearchLine(SlKind::Tangent, l, e, s.end(e), s.outward(e), s.length());
      addSearchLine(SlKind::NormalLeft, l, e, s.end(e), n, s.length());
      addSearchLine(SlKind::NormalRight, l, e, s.end(e), -n, s.length());
    }
  }
  // Consecutive pieces of one chain that bend are one bent edge from the start: side by side,
  // their search lines may never meet.
  if (opt_.join_split_pieces)
    for (const auto& [a, b] : prim_.chain_neighbours) joinBentPieces(a, 1, b, 0);
  for (int a = 0; a < int(prim_.arcs.size()); ++a) {
    const Arc& arc = prim_.arcs[a];
    double len = 0;
    for (size_t k = 1; k < arc.points.size(); ++k)
      len += (arc.points[k] - arc.points[k - 1]).norm();
    for (int e = 0; e < 2; ++e)
      addSearchLine(SlKind::ArcTangent, a, e, arc.end(e), arc.outward(e), len);
    if (arc.turning_rad > deg(150)) tryEllipse({a});
  }
  constructed_ = true;
}

void Grouper::addSearchLine(SlKind kind, int owner, int end, const Eigen::Vector2d& from,
                            const Eigen::Vector2d& dir, double weight) {
  SearchLine s;
  s.kind = kind;
  s.owner = owner;
  s.end = end;
  s.x = int(std::lround(from.x()));
  s.y = int(std::lround(from.y()));
  const double far = 2.0 * (width_ + height_);
  s.x1 = int(std::lround(from.x() + far * dir.x()));
  s.y1 = int(std::lround(from.y() + far * dir.y()));
  s.dx = std::abs(s.x1 - s.x);
  s.dy = -std::abs(s.y1 - s.y);
  s.sx = s.x < s.x1 ? 1 : -1;
  s.sy = s.y < s.y1 ? 1 : -1;
  s.err = s.dx + s.dy;
  s.weight = std::max(4.0, weight);
  s.done = s.x < 0 || s.y < 0 || s.x >= width_ || s.y >= height_;
  sls_.push_back(s);
  if (!sls_.back().done) heap_.push({0.0, int(sls_.size()) - 1});
}

void Grouper::drawBody(int line) {
  const LineSegment& s = prim_.lines[line];
  SearchLine b;
  b.kind = SlKind::Body;
  b.owner = line;
  b.end = -1;
  b.weight = s.length();
  b.done = true;
  sls_.push_back(b);
  const int id = int(sls_.size()) - 1;
  const int n = std::max(1, int(std::ceil(s.length() * 2)));
  int px = INT32_MIN, py = INT32_MIN;
  for (int k = 0; k <= n; ++k) {  // dense sampling: a 4-connected pixel path along the body
    const Eigen::Vector2d p = s.a + (s.b - s.a) * (double(k) / n);
    const int x = int(std::lround(p.x())), y = int(std::lround(p.y()));
    if (x == px && y == py) continue;
    if (px != INT32_MIN && x != px && y != py) visit(id, x, py);
    visit(id, x, y);
    px = x, py = y;
  }
}

void Grouper::grow(int id) {
  SearchLine& s = sls_[id];
  if (s.steps == 0) {
    ++s.steps;
    visit(id, s.x, s.y);
    return;
  }
  const int e2 = 2 * s.err;
  const bool mx = e2 >= s.dy, my = e2 <= s.dx;
  if (mx && my)
    visit(id, s.x + s.sx, s.y);  // keep the path 4-connected: lines cannot cross
                                 // without sharing a bin
  SearchLine& t = sls_[id];      // visit() may have grown sls_ (new ellipses add search lines)
  if (mx) t.err += t.dy, t.x += t.sx;
  if (my) t.err += t.dx, t.y += t.sy;
  ++t.steps;
  if (t.x < 0 || t.y < 0 || t.x >= width_ || t.y >= height_) {
    t.done = true;
    return;
  }
  visit(id, t.x, t.y);
}

void Grouper::visit(int sl, int x, int y) {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return;
  const size_t bin = size_t(y) * width_ + x;
  for (int e = head_[bin]; e >= 0; e = entries_[e].next) meet(entries_[e].line, sl, x, y);
  entries_.push_back({sl, head_[bin]});
  head_[bin] = int(entries_.size()) - 1;
}

void Grouper::meet(int s_old, int s_new, int x, int y) {
  const SearchLine A = sls_[s_old], B = sls_[s_new];  // copies: junction handlers may grow sls_
  auto isLine = [](SlKind k) { return k <= SlKind::Body; };
  auto elementClass = [&](SlKind k) { return isLine(k) ? 0 : k == SlKind::ArcTangent ? 1 : 2; };
  if (A.owner == B.owner && elementClass(A.kind) == elementClass(B.kind)) return;
  const Eigen::Vector2d p(x, y);
  if (isLine(A.kind) && isLine(B.kind)) {
    if (A.kind == SlKind::Body && B.kind == SlKind::Body) return;
    if (A.kind == SlKind::Body || B.kind == SlKind::Body) {
      const SearchLine& body = A.kind == SlKind::Body ? A : B;
      const SearchLine& tan = A.kind == SlKind::Body ? B : A;
      if (tan.kind != SlKind::Tangent) return;
      if (opt_.join_split_pieces) {
        const LineSegment& other = prim_.lines[body.owner];
        const Eigen::Vector2d end = prim_.lines[tan.owner].end(tan.end);
        const int near_end = (other.a - end).norm() <= (other.b - end).norm() ? 0 : 1;
        if (joinBentPieces(tan.owner, tan.end, body.owner, near_end)) return;
      }
      const long long key = pairKey(4LL * (2 * tan.owner + tan.end), 4LL * (2 * body.owner) + 1);
      if (!pair_seen_.insert(key).second) return;
      junctions_.push_back({JunctionType::T, tan.owner, tan.end, body.owner, -1, p,
                            (p - prim_.lines[tan.owner].end(tan.end)).norm()});
      return;
    }
    if (A.kind != SlKind::Tangent && B.kind != SlKind::Tangent) return;
    const LineSegment &la = prim_.lines[A.owner], &lb = prim_.lines[B.owner];
    const long long key = pairKey(4LL * (2 * A.owner + A.end), 4LL * (2 * B.owner + B.end));
    if (pair_seen_.count(key)) return;
    const Eigen::Vector2d pa = la.end(A.end), pb = lb.end(B.end);
    const Eigen::Vector2d oa = la.outward(A.end), ob = lb.outward(B.end);
    const double ang = lineAngle(oa, ob);
    const Eigen::Vector2d g = pb - pa;
    if (ang < deg(opt_.collinear_angle_deg)) {
      // Collinear: each end lies ahead of the other and the lateral offset is small.
      if (oa.dot(ob) >= 0 || g.dot(oa) <= 0 || (-g).dot(ob) <= 0) return;
      if (std::fabs(cross(oa, g)) > std::max(3.0, 0.2 * g.norm())) return;
      pair_seen_.insert(key);
      addLineJunction(JunctionType::Collinear, A.owner, A.end, B.owner, B.end, (pa + pb) / 2);
    } else if (ang >= deg(opt_.min_corner_angle_deg)) {
      Eigen::Vector2d c;
      if (!intersect(pa, oa, pb, ob, c)) return;
      // The corner must lie beyond (or at) both ends, otherwise these ends do not form an L.
      const double tol = 2.0;
      if ((c - pa).dot(oa) < -tol || (c - pb).dot(ob) < -tol) return;
      if ((c - pa).norm() > 1.5 * (width_ + height_)) return;
      pair_seen_.insert(key);
      addLineJunction(JunctionType::L, A.owner, A.end, B.owner, B.end, c);
    }
    return;
  }
  if (A.kind == SlKind::ArcTangent && B.kind == SlKind::ArcTangent) {
    if (A.owner == B.owner) return;
    const long long key = pairKey(4LL * (2 * A.owner + A.end) + 2, 4LL * (2 * B.owner + B.end) + 2);
    if (!pair_seen_.insert(key).second) return;
    junctions_.push_back({JunctionType::ArcArc, A.owner, A.end, B.owner, B.end, p, 0});
    onArcJunction(A.owner, B.owner);
    return;
  }
  const bool a_ell = A.kind == SlKind::EllipseAxis, b_ell = B.kind == SlKind::EllipseAxis;
  if (a_ell == b_ell) return;
  const SearchLine& E = a_ell ? A : B;
  const SearchLine& L = a_ell ? B : A;
  if (!isLine(L.kind)) return;
  const Ellipse& el = ellipses_[E.owner];
  const LineSegment& seg = prim_.lines[L.owner];
  const Eigen::Vector2d v = el.vertices[E.end];
  const int end = (seg.a - v).norm() <= (seg.b - v).norm() ? 0 : 1;
  const Eigen::Vector2d minor_dir(-el.major_dir.y(), el.major_dir.x());
  if (lineAngle(seg.direction(), minor_dir) > deg(35)) return;
  const long long key = pairKey(4LL * (2 * E.owner + E.end) + 3, 4LL * (2 * L.owner + end));
  if (!pair_seen_.insert(key).second) return;
  junctions_.push_back(
      {JunctionType::Ellipse, E.owner, E.end, L.owner, end, p, (seg.end(end) - v).norm()});
  const int j = int(junctions_.size()) - 1;
  ellipse_junctions_[2 * E.owner + E.end].push_back(j);
  line_ellipse_junctions_[2 * L.owner + end].push_back(j);
  onEllipseJunction(E.owner, E.end, L.owner, end);
}

bool Grouper::joinBentPieces(int line, int end, int other, int other_end) {
  const LineSegment &la = prim_.lines[line], &lb = prim_.lines[other];
  const Eigen::Vector2d pa = la.end(end), pb = lb.end(other_end);
  if ((pb - pa).norm() > kSplitPieceReachPx) return false;
  const Eigen::Vector2d oa = la.outward(end), ob = lb.outward(other_end);
  if (oa.dot(ob) >= 0 || lineAngle(oa, ob) >= deg(opt_.collinear_angle_deg)) return false;
  // Only pieces meeting at a bend or side by side are one bent edge (a fold, in a silhouette).
  // Pieces in one line (an edge split where a band or another edge meets it) are left to their
  // tangential search lines, which meet where the pieces' ends do: joining them here as well
  // closed more faces over print (playground at 400 ms: 367 / 38 TP / FP against 367 / 34).
  const bool bent = lineAngle(oa, ob) >= deg(kMinBendDeg) || std::fabs(cross(oa, pb - pa)) >= 1.0;
  if (!bent) return false;
  const long long key = pairKey(4LL * (2 * line + end), 4LL * (2 * other + other_end));
  if (!pair_seen_.insert(key).second) return true;
  addLineJunction(JunctionType::Collinear, line, end, other, other_end, (pa + pb) / 2, true);
  return true;
}

void Grouper::addLineJunction(JunctionType type, int a, int ea, int b, int eb,
                              const Eigen::Vector2d& p, bool split) {
  const LineSegment &la = prim_.lines[a], &lb = prim_.lines[b];
  const double gap = type == JunctionType::L ? (p - la.end(ea)).norm() + (p - lb.end(eb)).norm()
                                             : (la.end(ea) - lb.end(eb)).norm();
  junctions_.push_back({type, a, ea, b, eb, p, gap, split});
  const int j = int(junctions_.size()) - 1;
  line_junctions_[2 * a + ea].push_back(j);
  line_junctions_[2 * b + eb].push_back(j);
  if (type == JunctionType::L && opt_.apex_cones) {
    l_junctions_.push_back(j);
    for (int e = 0; e < int(ellipses_.size()); ++e) tryConeAtApex(e, j);
  }
  onLineJunction(j);
}

// ---- closures: shortest path back to the start through the new junction -------------------

void Grouper::onLineJunction(int jid) {
  const Junction J = junctions_[jid];
  // The closure runs ... -> a (exits at ea) -> J -> b (enters at eb, exits at 1-eb) -> ... -> a
  // (entering at 1-ea). States: at line x, leaving at end e, with the turn sense fixed so far
  // and the number of corners used.
  struct Node {
    int line, exit_end, sign, corners, depth, parent, junction;
    double cost;
  };
  auto turnSign = [&](int x, int ex, int y, int fy) {
    const Eigen::Vector2d din = prim_.lines[x].outward(ex), dout = -prim_.lines[y].outward(fy);
    return cross(din, dout) > 0 ? 1 : -1;
  };
  std::vector<Node> nodes;
  std::unordered_map<long long, double> best;
  using QE = std::pair<double, int>;
  std::priority_queue<QE, std::vector<QE>, std::greater<>> pq;
  const int s0 = J.type == JunctionType::L ? turnSign(J.a, J.ea, J.b, J.eb) : 0;
  nodes.push_back({J.b, 1 - J.eb, s0, J.type == JunctionType::L ? 1 : 0, 1, -1, jid, 0.0});
  pq.push({0.0, 0});
  int expansions = 0, quads_found = 0;
  while (!pq.empty() && expansions < 200) {
    const auto [cost, ni] = pq.top();
    pq.pop();
    const Node n = nodes[ni];
    ++expansions;
    for (int jj : line_junctions_[2 * n.line + n.exit_end]) {
      if (jj == jid) continue;
      const Junction& K = junctions_[jj];
      const bool from_a = K.a == n.line && K.ea == n.exit_end;
      const int y = from_a ? K.b : K.a, fy = from_a ? K.eb : K.ea;
      int sign = n.sign, corners = n.corners;
      if (K.type == JunctionType::L) {
        const int s = turnSign(n.line, n.exit_end, y, fy);
        if (sign && s != sign) continue;
        sign = s;
        if (++corners > (opt_.outline_cuboids ? 6 : 4)) continue;  // quads, box silhouettes
      }
      const double c = cost + K.gap + 1.0;
      if (y == J.a) {
        if (fy != 1 - J.ea) continue;
        // Closed: collect (line, entry end, junction entering it) from a around to the end.
        std::vector<std::pair<int, int>> closure;
        std::vector<int> into;
        for (int q = ni; q >= 0; q = nodes[q].parent) {
          closure.push_back({nodes[q].line, 1 - nodes[q].exit_end});
          into.push_back(nodes[q].junction);
        }
        closure.push_back({J.a, 1 - J.ea});
        into.push_back(jj);
        std::reverse(closure.begin(), closure.end());
        std::reverse(into.begin(), into.end());
        // Count corners: four L junctions make a quad, six a box silhouette.
        int nl = 0;
        bool bent = false;
        for (int q : into) nl += junctions_[q].type == JunctionType::L, bent |= junctions_[q].split;
        const bool pentagon = nl == 5 && opt_.folded_outlines;
        if (nl != 4 && nl != 6 && !pentagon) continue;  // keep searching for a longer closure
        std::vector<std::pair<int, int>> with_types;
        for (size_t q = 0; q < closure.size(); ++q)
          with_types.push_back({closure[q].first, junctions_[into[q]].type == JunctionType::L});
        if (pentagon) {  // like a hexagon, it does not end the search for a face
          tryFoldedPentagon(with_types);
          continue;
        }
        if (nl == 6) {
          // A hexagon does not end the search: a quad through this junction (a face) is the
          // stronger hypothesis and may be a little longer.
          tryHexagon(with_types);
          continue;
        }
        tryQuad(with_types, bent);
        // The shortest closure is not always the face: in clutter it often runs over a stray
        // line or a small gap, and the face is a longer closure through the same corner.
        if (!bent && ++quads_found >= opt_.max_quads_per_junction) return;
        continue;
      }
      if (n.depth + 1 > opt_.max_closure_lines) continue;
      bool repeated = false;
      for (int q = ni; q >= 0 && !repeated; q = nodes[q].parent) repeated = nodes[q].line == y;
      if (repeated) continue;
      const long long key = ((long long)(2 * y + 1 - fy) * 3 + (sign + 1)) * 8 + corners;
      auto it = best.find(key);
      if (it != best.end() && it->second <= c) continue;
      best[key] = c;
      nodes.push_back({y, 1 - fy, sign, corners, n.depth + 1, ni, jj, c});
      pq.push({c, int(nodes.size()) - 1});
    }
  }
}

bool Grouper::convexPolygon(const std::vector<std::pair<int, int>>& closure, size_t corners,
                            std::vector<Eigen::Vector2d>& corner, double& closeness) const {
  // closure[q] = (line, 1 if the junction entering it is a corner). Sides start at corners.
  const size_t n = closure.size();
  size_t start = 0;
  while (!closure[start].second) ++start;
  std::vector<std::vector<LineSegment>> sides;
  for (size_t k = 0; k < n; ++k) {
    const auto& c = closure[(start + k) % n];
    if (c.second) sides.emplace_back();
    sides.back().push_back(prim_.lines[c.first]);
  }
  if (sides.size() != corners) return false;
  std::vector<Eigen::Vector2d> pt(corners), dir(corners);
  double edge_len = 0;
  for (size_t s = 0; s < corners; ++s) {
    fitSide(sides[s], pt[s], dir[s]);
    for (const auto& seg : sides[s]) edge_len += seg.length();
  }
  // Corner k is where side k-1 meets side k (side k starts at corner k).
  corner.assign(corners, Eigen::Vector2d::Zero());
  for (size_t k = 0; k < corners; ++k) {
    const size_t prev = (k + corners - 1) % corners;
    if (!intersect(pt[prev], dir[prev], pt[k], dir[k], corner[k])) return false;
  }
  double perimeter = 0;
  int sign = 0;
  for (size_t k = 0; k < corners; ++k) {
    const Eigen::Vector2d e0 = corner[(k + 1) % corners] - corner[k];
    const Eigen::Vector2d e1 = corner[(k + 2) % corners] - corner[(k + 1) % corners];
    if (e0.norm() < opt_.min_side_px) return false;
    perimeter += e0.norm();
    const double c = cross(e0, e1);
    const int s = c > 0 ? 1 : -1;
    if (sign && s != sign) return false;  // not convex
    sign = s;
    if (std::asin(std::min(1.0, std::fabs(c) / (e0.norm() * e1.norm()))) <
        deg(opt_.min_corner_angle_deg))
      return false;
  }
  for (const auto& c : corner)
    if (c.x() < -2 || c.y() < -2 || c.x() > width_ + 1 || c.y() > height_ + 1) return false;
  closeness = std::min(1.0, edge_len / perimeter);
  return true;
}

bool Grouper::firstClosure(const std::vector<std::pair<int, int>>& closure, int reading) {
  std::vector<int> key;
  for (const auto& c : closure) key.push_back(c.first);
  std::sort(key.begin(), key.end());
  if (reading != 0) key.push_back(reading);
  return quad_keys_.insert(key).second;
}

void Grouper::tryQuad(const std::vector<std::pair<int, int>>& closure, bool bent_side) {
  // A bent closure is the folded reading of these lines, not their face.
  if (!firstClosure(closure, bent_side ? -4 : 0)) return;
  std::vector<Eigen::Vector2d> corner;
  double closeness = 0;
  if (!convexPolygon(closure, 4, corner, closeness)) return;
  Quad q;
  std::copy(corner.begin(), corner.end(), q.corners.begin());
  const double dev0 = lineAngle(q.corners[1] - q.corners[0], q.corners[2] - q.corners[3]);
  const double dev1 = lineAngle(q.corners[2] - q.corners[1], q.corners[3] - q.corners[0]);
  if (dev0 > deg(opt_.parallel_deg) || dev1 > deg(opt_.parallel_deg)) return;
  const double parallelism = 1 - (dev0 + dev1) / (4 * deg(opt_.parallel_deg));
  q.significance = closeness * closeness * parallelism;
  for (const auto& c : closure) q.lines.push_back(c.first);
  if (opt_.outline_cuboids && opt_.folded_outlines) tryFoldedOutline(q, closeness);
  if (bent_side) return;
  quads_.push_back(q);
  quad_neighbours_.emplace_back();
  tryCuboids(int(quads_.size()) - 1);
  tryTopAndEdge(int(quads_.size()) - 1);
}

void Grouper::tryFoldedPentagon(const std::vector<std::pair<int, int>>& closure) {
  if (!firstClosure(closure, -5)) return;
  std::vector<Eigen::Vector2d> corner;
  double closeness = 0;
  if (!convexPolygon(closure, 5, corner, closeness)) return;
  std::vector<int> lines;
  for (const auto& c : closure) lines.push_back(c.first);
  addFoldedOutline(corner, lines, closeness);
}

void Grouper::tryFoldedOutline(const Quad& quad, double closeness) {
  addFoldedOutline({quad.corners.begin(), quad.corners.end()}, quad.lines, closeness);
}

void Grouper::addFoldedOutline(const std::vector<Eigen::Vector2d>& corners,
                               const std::vector<int>& lines, double closeness) {
  if (closeness < opt_.folded_min_closeness) return;
  Shape2D s;
  s.type = ShapeType::Cuboid;
  s.face_count = 0;
  s.outline_corners = int(corners.size());
  std::copy(corners.begin(), corners.end(), s.outline.begin());
  s.lines = sortedUnique(lines);
  for (int l : s.lines) {
    const LineSegment& seg = prim_.lines[l];
    s.outline_points.insert(s.outline_points.end(), {seg.a, (seg.a + seg.b) / 2, seg.b});
  }
  // Below the hexagon: a quad is far more often a face (or print) than a folded silhouette, and
  // any face-based explanation of the same lines should win. Four corners for six unknowns
  // leave two redundant measurements; a flat quad on the ground lifts to zero height.
  s.significance = 0.3 * closeness * closeness;
  addShape(std::move(s));
}

void Grouper::tryHexagon(const std::vector<std::pair<int, int>>& closure) {
  if (!firstClosure(closure, -6)) return;  // distinct from a quad on the same lines
  std::vector<Eigen::Vector2d> corner;
  double closeness = 0;
  if (!convexPolygon(closure, 6, corner, closeness)) return;
  Shape2D s;
  s.type = ShapeType::Cuboid;
  s.face_count = 0;
  std::copy(corner.begin(), corner.end(), s.outline.begin());
  for (const auto& c : closure) s.lines.push_back(c.first);
  s.lines = sortedUnique(std::move(s.lines));
  // Below flaps and one-face cuboids: an outline explains no inner edge. The 3D fit on the
  // ground (six corners for six unknowns, twelve measurements) is what makes it a box.
  s.significance = 0.4 * closeness * closeness;
  addShape(std::move(s));
}

// ---- cuboids: three quads pairwise sharing a side, meeting at one inner vertex ---------------

namespace {

/// Index of the side of p (corners k, k+1) that coincides with a side of q, or -1.
bool sharedSide(const Quad& p, const Quad& q, int& side_p, int& side_q) {
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const Eigen::Vector2d &a0 = p.corners[i], &a1 = p.corners[(i + 1) % 4];
      const Eigen::Vector2d &b0 = q.corners[j], &b1 = q.corners[(j + 1) % 4];
      const double tol = std::max(4.0, 0.25 * std::min((a1 - a0).norm(), (b1 - b0).norm()));
      const bool same = ((a0 - b0).norm() < tol && (a1 - b1).norm() < tol) ||
                        ((a0 - b1).norm() < tol && (a1 - b0).norm() < tol);
      if (!same) continue;
      // The faces lie on opposite sides of the shared side (they are adjacent, not overlapping).
      Eigen::Vector2d cp = Eigen::Vector2d::Zero(), cq = Eigen::Vector2d::Zero();
      for (int k = 0; k < 4; ++k) cp += p.corners[k] / 4, cq += q.corners[k] / 4;
      const Eigen::Vector2d d = a1 - a0;
      if (cross(d, cp - a0) * cross(d, cq - a0) >= 0) continue;
      side_p = i, side_q = j;
      return true;
    }
  return false;
}

}  // namespace

void Grouper::tryCuboids(int qi) {
  const Quad& q = quads_[qi];
  for (int i = 0; i < qi; ++i) {
    int sp, sq;
    if (sharedSide(q, quads_[i], sp, sq)) {
      quad_neighbours_[qi].push_back(i);
      quad_neighbours_[i].push_back(qi);
      tryFlap(qi, sp, i, sq);
    }
  }
  const auto& nb = quad_neighbours_[qi];
  for (size_t x = 0; x < nb.size(); ++x)
    for (size_t y = x + 1; y < nb.size(); ++y) {
      const int i = nb[x], j = nb[y];
      const auto& ni = quad_neighbours_[i];
      if (std::find(ni.begin(), ni.end(), j) == ni.end()) continue;
      // A vertex common to all three faces: the inner vertex of the cuboid's Y.
      const Quad* f[3] = {&q, &quads_[i], &quads_[j]};
      int best_k[3] = {-1, -1, -1};
      double best = 1e18;
      for (int a = 0; a < 4; ++a)
        for (int b = 0; b < 4; ++b)
          for (int c = 0; c < 4; ++c) {
            const double d = (f[0]->corners[a] - f[1]->corners[b]).norm() +
                             (f[0]->corners[a] - f[2]->corners[c]).norm() +
                             (f[1]->corners[b] - f[2]->corners[c]).norm();
            if (d < best) best = d, best_k[0] = a, best_k[1] = b, best_k[2] = c;
          }
      double min_side = 1e18;
      for (const Quad* face : f)
        for (int k = 0; k < 4; ++k)
          min_side = std::min(min_side, (face->corners[(k + 1) % 4] - face->corners[k]).norm());
      if (best > std::max(8.0, 0.3 * min_side)) continue;
      Shape2D s;
      s.type = ShapeType::Cuboid;
      double mismatch = best / std::max(8.0, 0.3 * min_side);
      double sig = 0;
      for (int k = 0; k < 3; ++k) {
        Quad face = *f[k];
        std::rotate(face.corners.begin(), face.corners.begin() + best_k[k], face.corners.end());
        s.faces[k] = face;
        sig += face.significance / 3;
        s.lines.insert(s.lines.end(), face.lines.begin(), face.lines.end());
      }
      std::sort(s.lines.begin(), s.lines.end());
      s.lines.erase(std::unique(s.lines.begin(), s.lines.end()), s.lines.end());
      s.significance = sig * (1 - 0.3 * mismatch);
      addShape(std::move(s));
    }
}

void Grouper::tryFlap(int qa, int side_a, int qb, int side_b) {
  // Two faces sharing a side: the top and one side of a box whose other side is not seen (or
  // did not close). Lifting on the ground plane recovers all three extents from them.
  const Quad &A = quads_[qa], &B = quads_[qb];
  Shape2D s;
  s.type = ShapeType::Cuboid;
  s.face_count = 2;
  Quad fa = A, fb = B;
  for (int k = 0; k < 4; ++k) fa.corners[k] = A.corners[(side_a + k) % 4];
  // B's shared side may run the other way: reverse its contour so corner 0 meets A's corner 0.
  const bool same_dir = (B.corners[side_b] - fa.corners[0]).norm() <
                        (B.corners[(side_b + 1) % 4] - fa.corners[0]).norm();
  for (int k = 0; k < 4; ++k)
    fb.corners[k] = same_dir ? B.corners[(side_b + k) % 4] : B.corners[(side_b + 5 - k) % 4];
  s.faces[0] = fa;
  s.faces[1] = fb;
  s.lines = A.lines;
  s.lines.insert(s.lines.end(), B.lines.begin(), B.lines.end());
  std::sort(s.lines.begin(), s.lines.end());
  s.lines.erase(std::unique(s.lines.begin(), s.lines.end()), s.lines.end());
  // Below a closed three-face cuboid of the same quality: it explains less of the image.
  s.significance = 0.7 * 0.5 * (A.significance + B.significance);
  addShape(std::move(s));
}

void Grouper::tryTopAndEdge(int qi) {
  // A quad with a line hanging from one of its corners away from it: the top of a box whose
  // sides did not close (two sides of similar shade show no edge between them); the line is a
  // vertical silhouette edge whose lower end stands on the ground.
  const Quad& q = quads_[qi];
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d& corner = q.corners[k];
    const Eigen::Vector2d next = q.corners[(k + 1) % 4] - corner;
    const Eigen::Vector2d prev = q.corners[(k + 3) % 4] - corner;
    const double side = std::min(next.norm(), prev.norm());
    const double min_length = std::max(opt_.min_side_px, 0.3 * side);
    for (size_t li = 0; li < prim_.lines.size(); ++li) {
      if (std::find(q.lines.begin(), q.lines.end(), int(li)) != q.lines.end()) continue;
      const LineSegment& l = prim_.lines[li];
      for (int e = 0; e < 2; ++e) {
        if ((l.end(e) - corner).norm() > kHangingEdgeReachPx) continue;
        const Eigen::Vector2d down = l.end(1 - e) - l.end(e);
        if (down.norm() < min_length) continue;
        // Not into the quad (between its two sides at this corner) and not along one of them
        // (directed: a line continuing a side beyond the corner is allowed, as the vertical
        // edge below a front corner can be collinear with the top's receding side). Seen from
        // above, a vertical edge hanging from a far corner of the top runs within 15-20
        // degrees of the top's receding side, so only near-parallel lines are excluded here;
        // the lift (base below the corner along the world vertical, fitted within
        // top_edge_reprojection_factor) and the outline tests judge the rest.
        if (pointsBetween(down, next, prev)) continue;
        if (directedAngle(down, next) < deg(kMinHangingAngleDeg) ||
            directedAngle(down, prev) < deg(kMinHangingAngleDeg))
          continue;
        // The silhouette edge is often split where a side's shading changes: every lower end
        // along up to two collinear continuations is a candidate base.
        std::vector<int> chain{int(li)};
        int far_end = 1 - e;
        for (int step = 0; step < 3; ++step) {
          if (step > 0 && !extendCollinear(chain, far_end)) break;
          Shape2D s;
          s.type = ShapeType::Cuboid;
          s.face_count = 1;
          for (int c = 0; c < 4; ++c) s.faces[0].corners[c] = q.corners[(k + c) % 4];
          s.faces[0].lines = q.lines;
          s.faces[0].significance = q.significance;
          const Eigen::Vector2d& base = prim_.lines[size_t(chain.back())].end(far_end);
          s.base = {base, base};
          s.lines = q.lines;
          s.lines.insert(s.lines.end(), chain.begin(), chain.end());
          std::sort(s.lines.begin(), s.lines.end());
          s.lines.erase(std::unique(s.lines.begin(), s.lines.end()), s.lines.end());
          // Below flaps: one face and one edge explain the least of the image.
          s.significance = 0.5 * q.significance;
          addShape(std::move(s));
        }
      }
    }
  }
}

bool Grouper::extendCollinear(std::vector<int>& chain, int& far_end) const {
  const LineSegment& last = prim_.lines[size_t(chain.back())];
  const Eigen::Vector2d tip = last.end(far_end), dir = last.outward(far_end);
  int best = -1, best_end = 0;
  double best_reach = 0;
  for (size_t li = 0; li < prim_.lines.size(); ++li) {
    if (std::find(chain.begin(), chain.end(), int(li)) != chain.end()) continue;
    const LineSegment& l = prim_.lines[li];
    for (int e = 0; e < 2; ++e) {
      // Starts at the tip (a gap or an overlap of a few pixels) and carries on its way.
      if ((l.end(e) - tip).norm() > 4) continue;
      const Eigen::Vector2d on = l.end(1 - e) - l.end(e);
      if (on.dot(dir) <= 0 || lineAngle(on, dir) > deg(opt_.collinear_angle_deg)) continue;
      const double reach = (l.end(1 - e) - tip).dot(dir);
      if (reach > best_reach) best = int(li), best_end = 1 - e, best_reach = reach;
    }
  }
  if (best < 0) return false;
  chain.push_back(best);
  far_end = best_end;
  return true;
}

// ---- ellipses from convex groups of arcs --------------------------------------------------

void Grouper::onArcJunction(int a, int b) {
  arc_links_[a].push_back(b);
  arc_links_[b].push_back(a);
  tryEllipse({a, b});
  // The connected group of arcs around a and b (small), as one candidate ellipse.
  std::vector<int> group{a};
  for (size_t k = 0; k < group.size() && int(group.size()) <= opt_.max_arcs_per_ellipse; ++k)
    for (int n : arc_links_[group[k]])
      if (std::find(group.begin(), group.end(), n) == group.end()) group.push_back(n);
  if (group.size() > 2 && int(group.size()) <= opt_.max_arcs_per_ellipse) tryEllipse(group);
}

void Grouper::tryEllipse(std::vector<int> arcs) {
  std::sort(arcs.begin(), arcs.end());
  if (!ellipse_keys_.insert(arcs).second) return;
  std::vector<cv::Point2f> pts;
  for (int a : arcs)
    for (const auto& p : prim_.arcs[a].points) pts.emplace_back(float(p.x()), float(p.y()));
  if (pts.size() < 12) return;
  const cv::RotatedRect r = cv::fitEllipseDirect(pts);
  double A = r.size.width / 2.0, B = r.size.height / 2.0;
  double ang = r.angle * kPi / 180;
  if (!(std::isfinite(A) && std::isfinite(B)) || std::min(A, B) < 4 ||
      std::max(A, B) > 0.6 * std::hypot(width_, height_))
    return;
  const double c = std::cos(ang), s = std::sin(ang);
  double sum = 0, worst = 0;
  std::vector<bool> bins(72, false);
  for (const auto& p : pts) {
    const double dx = p.x - r.center.x, dy = p.y - r.center.y;
    const double u = c * dx + s * dy, v = -s * dx + c * dy;
    const double rr = std::hypot(u / A, v / B), q = std::hypot(u, v);
    if (rr < 1e-9) return;
    const double d = std::fabs(rr - 1) * q / rr;
    sum += d;
    worst = std::max(worst, d);
    const double t = std::atan2(v / B, u / A);
    bins[std::min(71, int((t + kPi) / (2 * kPi) * 72))] = true;
  }
  const double mean = sum / pts.size();
  if (mean > opt_.ellipse_tolerance / 2 || worst > 2.5 * opt_.ellipse_tolerance) return;
  const double coverage = std::count(bins.begin(), bins.end(), true) / 72.0;
  if (coverage < opt_.min_ellipse_coverage) return;
  // Every arc must bend around the ellipse centre (convex group): seen from the centre, its
  // points sweep the same way as its tangent turns. (Comparing the arc's middle with its chord
  // instead rejected every arc of more than half an ellipse, i.e. most closed top rims: 83 of
  // the playground's 114 missed cylinders.)
  const Eigen::Vector2d ctr(r.center.x, r.center.y);
  for (int a : arcs) {
    const Arc& arc = prim_.arcs[a];
    double sweep = 0;
    for (size_t k = 1; k < arc.points.size(); ++k) {
      const Eigen::Vector2d u = arc.points[k - 1] - ctr, v = arc.points[k] - ctr;
      sweep += std::atan2(cross(u, v), u.dot(v));
    }
    if (sweep * arc.turn_sign <= 0 || std::fabs(sweep) < 0.3 * arc.turning_rad) return;
  }
  Ellipse e;
  e.centre = {r.center.x, r.center.y};
  if (A >= B) {
    e.major = A, e.minor = B, e.major_dir = {c, s};
  } else {
    e.major = B, e.minor = A, e.major_dir = {-s, c};
  }
  e.vertices = {e.centre + e.major * e.major_dir, e.centre - e.major * e.major_dir};
  e.arcs = arcs;
  e.coverage = coverage;
  e.significance = coverage * (1 - mean / opt_.ellipse_tolerance);
  // A near-identical ellipse from other arcs adds nothing but duplicate search lines.
  for (const auto& o : ellipses_)
    if ((o.centre - e.centre).norm() < 2 && std::fabs(o.major - e.major) < 0.05 * e.major &&
        std::fabs(o.minor - e.minor) < 0.05 * e.major && o.coverage >= e.coverage)
      return;
  ellipses_.push_back(e);
  const int id = int(ellipses_.size()) - 1;
  ellipse_junctions_.resize(2 * ellipses_.size());
  for (const int j : l_junctions_) tryConeAtApex(id, j);
  const Eigen::Vector2d minor_dir(-e.major_dir.y(), e.major_dir.x());
  for (int v = 0; v < 2; ++v) {
    addSearchLine(SlKind::EllipseAxis, id, v, e.vertices[v], minor_dir, 2 * e.major);
    addSearchLine(SlKind::EllipseAxis, id, v, e.vertices[v], -minor_dir, 2 * e.major);
  }
  if (opt_.rim_only_cylinders) {
    // Ranked well below the line-based one-rim cylinder (0.6), since nothing but the rim was
    // grouped: where side lines exist, their cylinder explains the image. Playground at
    // 400 ms: 0.5: 377 / 34 TP / FP, 0.3: 381 / 33 (with the detector's other rim-only tests).
    Shape2D s;
    s.type = ShapeType::Cylinder;
    s.ellipses = {id, -1};
    s.rim_only = true;
    s.arcs = arcs;
    s.significance = 0.3 * e.significance;
    addShape(std::move(s));
  }
}

// ---- cylinders and cones: ellipses joined to lines at their major-axis vertices -----------

void Grouper::onEllipseJunction(int e, int, int, int) { tryCylindersAndCones(e); }

void Grouper::tryCylindersAndCones(int e) {
  // From each vertex of e, follow the junctioned line (and up to two collinear continuations)
  // to its far end; record the far ends and the ellipses met there. Of several chains reaching
  // the same far end only the one with the smallest total gap is kept: in dense texture every
  // line end collects dozens of collinear junctions, and enumerating every chain made one
  // ellipse junction cost minutes (the product of the two vertices' chains, each b^3).
  struct Reach {
    std::vector<int> lines;
    int line, far_end;
    double gap;
  };
  std::array<std::vector<Reach>, 2> reach;
  for (int v = 0; v < 2; ++v) {
    std::unordered_map<int, double> best_gap;  // by 2 * line + far end
    auto improves = [&](const Reach& r) {
      const auto [it, inserted] = best_gap.emplace(2 * r.line + r.far_end, r.gap);
      if (inserted) return true;
      if (r.gap >= it->second) return false;
      it->second = r.gap;
      return true;
    };
    for (int jid : ellipse_junctions_[2 * e + v]) {
      const Junction& J = junctions_[jid];
      std::vector<Reach> frontier{{{J.b}, J.b, 1 - J.eb, J.gap}};
      if (!improves(frontier.front())) continue;
      for (int hop = 0; hop < 3 && !frontier.empty(); ++hop) {
        std::vector<Reach> next;
        for (const Reach& r : frontier) {
          reach[v].push_back(r);
          if (hop == 2) continue;
          for (int kj : line_junctions_[2 * r.line + r.far_end]) {
            const Junction& K = junctions_[kj];
            if (K.type != JunctionType::Collinear) continue;
            const bool from_a = K.a == r.line && K.ea == r.far_end;
            const int y = from_a ? K.b : K.a, fy = from_a ? K.eb : K.ea;
            if (std::find(r.lines.begin(), r.lines.end(), y) != r.lines.end()) continue;
            Reach n2{r.lines, y, 1 - fy, r.gap + K.gap};
            if (!improves(n2)) continue;
            n2.lines.push_back(y);
            next.push_back(std::move(n2));
          }
        }
        frontier.swap(next);
      }
    }
    // Only the closest chains can be the sides: the pairs of the two vertices' chains are the
    // candidates, so their number must stay bounded however many lines meet a vertex.
    constexpr size_t kMaxSideChains = 16;
    if (reach[v].size() > kMaxSideChains) {
      std::nth_element(reach[v].begin(), reach[v].begin() + kMaxSideChains - 1, reach[v].end(),
                       [](const Reach& a, const Reach& b) { return a.gap < b.gap; });
      reach[v].resize(kMaxSideChains);
    }
  }
  const Ellipse& E = ellipses_[e];
  auto sideCoverage = [&](const std::vector<int>& lines, const Eigen::Vector2d& p0,
                          const Eigen::Vector2d& p1) {
    double len = 0;
    for (int l : lines) len += prim_.lines[l].length();
    return std::min(1.0, len / std::max(1.0, (p1 - p0).norm()));
  };
  for (const Reach& r0 : reach[0])
    for (const Reach& r1 : reach[1]) {
      bool disjoint = true;
      for (int l : r0.lines)
        disjoint &= std::find(r1.lines.begin(), r1.lines.end(), l) == r1.lines.end();
      if (!disjoint) continue;
      // Cylinder: both far ends meet the two different vertices of one other ellipse.
      for (int j0 : line_ellipse_junctions_[2 * r0.line + r0.far_end])
        for (int j1 : line_ellipse_junctions_[2 * r1.line + r1.far_end]) {
          const Junction &K0 = junctions_[j0], &K1 = junctions_[j1];
          if (K0.a != K1.a || K0.a == e || K0.ea == K1.ea) continue;
          const Ellipse& F = ellipses_[K0.a];
          const Eigen::Vector2d s0 = F.vertices[K0.ea] - E.vertices[0];
          const Eigen::Vector2d s1 = F.vertices[K1.ea] - E.vertices[1];
          if (lineAngle(s0, s1) > deg(opt_.parallel_deg)) continue;
          if (lineAngle(E.major_dir, F.major_dir) > deg(25)) continue;
          const double ratio = E.major / F.major;
          if (ratio < 0.6 || ratio > 1.0 / 0.6) continue;
          if ((E.centre - F.centre).norm() < 0.5 * std::min(E.minor, F.minor) + 4) continue;
          Shape2D s;
          s.type = ShapeType::Cylinder;
          s.ellipses = {e, K0.a};
          s.lines = r0.lines;
          s.lines.insert(s.lines.end(), r1.lines.begin(), r1.lines.end());
          s.arcs = E.arcs;
          s.arcs.insert(s.arcs.end(), F.arcs.begin(), F.arcs.end());
          const double cov = 0.5 * (sideCoverage(r0.lines, E.vertices[0], F.vertices[K0.ea]) +
                                    sideCoverage(r1.lines, E.vertices[1], F.vertices[K1.ea]));
          s.significance = 0.5 * (E.significance + F.significance) * cov *
                           (1 - lineAngle(s0, s1) / (2 * deg(opt_.parallel_deg)));
          addShape(std::move(s));
        }
      // One-rim cylinder: the top rim and two parallel sides whose lower ends stop on the
      // ground, where the bottom rim is too faint or too shadowed to form an ellipse.
      {
        const Eigen::Vector2d p0 = prim_.lines[r0.line].end(r0.far_end);
        const Eigen::Vector2d p1 = prim_.lines[r1.line].end(r1.far_end);
        const Eigen::Vector2d s0 = p0 - E.vertices[0], s1 = p1 - E.vertices[1];
        const Eigen::Vector2d minor_dir(-E.major_dir.y(), E.major_dir.x());
        const double l0 = s0.norm(), l1 = s1.norm();
        if (s0.dot(s1) > 0 && l0 > std::max(opt_.min_side_px, E.minor) &&
            l1 > std::max(opt_.min_side_px, E.minor) && l0 < 1.6 * l1 && l1 < 1.6 * l0 &&
            lineAngle(s0, s1) < deg(opt_.parallel_deg) && lineAngle(s0, minor_dir) < deg(30) &&
            lineAngle(s1, minor_dir) < deg(30)) {
          Shape2D s;
          s.type = ShapeType::Cylinder;
          s.ellipses = {e, -1};
          s.base = {p0, p1};
          s.lines = r0.lines;
          s.lines.insert(s.lines.end(), r1.lines.begin(), r1.lines.end());
          s.arcs = E.arcs;
          const double cov = 0.5 * (sideCoverage(r0.lines, E.vertices[0], p0) +
                                    sideCoverage(r1.lines, E.vertices[1], p1));
          // Below a two-rim cylinder: the bottom is inferred, not seen.
          s.significance =
              0.6 * E.significance * cov * (1 - lineAngle(s0, s1) / (2 * deg(opt_.parallel_deg)));
          addShape(std::move(s));
        }
      }
      // Cone: the far ends meet each other in an L junction (the apex).
      for (int kj : line_junctions_[2 * r0.line + r0.far_end]) {
        const Junction& K = junctions_[kj];
        if (K.type != JunctionType::L) continue;
        const bool hit =
            (K.a == r1.line && K.ea == r1.far_end) || (K.b == r1.line && K.eb == r1.far_end);
        if (!hit) continue;
        const Eigen::Vector2d minor_dir(-E.major_dir.y(), E.major_dir.x());
        const Eigen::Vector2d rel = K.point - E.centre;
        if (std::fabs(rel.dot(E.major_dir)) > 0.3 * E.major) continue;  // apex over the axis
        if (std::fabs(rel.dot(minor_dir)) < E.minor + 4) continue;      // outside the ellipse
        Shape2D s;
        s.type = ShapeType::Cone;
        s.ellipses = {e, -1};
        s.apex = K.point;
        s.lines = r0.lines;
        s.lines.insert(s.lines.end(), r1.lines.begin(), r1.lines.end());
        s.arcs = E.arcs;
        const double cov = 0.5 * (sideCoverage(r0.lines, E.vertices[0], K.point) +
                                  sideCoverage(r1.lines, E.vertices[1], K.point));
        s.significance = E.significance * cov;
        addShape(std::move(s));
      }
    }
}

void Grouper::tryConeAtApex(int e, int jid) {
  // A cone's silhouette generators touch its base ellipse tangentially, beyond the major
  // axis' ends on the far side (towards the apex; a camera above the apex sees more than half
  // the rim), not at those ends (where tryCylindersAndCones joins a cylinder's sides), so for
  // a squat cone its sides and its rim's vertices never meet.
  const Ellipse& E = ellipses_[e];
  const Junction& J = junctions_[jid];
  const Eigen::Vector2d minor_dir(-E.major_dir.y(), E.major_dir.x());
  const Eigen::Vector2d rel = J.point - E.centre;
  if (!(std::fabs(rel.dot(E.major_dir)) <= 0.3 * E.major)) return;  // apex over the axis
  if (!(std::fabs(rel.dot(minor_dir)) >= E.minor + 4)) return;      // outside the ellipse
  const double tolerance = std::max(2.5, 0.08 * E.major);
  double side_sign = 0, coverage = 0;
  for (const auto& [line, apex_end] : {std::pair{J.a, J.ea}, std::pair{J.b, J.eb}}) {
    const LineSegment& L = prim_.lines[line];
    const Eigen::Vector2d foot = L.end(1 - apex_end), dir = L.direction();
    const Eigen::Vector2d n(-dir.y(), dir.x());
    // Tangent: the line's distance from the centre equals the ellipse's extent along n.
    const double extent = std::hypot(E.major * n.dot(E.major_dir), E.minor * n.dot(minor_dir));
    if (!(std::fabs(std::fabs(n.dot(L.a - E.centre)) - extent) <= tolerance)) return;
    // The side runs from the apex down to the rim and ends near it.
    const Eigen::Vector2d q = foot - E.centre;
    const double rho = std::hypot(q.dot(E.major_dir) / E.major, q.dot(minor_dir) / E.minor);
    if (!(std::fabs(rho - 1) <= 0.25) || !((foot - J.point).dot(E.centre - J.point) > 0)) return;
    // The two sides pass the ellipse on either side of the axis through the apex.
    const double side = cross(E.centre - J.point, foot - J.point);
    if (!(side_sign * side <= 0) || !(side != 0)) return;
    side_sign = side;
    // A line that covers less than half the way to the apex leaves the apex a guess (a far L
    // junction of two stray tangents).
    const double share = std::min(1.0, L.length() / std::max(1.0, (foot - J.point).norm()));
    if (!(share >= 0.5)) return;
    coverage += 0.5 * share;
  }
  Shape2D s;
  s.type = ShapeType::Cone;
  s.ellipses = {e, -1};
  s.apex = J.point;
  s.lines = {J.a, J.b};
  s.arcs = E.arcs;
  s.significance = E.significance * coverage;
  addShape(std::move(s));
}

// ---- shapes, ranking, masking, anytime loop -------------------------------------------------

void Grouper::addShape(Shape2D shape) {
  std::vector<int> key{int(shape.type)};
  std::vector<int> l = shape.lines, a = shape.arcs;
  std::sort(l.begin(), l.end());
  std::sort(a.begin(), a.end());
  key.insert(key.end(), l.begin(), l.end());
  key.push_back(-1);
  key.insert(key.end(), a.begin(), a.end());
  if (!shape_keys_.insert(key).second) return;
  // Judging a hypothesis (the detector lifts it to 3D) is the expensive part, and one new
  // junction can raise hundreds at once in dense texture: past the deadline they wait for the
  // next run() instead of holding this one beyond its budget. Those raised while the Grouper
  // is being built wait too: the acceptor may query it.
  if (accept_ && (!constructed_ || pastDeadline())) {
    pending_shapes_.push_back(std::move(shape));
    return;
  }
  admitShape(std::move(shape));
}

void Grouper::admitShape(Shape2D shape) {
  shape.found_ms = nowMs();
  if (accept_ && !accept_(shape)) return;
  shapes_.push_back(std::move(shape));
}

std::vector<Shape2D> Grouper::rankedShapes() const {
  std::vector<Shape2D> out = shapes_;
  std::stable_sort(out.begin(), out.end(), [](const Shape2D& a, const Shape2D& b) {
    return a.significance > b.significance;
  });
  std::vector<bool> line_owned(prim_.lines.size(), false), arc_owned(prim_.arcs.size(), false);
  for (Shape2D& s : out) {
    bool masked = false;
    for (int l : s.lines) masked |= line_owned[l];
    for (int a : s.arcs) masked |= arc_owned[a];
    s.masked = masked;
    if (masked) continue;
    for (int l : s.lines) line_owned[l] = true;
    for (int a : s.arcs) arc_owned[a] = true;
  }
  return out;
}

int Grouper::unmaskedCount() const {
  int n = 0;
  for (const auto& s : rankedShapes()) n += !s.masked;
  return n;
}

double Grouper::nowMs() const {
  return time_offset_ms_ + grouping_ms_ +
         std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - run_start_)
             .count();
}

bool Grouper::run(std::chrono::steady_clock::time_point deadline, int target_shapes,
                  long long max_steps) {
  run_start_ = std::chrono::steady_clock::now();
  deadline_ = deadline;
  // Hypotheses that the last deadline left unjudged go first (addShape).
  while (!pending_shapes_.empty() && !pastDeadline()) {
    Shape2D s = std::move(pending_shapes_.front());
    pending_shapes_.pop_front();
    admitShape(std::move(s));
  }
  size_t shapes_seen = shapes_.size();
  long long local = 0;
  while (!heap_.empty() && (max_steps <= 0 || steps_ < max_steps)) {
    if ((++local & 255) == 0) {
      if (std::chrono::steady_clock::now() >= deadline) break;
      if (target_shapes > 0 && shapes_.size() != shapes_seen) {
        shapes_seen = shapes_.size();
        if (unmaskedCount() >= target_shapes) break;
      }
    }
    const int id = heap_.top().second;
    heap_.pop();
    grow(id);
    ++steps_;
    SearchLine& s = sls_[id];
    if (!s.done) heap_.push({s.steps / s.weight, id});
  }
  grouping_ms_ +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - run_start_)
          .count();
  run_start_ = std::chrono::steady_clock::now();
  deadline_ = std::chrono::steady_clock::time_point::max();
  return !heap_.empty() || !pending_shapes_.empty();
}

}  // namespace blort::detector
