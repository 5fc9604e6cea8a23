#include "blort/core/pose_io.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "blort/core/error.h"

namespace blort {
namespace {

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  std::string field;
  while (std::getline(ss, field, ',')) {
    const auto b = field.find_first_not_of(" \t\r");
    const auto e = field.find_last_not_of(" \t\r");
    fields.push_back(b == std::string::npos ? "" : field.substr(b, e - b + 1));
  }
  return fields;
}

Isometry3d poseFromFields(const std::vector<std::string>& f, size_t first,
                          const std::string& where) {
  double v[7];
  for (int i = 0; i < 7; ++i) v[i] = parseNumber(f[first + i], where);
  const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  if (q.norm() < 1e-9) throw Error(where + ": zero quaternion");
  return makeTransform({v[0], v[1], v[2]}, q);
}

}  // namespace

double parseNumber(const std::string& text, const std::string& where) {
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size()) throw Error(where + ": '" + text + "' is not a number");
  if (!std::isfinite(v)) throw Error(where + ": non-finite value '" + text + "'");
  return v;
}

std::vector<PoseRow> readPoseCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open pose CSV");
  std::string line;
  if (!std::getline(in, line)) throw Error(path + ": empty pose CSV");
  const auto header = splitCsv(line);
  const std::vector<std::string> expected = {"frame", "tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  if (header.size() < expected.size() ||
      !std::equal(expected.begin(), expected.end(), header.begin()))
    throw Error(path + ": header must start with frame,tx,ty,tz,qx,qy,qz,qw");
  std::vector<PoseRow> rows;
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path + ":" + std::to_string(line_no);
    const auto f = splitCsv(line);
    if (f.size() < 8) throw Error(where + ": expected at least 8 columns");
    PoseRow row;
    row.frame = static_cast<long>(parseNumber(f[0], where));
    row.camera_T_object = poseFromFields(f, 1, where);
    row.extra.assign(f.begin() + 8, f.end());
    rows.push_back(std::move(row));
  }
  if (rows.empty()) throw Error(path + ": no pose rows");
  return rows;
}

Isometry3d parsePoseString(const std::string& text) {
  const auto f = splitCsv(text);
  if (f.size() != 7) throw Error("pose '" + text + "': expected tx,ty,tz,qx,qy,qz,qw");
  return poseFromFields(f, 0, "pose '" + text + "'");
}

Isometry3d readVispPos(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open ViSP pose file");
  double v[6];
  for (double& x : v) {
    std::string token;
    if (!(in >> token))
      throw Error(path + ": expected 6 numbers (tx ty tz thetaux thetauy thetauz)");
    x = parseNumber(token, path);
  }
  return makeTransformThetaU({v[0], v[1], v[2]}, {v[3], v[4], v[5]});
}

std::string formatPose(const Isometry3d& camera_T_object) {
  const Eigen::Quaterniond q(camera_T_object.linear());
  const Eigen::Vector3d t = camera_T_object.translation();
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g", t.x(), t.y(), t.z(),
                q.x(), q.y(), q.z(), q.w());
  return buffer;
}

}  // namespace blort
