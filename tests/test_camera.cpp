// Camera files, projection conventions, undistortion and pose text formats.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "blort/core/camera.h"
#include "blort/core/error.h"
#include "blort/core/pose_io.h"

using namespace blort;
namespace fs = std::filesystem;

namespace {
fs::path tempDir() {
  fs::path dir = fs::temp_directory_path() / ("blort_test_camera_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}
void writeText(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }
Camera testCamera() {
  Eigen::Matrix3d K;
  K << 500, 0, 320, 0, 510, 240, 0, 0, 1;
  return Camera(640, 480, K, {0.1, -0.05, 0.001, 0.002, 0});
}
}  // namespace

TEST(Camera, YamlRoundTrip) {
  const fs::path file = tempDir() / "cam.yaml";
  testCamera().save(file.string());
  const Camera back = Camera::fromFile(file.string());
  EXPECT_EQ(back.width(), 640);
  EXPECT_EQ(back.height(), 480);
  EXPECT_DOUBLE_EQ(back.fy(), 510);
  ASSERT_EQ(back.distortion().size(), 5u);
  EXPECT_DOUBLE_EQ(back.distortion()[0], 0.1);
  EXPECT_TRUE(back.hasDistortion());
}

TEST(Camera, HandWrittenYamlWithPlainListsReads) {
  // No OpenCV "%YAML:1.0" line and no !!opencv-matrix: what people type for a known camera.
  const fs::path file = tempDir() / "hand.yaml";
  writeText(file,
            "# my camera\nimage_width: 640\nimage_height: 480\n"
            "camera_matrix: [510, 0, 321.5, 0, 512, 239.5, 0, 0, 1]\n"
            "distortion_coefficients: [0.1, -0.05, 0, 0, 0]\n");
  const Camera c = Camera::fromFile(file.string());
  EXPECT_EQ(c.width(), 640);
  EXPECT_DOUBLE_EQ(c.fx(), 510);
  EXPECT_DOUBLE_EQ(c.fy(), 512);
  EXPECT_DOUBLE_EQ(c.cx(), 321.5);
  EXPECT_DOUBLE_EQ(c.cy(), 239.5);
  ASSERT_EQ(c.distortion().size(), 5u);
  EXPECT_DOUBLE_EQ(c.distortion()[1], -0.05);
  writeText(file, "image_width: 640\nimage_height: 480\ncamera_matrix: [510, 0, 321.5]\n");
  EXPECT_THROW(Camera::fromFile(file.string()), Error);  // 3 numbers are no 3x3 matrix
}

TEST(Camera, BadFilesNameTheFileAndTheProblem) {
  const fs::path dir = tempDir();
  try {
    Camera::fromFile((dir / "missing.yaml").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.yaml"), std::string::npos);
  }
  writeText(dir / "garbage.yaml", "\x01\x02 not yaml {{{");
  EXPECT_THROW(Camera::fromFile((dir / "garbage.yaml").string()), Error);
  EXPECT_THROW(Camera::fromFile(dir.string()), Error);  // a directory is no file
  writeText(dir / "nok.yaml", "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n");
  try {
    Camera::fromFile((dir / "nok.yaml").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("camera_matrix"), std::string::npos);
  }
}

TEST(Camera, RejectsNonPositiveFocalLength) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = 0;
  EXPECT_THROW(Camera(640, 480, K), Error);
}

TEST(Camera, GlProjectionMapsPixelCentres) {
  const Camera cam = testCamera();
  const Eigen::Matrix4f P = cam.glProjection(0.1, 2.0);
  const Eigen::Vector3d p(0.05, -0.02, 0.7);
  const Eigen::Vector4f clip = P * Eigen::Vector4f(p.x(), p.y(), p.z(), 1);
  const Eigen::Vector2d uv = cam.project(p);
  // Window coordinate x = (ndc+1)/2*w equals u + 0.5 (the centre of pixel u).
  EXPECT_NEAR((clip.x() / clip.w() + 1) * 0.5 * 640, uv.x() + 0.5, 1e-3);
  EXPECT_NEAR((clip.y() / clip.w() + 1) * 0.5 * 480, uv.y() + 0.5, 1e-3);
  const Eigen::Vector4f near_clip = P * Eigen::Vector4f(0, 0, 0.1f, 1);
  EXPECT_NEAR(near_clip.z() / near_clip.w(), -1.0, 1e-5);
}

TEST(Camera, ScaledKeepsPixelCentres) {
  const Camera half = testCamera().scaled(0.5);
  const Eigen::Vector3d p(0.05, -0.02, 0.7);
  const Eigen::Vector2d full = testCamera().project(p), h = half.project(p);
  EXPECT_NEAR((h.x() + 0.5) * 2, full.x() + 0.5, 1e-9);
  EXPECT_EQ(half.width(), 320);
}

TEST(Undistorter, IdentityWithoutDistortionAndSizeCheck) {
  Eigen::Matrix3d K;
  K << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  const Undistorter none(Camera(640, 480, K));
  cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(1, 2, 3)), out;
  none.apply(frame, out);
  EXPECT_EQ(out.data, frame.data);
  cv::Mat wrong(100, 100, CV_8UC3);
  EXPECT_THROW(none.apply(wrong, out), Error);
}

TEST(Undistorter, StraightensDistortedPoints) {
  const Camera cam = testCamera();
  cv::Mat frame(480, 640, CV_8UC1, cv::Scalar(0)), out;
  // Draw a dot where a known undistorted point lands after distortion.
  const cv::Mat K = (cv::Mat_<double>(3, 3) << 500, 0, 320, 0, 510, 240, 0, 0, 1);
  const std::vector<cv::Point3d> obj = {{0.2, 0.15, 1.0}};
  std::vector<cv::Point2d> distorted;
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, cam.distortion(), distorted);
  cv::circle(frame, cv::Point(cvRound(distorted[0].x), cvRound(distorted[0].y)), 2, 255, -1);
  Undistorter(cam).apply(frame, out);
  cv::Point max_loc;
  cv::minMaxLoc(out, nullptr, nullptr, nullptr, &max_loc);
  const Eigen::Vector2d ideal = cam.project({0.2, 0.15, 1.0});
  EXPECT_NEAR(max_loc.x, ideal.x(), 2.0);
  EXPECT_NEAR(max_loc.y, ideal.y(), 2.0);
}

TEST(PoseIo, CsvRoundTripAndErrors) {
  const fs::path dir = tempDir();
  const Isometry3d t = makeTransform({0.01, -0.02, 0.5}, Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2));
  writeText(dir / "p.csv",
            "frame,tx,ty,tz,qx,qy,qz,qw,confidence,state\n7," + formatPose(t) + ",0.8,OK\n");
  const auto rows = readPoseCsv((dir / "p.csv").string());
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].frame, 7);
  EXPECT_LT((rows[0].camera_T_object.matrix() - t.matrix()).norm(), 1e-7);
  ASSERT_EQ(rows[0].extra.size(), 2u);
  EXPECT_EQ(rows[0].extra[1], "OK");
  writeText(dir / "bad.csv", "frame,tx,ty,tz,qx,qy,qz,qw\n0,1,2,nan,0,0,0,1\n");
  try {
    readPoseCsv((dir / "bad.csv").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv:2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parsePoseString("1,2,3"), Error);
  EXPECT_THROW(parsePoseString("0,0,0.5,0,0,0,0"), Error);
}

TEST(PoseIo, VispPos) {
  const fs::path dir = tempDir();
  writeText(dir / "c.pos", "0.1\n0.2\n0.5\n0\n0\n1.5707963267948966\n");
  const Isometry3d t = readVispPos((dir / "c.pos").string());
  EXPECT_NEAR(t.translation().z(), 0.5, 1e-12);
  EXPECT_NEAR((t.linear() * Eigen::Vector3d::UnitX()).y(), 1.0, 1e-9);
  writeText(dir / "short.pos", "0.1 0.2\n");
  EXPECT_THROW(readVispPos((dir / "short.pos").string()), Error);
}
