// blort_rapid_peer: benchmark-only peer runner. Tracks an image sequence with OpenCV contrib's
// silhouette trackers (cv::rapid::Rapid, OLSTracker, GOSTracker) and writes blort's pose CSV:
//   frame,tx,ty,tz,qx,qy,qz,qw,ms
// camera_T_object in OpenCV camera axes and metres, quaternion x y z w (qw >= 0), ms = wall time of
// the tracker's compute() calls for that frame (decoding and colour conversion excluded).
//
// The tracker gets the initial pose once (from a ViSP .pos or the first row of a pose CSV) and
// nothing else: every later pose is its own estimate, fed back as the next frame's prior. Frame
// 0 is tracked too (compute() on it, starting from the initial pose), like blort_visp_peer.
//
// Usage: see kUsage. Links blort_core (mesh/camera/pose I/O) and OpenCV's rapid module only.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/rapid.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/core/se3.h"

namespace {

using blort::Error;

const char* kUsage =
    "usage: blort_rapid_peer --method rapid|ols|gos --images \"frames/%04d.png\"|video\n"
    "                        --model M.obj|M.cao (--camera C.yaml | --visp-xml X.xml)\n"
    "                        (--init-pos P.pos | --init-csv gt.csv) --out poses.csv [options]\n\n"
    "  --method M      rapid: RAPID (Harris 1990) with Drummond's silhouette control points;\n"
    "                  ols: optimal local searching (Seo 2013); gos: global optimal searching\n"
    "                  (Wang 2015). All three track the projected silhouette only.\n"
    "  --images P      printf pattern of frames (first index 0) or any cv::VideoCapture input\n"
    "  --model M       any blort::loadMesh format (OBJ/PLY/glTF/.cao), metres (see --scale)\n"
    "  --scale S       multiply model coordinates by S [1]\n"
    "  --camera C      OpenCV YAML/XML calibration (blort::Camera)\n"
    "  --visp-xml X    ViSP tracker XML with <camera> (image size from the first frame)\n"
    "  --init-pos P    ViSP .pos initial camera_T_object\n"
    "  --init-csv F    pose CSV; only its first row is read (the initial pose)\n"
    "  --lines N       search lines (control points) per iteration [100]\n"
    "  --line-len L    search radius along each line, pixels [20]\n"
    "  --iterations K  max compute() iterations per frame; stops earlier when the reprojection\n"
    "                  RMSD drops below --eps pixels (cv::TermCriteria MAX_ITER|EPS) [5]\n"
    "  --eps E         RMSD stop threshold, pixels [1.5] (OpenCV's default criterion)\n"
    "  --max-frames N  stop after N frames\n"
    "  --out F         output pose CSV\n";

/// Command-line options (see kUsage for meaning, units and defaults).
struct Options {
  std::string method, images, model, camera, visp_xml, init_pos, init_csv, out;
  double scale = 1.0;
  int lines = 100;
  int line_len = 20;
  int iterations = 5;
  double eps = 1.5;
  long max_frames = -1;
};

int parsePositiveInt(const std::string& text, const std::string& flag) {
  const double v = blort::parseNumber(text, "option " + flag);
  if (v < 1 || v != std::floor(v) || v > 1e6)
    throw Error("option " + flag + ": '" + text + "' is not a positive integer");
  return static_cast<int>(v);
}

Options parseArgs(int argc, char** argv) {
  Options o;
  auto value = [&](int& i) -> std::string {
    if (i + 1 >= argc) throw Error(std::string("option ") + argv[i] + " needs a value");
    return argv[++i];
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--method")
      o.method = value(i);
    else if (a == "--images")
      o.images = value(i);
    else if (a == "--model")
      o.model = value(i);
    else if (a == "--scale")
      o.scale = blort::parseNumber(value(i), "option " + a);
    else if (a == "--camera")
      o.camera = value(i);
    else if (a == "--visp-xml")
      o.visp_xml = value(i);
    else if (a == "--init-pos")
      o.init_pos = value(i);
    else if (a == "--init-csv")
      o.init_csv = value(i);
    else if (a == "--out")
      o.out = value(i);
    else if (a == "--lines")
      o.lines = parsePositiveInt(value(i), a);
    else if (a == "--line-len")
      o.line_len = parsePositiveInt(value(i), a);
    else if (a == "--iterations")
      o.iterations = parsePositiveInt(value(i), a);
    else if (a == "--eps")
      o.eps = blort::parseNumber(value(i), "option " + a);
    else if (a == "--max-frames")
      o.max_frames = parsePositiveInt(value(i), a);
    else if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else {
      throw Error("unknown option '" + a + "'");
    }
  }
  if (o.method != "rapid" && o.method != "ols" && o.method != "gos")
    throw Error("option --method: '" + o.method + "' is not rapid, ols or gos");
  if (o.images.empty() || o.model.empty() || o.out.empty())
    throw Error("--images, --model and --out are required");
  if (o.camera.empty() == o.visp_xml.empty())
    throw Error("give exactly one of --camera, --visp-xml");
  if (o.init_pos.empty() == o.init_csv.empty())
    throw Error("give exactly one of --init-pos, --init-csv");
  if (!(o.scale > 0)) throw Error("option --scale: must be positive");
  if (!(o.eps >= 0)) throw Error("option --eps: must be >= 0");
  return o;
}

/// The mesh as rapid wants it: 3D points (CV_32FC3, N x 1) and triangles (CV_32SC3, M x 1).
struct RapidMesh {
  cv::Mat points, triangles;
};

RapidMesh toRapidMesh(const blort::Mesh& mesh) {
  if (mesh.vertices.empty() || mesh.triangles.empty())
    throw Error(mesh.name + ": model has no triangles");
  RapidMesh r;
  r.points.create(static_cast<int>(mesh.vertices.size()), 1, CV_32FC3);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f& v = mesh.vertices[i];
    r.points.at<cv::Vec3f>(static_cast<int>(i)) = cv::Vec3f(v.x(), v.y(), v.z());
  }
  r.triangles.create(static_cast<int>(mesh.triangles.size()), 1, CV_32SC3);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    r.triangles.at<cv::Vec3i>(static_cast<int>(t)) =
        cv::Vec3i(static_cast<int>(tri[0]), static_cast<int>(tri[1]), static_cast<int>(tri[2]));
  }
  return r;
}

cv::Ptr<cv::rapid::Tracker> makeTracker(const std::string& method, const RapidMesh& m) {
  // Histogram bins / Sobel threshold: OpenCV's documented defaults for each tracker.
  if (method == "rapid") return cv::rapid::Rapid::create(m.points, m.triangles);
  if (method == "ols") return cv::rapid::OLSTracker::create(m.points, m.triangles);
  return cv::rapid::GOSTracker::create(m.points, m.triangles);
}

blort::Isometry3d firstPose(const std::string& csv) {
  const std::vector<blort::PoseRow> rows = blort::readPoseCsv(csv);
  if (rows.empty()) throw Error(csv + ": no pose rows (need the initial pose in the first row)");
  return rows.front().camera_T_object;
}

bool isPattern(const std::string& path) { return path.find('%') != std::string::npos; }

cv::VideoCapture openImages(const std::string& path) {
  cv::VideoCapture capture;
  try {
    capture.open(path, isPattern(path) ? cv::CAP_IMAGES : cv::CAP_ANY);
  } catch (const cv::Exception&) {
  }
  if (!capture.isOpened())
    throw Error(path + ": cannot open images (not a video or image pattern)");
  return capture;
}

/// rvec/tvec (CV_64F 3x1) of camera_T_object and back.
void toRodrigues(const blort::Isometry3d& camera_T_object, cv::Mat& rvec, cv::Mat& tvec) {
  cv::Mat R;
  const Eigen::Matrix3d rotation = camera_T_object.linear();
  cv::eigen2cv(rotation, R);
  cv::Rodrigues(R, rvec);
  tvec = (cv::Mat_<double>(3, 1) << camera_T_object.translation().x(),
          camera_T_object.translation().y(), camera_T_object.translation().z());
}

blort::Isometry3d fromRodrigues(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d rotation;
  cv::cv2eigen(R, rotation);
  blort::Isometry3d camera_T_object = blort::Isometry3d::Identity();
  camera_T_object.linear() = rotation;
  camera_T_object.translation() =
      Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  return camera_T_object;
}

bool finite(const cv::Mat& m) { return cv::checkRange(m); }

/// Frame in the colour format each tracker expects: RAPID's Sobel search works on grey values,
/// OLS/GOS build colour histograms of foreground and background and need BGR.
void convertFrame(const cv::Mat& frame, const std::string& method, cv::Mat& out) {
  const bool want_grey = method == "rapid";
  if (frame.channels() == 1) {
    if (want_grey)
      out = frame;
    else
      cv::cvtColor(frame, out, cv::COLOR_GRAY2BGR);
  } else {
    if (want_grey)
      cv::cvtColor(frame, out, cv::COLOR_BGR2GRAY);
    else
      out = frame;
  }
}

int run(const Options& o) {
  blort::MeshLoadOptions load;
  load.scale = o.scale;
  const RapidMesh mesh = toRapidMesh(blort::loadMesh(o.model, load));
  const blort::Isometry3d initial =
      o.init_pos.empty() ? firstPose(o.init_csv) : blort::readVispPos(o.init_pos);

  cv::VideoCapture images = openImages(o.images);
  cv::Mat frame;
  if (!images.read(frame) || frame.empty()) throw Error(o.images + ": no frames could be read");
  const blort::Camera camera = o.camera.empty()
                                   ? blort::Camera::fromVispXml(o.visp_xml, frame.cols, frame.rows)
                                   : blort::Camera::fromFile(o.camera);
  if (camera.hasDistortion())
    std::fprintf(stderr,
                 "blort_rapid_peer: warning: distortion ignored (rapid takes a pinhole K)\n");
  cv::Mat K;
  cv::eigen2cv(camera.K(), K);

  std::ofstream out(o.out);
  if (!out) throw Error(o.out + ": cannot open output CSV for writing");
  out << "frame,tx,ty,tz,qx,qy,qz,qw,ms\n";

  cv::Ptr<cv::rapid::Tracker> tracker = makeTracker(o.method, mesh);
  const cv::TermCriteria termcrit(cv::TermCriteria::MAX_ITER | cv::TermCriteria::EPS, o.iterations,
                                  o.eps);
  cv::Mat rvec, tvec, input;
  toRodrigues(initial, rvec, tvec);
  blort::Isometry3d camera_T_object = initial;
  double total_ms = 0, ratio_sum = 0;
  long frames = 0, diverged = 0;
  for (long index = 0; !frame.empty(); ++index) {
    if (o.max_frames > 0 && index >= o.max_frames) break;
    if (frame.cols != camera.width() || frame.rows != camera.height())
      throw Error(o.images + ": frame " + std::to_string(index) + " is " +
                  std::to_string(frame.cols) + "x" + std::to_string(frame.rows) + ", camera is " +
                  std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
    convertFrame(frame, o.method, input);
    const cv::Mat rvec_before = rvec.clone(), tvec_before = tvec.clone();
    const auto t0 = std::chrono::steady_clock::now();
    float ratio = 0;
    bool threw = false;
    try {
      ratio = tracker->compute(input, o.lines, o.line_len, K, rvec, tvec, termcrit);
    } catch (const cv::Exception&) {
      threw = true;  // e.g. the silhouette left the image: no usable control points
    }
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    // A failed or degenerate solve (exception, NaN, behind the camera) keeps the previous
    // estimate (the row is still written: the tracker has no "lost" output); the tracker's
    // state is reset so it does not keep histograms of a bogus pose.
    if (threw || !finite(rvec) || !finite(tvec) || !(tvec.at<double>(2) > 0)) {
      rvec = rvec_before;
      tvec = tvec_before;
      tracker->clearState();
      ++diverged;
    }
    camera_T_object = fromRodrigues(rvec, tvec);
    char ms_text[32];
    std::snprintf(ms_text, sizeof ms_text, "%.4f", ms);
    out << index << ',' << blort::formatPose(camera_T_object) << ',' << ms_text << '\n';
    total_ms += ms;
    ratio_sum += ratio;
    ++frames;
    if (!images.read(frame)) break;
  }
  out.flush();
  if (!out) throw Error(o.out + ": write failed");
  const double mean = frames > 0 ? total_ms / frames : 0.0;
  std::printf(
      "method=%s frames=%ld mean_ms_per_frame=%.3f fps=%.1f mean_match_ratio=%.3f "
      "diverged=%ld out=%s\n",
      o.method.c_str(), frames, mean, mean > 0 ? 1000.0 / mean : 0.0,
      frames > 0 ? ratio_sum / frames : 0.0, diverged, o.out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parseArgs(argc, argv));
  } catch (const blort::Error& e) {
    std::cerr << "blort_rapid_peer: error: " << e.what() << "\n";
    return 1;
  } catch (const cv::Exception& e) {
    std::cerr << "blort_rapid_peer: error: OpenCV: " << e.what() << "\n";
    return 1;
  }
}
