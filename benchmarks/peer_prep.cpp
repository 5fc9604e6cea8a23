// blort_peer_prep: writes the inputs the peer trackers need for a generated sequence, so that
// blort, ViSP and OpenCV rapid all see the same object, camera and initial pose (peers.sh).
//
//   blort_peer_prep model --shape box|cylinder --seed S --obj M.obj --cao M.cao
//       box 9x6x4 cm or cylinder r 3.5 cm x 10 cm (32 sides), both centred at the origin, with
//       blort's procedural texture (seed S); M.obj is what `blort generate --model` renders and
//       blort/rapid track, M.cao the same geometry for ViSP (box: 6 polygons; cylinder: ViSP's
//       analytic cylinder plus two cap circles, so no false edges between the 32 side facets).
//   blort_peer_prep visp-config --camera camera.yaml --out visp.xml
//       ViSP vpMbGenericTracker XML: the camera's intrinsics plus the moving-edge / KLT / face
//       settings listed in kVispSettings.
//   blort_peer_prep pos --csv groundtruth.csv --out init.pos
//       first row of a pose CSV as a ViSP .pos (tx ty tz thetaux thetauy thetauz).
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/synth/sequence.h"

namespace {

using blort::Error;

const char* kUsage =
    "usage: blort_peer_prep model --shape box|cylinder [--seed S] --obj M.obj --cao M.cao\n"
    "       blort_peer_prep visp-config --camera camera.yaml --out visp.xml\n"
    "       blort_peer_prep pos --csv groundtruth.csv --out init.pos\n";

const Eigen::Vector3f kBoxExtents(0.09f, 0.06f, 0.04f);             // metres, like `blort generate`
constexpr float kCylinderRadius = 0.035f, kCylinderHeight = 0.10f;  // metres
constexpr int kCylinderSegments = 32;

// ViSP tracker settings for the generated 640x480 sequences. Moving edges: 5x5 masks in 180
// orientations, search range +-10 px (objects move up to ~20 px per frame in bursts at 0.35 m),
// one sample every 4 px. KLT: up to 300 Harris features, 5x5 window, 3 pyramid levels. Faces
// appear at < 65 deg and disappear at > 75 deg incidence; clipping 5 cm..2 m.
const char* kVispSettings =
    "  <ecm>\n"
    "    <mask><size>5</size><nb_mask>180</nb_mask></mask>\n"
    "    <range><tracking>10</tracking></range>\n"
    "    <contrast><edge_threshold>5000</edge_threshold><mu1>0.5</mu1><mu2>0.5</mu2></contrast>\n"
    "    <sample><step>4</step></sample>\n"
    "  </ecm>\n"
    "  <klt>\n"
    "    <mask_border>5</mask_border><max_features>300</max_features>\n"
    "    <window_size>5</window_size><quality>0.01</quality><min_distance>5</min_distance>\n"
    "    <harris>0.01</harris><size_block>3</size_block><pyramid_lvl>3</pyramid_lvl>\n"
    "  </klt>\n"
    "  <face>\n"
    "    <angle_appear>65</angle_appear><angle_disappear>75</angle_disappear>\n"
    "    <near_clipping>0.05</near_clipping><far_clipping>2.0</far_clipping>\n"
    "    <fov_clipping>1</fov_clipping>\n"
    "  </face>\n";

/// value of `--key value` among argv[first..], or "" when absent.
std::string option(int argc, char** argv, int first, const std::string& key) {
  for (int i = first; i < argc; ++i) {
    if (argv[i] != "--" + key) continue;
    if (i + 1 >= argc) throw Error("option --" + key + " needs a value");
    return argv[i + 1];
  }
  return "";
}

std::string required(int argc, char** argv, int first, const std::string& key) {
  const std::string v = option(argc, argv, first, key);
  if (v.empty()) throw Error("missing --" + key);
  return v;
}

std::ofstream openOut(const std::string& path) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot open for writing");
  return out;
}

void closeOut(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw Error(path + ": write failed");
}

// Box corners are indexed like makeBox: bit 0 -> +x, bit 1 -> +y, bit 2 -> +z. Faces are listed
// counter-clockwise seen from outside (ViSP's visibility test needs the outward normal).
void writeBoxCao(const std::string& path) {
  std::ofstream out = openOut(path);
  const Eigen::Vector3f h = 0.5f * kBoxExtents;
  out << "V1\n# 3D points\n8\n";
  for (int i = 0; i < 8; ++i)
    out << (i & 1 ? h.x() : -h.x()) << ' ' << (i & 2 ? h.y() : -h.y()) << ' '
        << (i & 4 ? h.z() : -h.z()) << '\n';
  out << "# 3D lines\n0\n# Faces from 3D lines\n0\n# Faces from 3D points\n6\n"
         "4 0 4 6 2\n4 1 3 7 5\n4 0 1 5 4\n4 2 6 7 3\n4 0 2 3 1\n4 4 5 7 6\n"
         "# 3D cylinders\n0\n# 3D circles\n0\n";
  closeOut(out, path);
}

void writeCylinderCao(const std::string& path) {
  std::ofstream out = openOut(path);
  const float r = kCylinderRadius, z = 0.5f * kCylinderHeight;
  // Points: axis ends 0, 1; two rim points per cap (2, 3 bottom; 4, 5 top) fix each circle's plane.
  out << "V1\n# 3D points\n6\n"
      << "0 0 " << -z << "\n0 0 " << z << '\n'
      << r << " 0 " << -z << "\n0 " << r << ' ' << -z << '\n'
      << r << " 0 " << z << "\n0 " << r << ' ' << z << '\n'
      << "# 3D lines\n0\n# Faces from 3D lines\n0\n# Faces from 3D points\n0\n"
      << "# 3D cylinders\n1\n0 1 " << r << '\n'
      << "# 3D circles: radius centre p1 p2\n2\n"
      << r << " 0 2 3\n"
      << r << " 1 4 5\n";
  closeOut(out, path);
}

int runModel(int argc, char** argv) {
  const std::string shape = required(argc, argv, 2, "shape");
  const std::string seed_text = option(argc, argv, 2, "seed");
  unsigned seed = 1;
  if (!seed_text.empty()) {
    size_t used = 0;
    try {
      seed = static_cast<unsigned>(std::stoul(seed_text, &used));
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != seed_text.size())
      throw Error("option --seed: '" + seed_text + "' is not a non-negative integer");
  }
  const std::string obj = required(argc, argv, 2, "obj"), cao = required(argc, argv, 2, "cao");
  blort::Mesh mesh;
  if (shape == "box") {
    mesh = blort::makeBox(kBoxExtents, blort::synth::makeBoxTexture(kBoxExtents, seed));
    writeBoxCao(cao);
  } else if (shape == "cylinder") {
    mesh = blort::makeCylinder(kCylinderRadius, kCylinderHeight, kCylinderSegments,
                               blort::synth::makeCylinderTexture(seed));
    writeCylinderCao(cao);
  } else {
    throw Error("option --shape: '" + shape + "' is not box or cylinder");
  }
  mesh.name = shape;
  blort::saveMeshObj(mesh, obj);
  return 0;
}

int runVispConfig(int argc, char** argv) {
  const std::string camera_path = required(argc, argv, 2, "camera");
  const std::string path = required(argc, argv, 2, "out");
  const blort::Camera camera = blort::Camera::fromFile(camera_path);
  if (camera.hasDistortion())
    throw Error(camera_path + ": has distortion; ViSP's XML <camera> here is pinhole only");
  std::ofstream out = openOut(path);
  char cam[256];
  std::snprintf(cam, sizeof cam,
                "  <camera><u0>%.9g</u0><v0>%.9g</v0><px>%.9g</px><py>%.9g</py></camera>\n",
                camera.cx(), camera.cy(), camera.fx(), camera.fy());
  out << "<?xml version=\"1.0\"?>\n<conf>\n" << kVispSettings << cam << "</conf>\n";
  closeOut(out, path);
  return 0;
}

int runPos(int argc, char** argv) {
  const std::string csv = required(argc, argv, 2, "csv"), path = required(argc, argv, 2, "out");
  const std::vector<blort::PoseRow> rows = blort::readPoseCsv(csv);
  if (rows.empty()) throw Error(csv + ": no pose rows");
  const blort::Isometry3d camera_T_object = rows.front().camera_T_object;
  const Eigen::AngleAxisd aa(camera_T_object.linear());
  const Eigen::Vector3d theta_u = aa.angle() * aa.axis();
  const Eigen::Vector3d t = camera_T_object.translation();
  std::ofstream out = openOut(path);
  char text[256];
  std::snprintf(text, sizeof text, "%.12g\n%.12g\n%.12g\n%.12g\n%.12g\n%.12g\n", t.x(), t.y(),
                t.z(), theta_u.x(), theta_u.y(), theta_u.z());
  out << text;
  closeOut(out, path);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string cmd = argc > 1 ? argv[1] : "";
    if (cmd == "model") return runModel(argc, argv);
    if (cmd == "visp-config") return runVispConfig(argc, argv);
    if (cmd == "pos") return runPos(argc, argv);
    if (cmd == "-h" || cmd == "--help") {
      std::cout << kUsage;
      return 0;
    }
    std::cerr << kUsage;
    return 2;
  } catch (const blort::Error& e) {
    std::cerr << "blort_peer_prep: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "blort_peer_prep: error: " << e.what() << "\n";
    return 1;
  }
}
