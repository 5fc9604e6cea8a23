#include "blort/core/camera.h"

#include <cmath>
#include <fstream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "blort/core/config_file.h"
#include "blort/core/error.h"

namespace blort {

Camera::Camera(int width, int height, const Eigen::Matrix3d& K,
               const std::vector<double>& distortion)
    : width_(width), height_(height), K_(K), distortion_(distortion) {
  if (width <= 0 || height <= 0) throw Error("camera: image size must be positive");
  if (!K.allFinite() || !(K(0, 0) > 0) || !(K(1, 1) > 0))
    throw Error("camera: camera_matrix must be finite with positive focal lengths");
  for (double d : distortion)
    if (!std::isfinite(d)) throw Error("camera: distortion coefficients must be finite");
}

bool Camera::hasDistortion() const {
  for (double d : distortion_)
    if (d != 0.0) return true;
  return false;
}

namespace {

/// An OpenCV matrix node (!!opencv-matrix) or a plain YAML list of numbers (as a 1xN row).
cv::Mat readMatrixOrList(const cv::FileNode& node) {
  cv::Mat m;
  if (node.isSeq()) {
    std::vector<double> values;
    node >> values;
    m = cv::Mat(values, true).reshape(1, 1);
  } else {
    node >> m;
  }
  return m;
}

}  // namespace

Camera Camera::fromFile(const std::string& path) {
  // OpenCV's calibration output, its XML form, or the same keys as hand-written YAML.
  const cv::FileStorage fs = openConfigForRead(path, "camera file");
  auto require = [&](const char* key) {
    cv::FileNode node = fs[key];
    if (node.empty()) throw Error(path + ": camera file lacks '" + key + "'");
    return node;
  };
  int width = 0, height = 0;
  cv::Mat K, dist;
  try {
    require("image_width") >> width;
    require("image_height") >> height;
    K = readMatrixOrList(require("camera_matrix"));
    if (K.total() == 9) K = K.reshape(1, 3);  // a plain list of 9, row by row
    if (!fs["distortion_coefficients"].empty())
      dist = readMatrixOrList(fs["distortion_coefficients"]);
  } catch (const cv::Exception& e) {
    throw Error(path + ": malformed camera file: " + e.err);
  }
  if (K.rows != 3 || K.cols != 3) throw Error(path + ": camera_matrix must be 3x3");
  K.convertTo(K, CV_64F);
  Eigen::Matrix3d k;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k(r, c) = K.at<double>(r, c);
  std::vector<double> d;
  if (!dist.empty()) {
    dist.convertTo(dist, CV_64F);
    d.assign(dist.begin<double>(), dist.end<double>());
  }
  try {
    return Camera(width, height, k, d);
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
}

Camera Camera::fromVispXml(const std::string& path, int width, int height) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open ViSP camera XML");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  // The first <tag>number</tag> in the file (ViSP writes the intrinsics only once, in <camera>).
  auto value = [&](const std::string& tag) {
    const std::string open = "<" + tag + ">", close = "</" + tag + ">";
    const size_t begin = text.find(open);
    const size_t end = begin == std::string::npos ? begin : text.find(close, begin);
    if (end == std::string::npos) throw Error(path + ": no <" + tag + "> in <camera>");
    const std::string number = text.substr(begin + open.size(), end - begin - open.size());
    try {
      size_t used = 0;
      const double v = std::stod(number, &used);
      if (number.find_first_not_of(" \t\r\n", used) != std::string::npos)
        throw std::invalid_argument("");
      return v;
    } catch (const std::exception&) {
      throw Error(path + ": <" + tag + "> is not a number");
    }
  };
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = value("px");
  k(1, 1) = value("py");
  k(0, 2) = value("u0");
  k(1, 2) = value("v0");
  return Camera(width, height, k);
}

void Camera::save(const std::string& path) const {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw Error(path + ": cannot write camera file");
  cv::Mat K(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = K_(r, c);
  fs << "image_width" << width_ << "image_height" << height_ << "camera_matrix" << K;
  cv::Mat dist(1, static_cast<int>(distortion_.size()), CV_64F);
  for (size_t i = 0; i < distortion_.size(); ++i)
    dist.at<double>(0, static_cast<int>(i)) = distortion_[i];
  if (distortion_.empty()) dist = cv::Mat::zeros(1, 5, CV_64F);
  fs << "distortion_coefficients" << dist;
}

Eigen::Matrix4f Camera::glProjection(double near_m, double far_m) const {
  // Maps camera-frame (x right, y down, z forward) points to clip space such that NDC x=-1 is
  // image column 0 and NDC y=-1 is image row 0; reading the framebuffer bottom-up then yields
  // rows in image order. Depth is the usual OpenGL perspective depth in [-1, 1].
  const double w = width_, h = height_;
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  P(0, 0) = 2.0 * fx() / w;
  P(0, 2) = 2.0 * (cx() + 0.5) / w - 1.0;  // pixel centres at integer coordinates
  P(1, 1) = 2.0 * fy() / h;
  P(1, 2) = 2.0 * (cy() + 0.5) / h - 1.0;
  P(2, 2) = (far_m + near_m) / (far_m - near_m);
  P(2, 3) = -2.0 * far_m * near_m / (far_m - near_m);
  P(3, 2) = 1.0;
  return P.cast<float>();
}

Camera Camera::scaled(double s) const {
  Eigen::Matrix3d k = K_;
  k.row(0) *= s;
  k.row(1) *= s;
  // Pixel centres stay aligned: (u + 0.5) * s - 0.5.
  k(0, 2) = (K_(0, 2) + 0.5) * s - 0.5;
  k(1, 2) = (K_(1, 2) + 0.5) * s - 0.5;
  return Camera(std::max(1, static_cast<int>(std::lround(width_ * s))),
                std::max(1, static_cast<int>(std::lround(height_ * s))), k, distortion_);
}

Undistorter::Undistorter(const Camera& camera)
    : width_(camera.width()), height_(camera.height()), identity_(!camera.hasDistortion()) {
  if (identity_) return;
  cv::Mat K(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = camera.K()(r, c);
  cv::Mat dist(camera.distortion(), true);
  // The undistorted image keeps the same K, so the tracker projects with the pinhole model.
  cv::initUndistortRectifyMap(K, dist, cv::Mat(), K, cv::Size(width_, height_), CV_16SC2, map1_,
                              map2_);
}

void Undistorter::apply(const cv::Mat& frame, cv::Mat& undistorted) const {
  if (frame.cols != width_ || frame.rows != height_)
    throw Error("frame is " + std::to_string(frame.cols) + "x" + std::to_string(frame.rows) +
                " but the camera expects " + std::to_string(width_) + "x" +
                std::to_string(height_));
  if (identity_) {
    undistorted = frame;
    return;
  }
  cv::remap(frame, undistorted, map1_, map2_, cv::INTER_LINEAR);
}

}  // namespace blort
