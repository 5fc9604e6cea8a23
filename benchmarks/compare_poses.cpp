// blort_compare_poses: accuracy of one pose CSV against ground truth and/or its deviation from a
// reference tracker's CSV, printed as one line of key=value pairs for scripts (peers.sh).
//
//   blort_compare_poses --est est.csv [--gt gt.csv] [--ref ref.csv --model M
//                       (--camera C.yaml | --visp-xml X.xml)] [--t-max 0.05] [--r-max-deg 5]
//
// With --gt: every ground-truth frame counts; a frame the estimate lacks (the tracker stopped)
// counts as a failure with infinite error, so the success rate and medians are over all frames.
// With --ref: the mean over the frames both CSVs have of the mean pixel distance between the
// model's corners (its distinct vertices) projected with the two poses.
// If the estimate has an `ms` column its mean is printed too.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/core/pose_metrics.h"

namespace {

using blort::Error;

const char* kUsage =
    "usage: blort_compare_poses --est est.csv [--gt gt.csv]\n"
    "                           [--ref ref.csv --model M (--camera C.yaml | --visp-xml X.xml)]\n"
    "                           [--t-max 0.05] [--r-max-deg 5]\n"
    "  --est F        estimated poses (frame,tx,ty,tz,qx,qy,qz,qw[,...,ms])\n"
    "  --gt F         ground truth: prints frames, matched, success (fraction of ground-truth\n"
    "                 frames within both thresholds; missing frames fail), median_t_mm,\n"
    "                 median_r_deg\n"
    "  --ref F        reference poses: prints corner_px (mean projected corner distance, px) and\n"
    "                 corner_frames (frames in both files)\n"
    "  --model M      model whose distinct vertices are the corners (blort::loadMesh formats)\n"
    "  --camera C     OpenCV YAML camera; --visp-xml X: ViSP XML <camera> (only K is used)\n"
    "  --per-frame F  with --gt: also write frame,t_mm,r_deg per ground-truth frame to F\n"
    "  --t-max M      success threshold, metres [0.05]\n"
    "  --r-max-deg D  success threshold, degrees [5]\n";

/// Command-line options (see kUsage).
struct Options {
  std::string est, gt, ref, model, camera, visp_xml, per_frame;
  double t_max_m = 0.05;
  double r_max_deg = 5.0;
};

Options parseArgs(int argc, char** argv) {
  Options o;
  auto value = [&](int& i) -> std::string {
    if (i + 1 >= argc) throw Error(std::string("option ") + argv[i] + " needs a value");
    return argv[++i];
  };
  auto number = [](const std::string& text, const std::string& flag) {
    const double v = blort::parseNumber(text, "option " + flag);
    if (v < 0) throw Error("option " + flag + ": '" + text + "' is not a non-negative number");
    return v;
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--est")
      o.est = value(i);
    else if (a == "--gt")
      o.gt = value(i);
    else if (a == "--ref")
      o.ref = value(i);
    else if (a == "--model")
      o.model = value(i);
    else if (a == "--camera")
      o.camera = value(i);
    else if (a == "--visp-xml")
      o.visp_xml = value(i);
    else if (a == "--per-frame")
      o.per_frame = value(i);
    else if (a == "--t-max")
      o.t_max_m = number(value(i), a);
    else if (a == "--r-max-deg")
      o.r_max_deg = number(value(i), a);
    else if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else {
      throw Error("unknown option '" + a + "'");
    }
  }
  if (o.est.empty()) throw Error("--est is required");
  if (o.gt.empty() && o.ref.empty()) throw Error("give --gt and/or --ref");
  if (!o.ref.empty()) {
    if (o.model.empty()) throw Error("--ref needs --model");
    if (o.camera.empty() == o.visp_xml.empty())
      throw Error("--ref needs exactly one of --camera, --visp-xml");
  }
  return o;
}

std::map<long, blort::Isometry3d> byFrame(const std::vector<blort::PoseRow>& rows,
                                          const std::string& path) {
  std::map<long, blort::Isometry3d> poses;
  for (const blort::PoseRow& r : rows)
    if (!poses.emplace(r.frame, r.camera_T_object).second)
      throw Error(path + ": frame " + std::to_string(r.frame) + " appears twice");
  if (poses.empty()) throw Error(path + ": no pose rows");
  return poses;
}

/// Mean of the `ms` column (the 9th column, first extra one for peer CSVs), NaN when absent.
double meanMs(const std::string& path) {
  // readPoseCsv keeps extra columns as text but not their names; the header tells which is ms.
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (!f) throw Error(path + ": cannot open");
  char line[4096];
  const bool got = std::fgets(line, sizeof line, f) != nullptr;
  std::fclose(f);
  if (!got) throw Error(path + ": empty file");
  std::vector<std::string> names;
  std::string cell;
  for (const char* p = line; *p && *p != '\n' && *p != '\r'; ++p) {
    if (*p == ',')
      names.push_back(cell), cell.clear();
    else
      cell += *p;
  }
  names.push_back(cell);
  size_t column = 0;
  for (; column < names.size(); ++column)
    if (names[column] == "ms") break;
  if (column == names.size() || column < 8) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  long n = 0;
  for (const blort::PoseRow& r : blort::readPoseCsv(path)) {
    if (r.extra.size() <= column - 8)
      throw Error(path + ": row of frame " + std::to_string(r.frame) + " has no ms");
    sum += std::atof(r.extra[column - 8].c_str());
    ++n;
  }
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

void writePerFrame(const std::string& path, const std::map<long, blort::Isometry3d>& gt,
                   const std::vector<blort::PoseError>& errors) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw Error(path + ": cannot open for writing");
  std::fprintf(f, "frame,t_mm,r_deg\n");
  size_t i = 0;
  for (const auto& entry : gt) {
    std::fprintf(f, "%ld,%.3f,%.3f\n", entry.first, 1000.0 * errors[i].translation_m,
                 errors[i].rotation_rad * 180.0 / M_PI);
    ++i;
  }
  const bool failed = std::ferror(f) != 0;
  if (std::fclose(f) != 0 || failed) throw Error(path + ": write failed");
}

void printAccuracy(const Options& o, const std::map<long, blort::Isometry3d>& est) {
  const auto gt = byFrame(blort::readPoseCsv(o.gt), o.gt);
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<blort::PoseError> errors;
  long matched = 0;
  for (const auto& [frame, truth] : gt) {
    const auto it = est.find(frame);
    if (it == est.end()) {
      errors.push_back({inf, inf});
      continue;
    }
    ++matched;
    errors.push_back(blort::poseError(it->second, truth));
  }
  if (!o.per_frame.empty()) writePerFrame(o.per_frame, gt, errors);
  const blort::AccuracySummary s =
      blort::summarizeAccuracy(errors, o.t_max_m, o.r_max_deg * M_PI / 180.0);
  std::printf("frames=%d matched=%ld success=%.4f median_t_mm=%.2f median_r_deg=%.2f", s.frames,
              matched, s.success_rate, 1000.0 * s.median_translation_m,
              s.median_rotation_rad * 180.0 / M_PI);
}

std::vector<Eigen::Vector3d> distinctVertices(const blort::Mesh& mesh) {
  std::set<std::array<float, 3>> seen;
  std::vector<Eigen::Vector3d> corners;
  for (const Eigen::Vector3f& v : mesh.vertices)
    if (seen.insert({v.x(), v.y(), v.z()}).second) corners.push_back(v.cast<double>());
  if (corners.empty()) throw Error(mesh.name + ": model has no vertices");
  return corners;
}

void printCornerDeviation(const Options& o, const std::map<long, blort::Isometry3d>& est) {
  const auto ref = byFrame(blort::readPoseCsv(o.ref), o.ref);
  const std::vector<Eigen::Vector3d> corners = distinctVertices(blort::loadMesh(o.model));
  // The image size does not enter pixel distances; a ViSP XML has none, so use a nominal one.
  const blort::Camera camera = o.camera.empty() ? blort::Camera::fromVispXml(o.visp_xml, 640, 480)
                                                : blort::Camera::fromFile(o.camera);
  double sum = 0;
  long frames = 0, behind = 0;
  for (const auto& [frame, reference] : ref) {
    const auto it = est.find(frame);
    if (it == est.end()) continue;
    double frame_sum = 0;
    bool visible = true;
    for (const Eigen::Vector3d& p : corners) {
      const Eigen::Vector3d a = it->second * p, b = reference * p;
      if (!(a.z() > 0) || !(b.z() > 0)) {
        visible = false;
        break;
      }
      frame_sum += (camera.project(a) - camera.project(b)).norm();
    }
    if (!visible) {
      ++behind;  // a corner behind the camera has no pixel position: frame not comparable
      continue;
    }
    sum += frame_sum / corners.size();
    ++frames;
  }
  if (frames == 0)
    throw Error(o.est + " and " + o.ref + ": no common frame with the model in front");
  std::printf("corner_px=%.2f corner_frames=%ld corner_skipped=%ld", sum / frames, frames, behind);
}

int run(const Options& o) {
  const auto est = byFrame(blort::readPoseCsv(o.est), o.est);
  const char* sep = "";
  if (!o.gt.empty()) {
    printAccuracy(o, est);
    sep = " ";
  }
  if (!o.ref.empty()) {
    std::printf("%s", sep);
    printCornerDeviation(o, est);
  }
  const double ms = meanMs(o.est);
  if (std::isfinite(ms)) std::printf(" mean_ms=%.3f", ms);
  std::printf("\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parseArgs(argc, argv));
  } catch (const blort::Error& e) {
    std::cerr << "blort_compare_poses: error: " << e.what() << "\n";
    return 1;
  }
}
