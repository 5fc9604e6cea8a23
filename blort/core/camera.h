#pragma once
// Pinhole camera with OpenCV distortion, loaded from OpenCV calibration YAML.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>

namespace blort {

/// Pinhole intrinsics (pixels) with OpenCV distortion coefficients and image size.
class Camera {
 public:
  /// Throws blort::Error if size or focal lengths are not positive or values not finite.
  Camera(int width, int height, const Eigen::Matrix3d& K,
         const std::vector<double>& distortion = {});

  /// Reads OpenCV FileStorage YAML/XML: image_width, image_height, camera_matrix,
  /// distortion_coefficients (optional). Throws naming the file and the missing field.
  static Camera fromFile(const std::string& path);
  /// Reads a ViSP tracker XML (<camera><u0><v0><px><py>) with the given image size.
  static Camera fromVispXml(const std::string& path, int width, int height);
  /// Writes OpenCV FileStorage YAML.
  void save(const std::string& path) const;

  int width() const { return width_; }
  int height() const { return height_; }
  const Eigen::Matrix3d& K() const { return K_; }
  double fx() const { return K_(0, 0); }
  double fy() const { return K_(1, 1); }
  double cx() const { return K_(0, 2); }
  double cy() const { return K_(1, 2); }
  const std::vector<double>& distortion() const { return distortion_; }
  bool hasDistortion() const;

  /// Projects a camera-frame point (z > 0) to pixel coordinates of the undistorted image.
  Eigen::Vector2d project(const Eigen::Vector3d& point_in_camera) const {
    return {fx() * point_in_camera.x() / point_in_camera.z() + cx(),
            fy() * point_in_camera.y() / point_in_camera.z() + cy()};
  }
  /// OpenGL projection matrix for this camera with OpenCV axes (x right, y down, z forward)
  /// rendering into a framebuffer whose row 0 is image row 0. near/far in metres.
  Eigen::Matrix4f glProjection(double near_m, double far_m) const;
  /// Same camera with the image scaled by s (intrinsics and size).
  Camera scaled(double s) const;

 private:
  int width_, height_;
  Eigen::Matrix3d K_;
  std::vector<double> distortion_;
};

/// Removes lens distortion with a map precomputed once (cv::initUndistortRectifyMap); frames
/// without distortion pass through untouched.
class Undistorter {
 public:
  explicit Undistorter(const Camera& camera);
  /// Throws blort::Error if the frame size differs from the camera's.
  void apply(const cv::Mat& frame, cv::Mat& undistorted) const;

 private:
  int width_, height_;
  bool identity_;
  cv::Mat map1_, map2_;
};

}  // namespace blort
