#include "support/playground.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "blort/core/error.h"
#include "blort/core/math_constants.h"
#include "blort/detector/lifting.h"
#include "blort/gl/renderer.h"
#include "blort/synth/sequence.h"

namespace blort::test {
namespace {

Isometry3d lookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d f = (target - position).normalized();
  const Eigen::Vector3d x = f.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = f.cross(x);
  Isometry3d T = Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = f;
  T.translation() = position;
  return T;
}

bool insideAllFrames(const PlaygroundScene& s, const PlayObject& o, double margin) {
  for (const Isometry3d& w_T_c : s.world_T_camera) {
    const Isometry3d c_T_w = w_T_c.inverse();
    for (const Eigen::Vector3d& p : outlinePoints(o)) {
      const Eigen::Vector3d pc = c_T_w * p;
      if (pc.z() < 0.05) return false;
      const Eigen::Vector2d uv = s.camera.project(pc);
      if (uv.x() < margin || uv.y() < margin || uv.x() > s.camera.width() - 1 - margin ||
          uv.y() > s.camera.height() - 1 - margin)
        return false;
    }
  }
  return true;
}

double footprintRadius(const PlayObject& o) {
  return o.shape == PlayShape::Cuboid ? 0.5 * o.dimensions.head<2>().norm() : o.dimensions.x();
}

/// Table-top texture: fine grain (wood or fabric) at moderate contrast, plus flat distractors
/// lying on it: sheets of paper, coasters, pens, printed text, a checker mat.
cv::Mat groundTexture(cv::RNG& rng) {
  const int N = 1024;
  const cv::Scalar base(rng.uniform(40, 120), rng.uniform(40, 130), rng.uniform(40, 140));
  cv::Mat small(N / 16, N / 4, CV_8UC3);
  for (int y = 0; y < small.rows; ++y)
    for (int x = 0; x < small.cols; ++x) {
      const double k = rng.uniform(0.9, 1.1);
      small.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uint8_t>(base[0] * k),
                                            cv::saturate_cast<uint8_t>(base[1] * k),
                                            cv::saturate_cast<uint8_t>(base[2] * k));
    }
  cv::Mat tex;
  cv::resize(small, tex, cv::Size(N, N), 0, 0, cv::INTER_CUBIC);
  const int distractors = rng.uniform(10, 18);
  for (int i = 0; i < distractors; ++i) {
    const cv::Point2f c(float(rng.uniform(0, N)), float(rng.uniform(0, N)));
    const cv::Scalar col(rng.uniform(20, 250), rng.uniform(20, 250), rng.uniform(20, 250));
    switch (rng.uniform(0, 5)) {
      case 0: {  // sheet / book cover
        cv::Point2f p[4];
        cv::RotatedRect(c, cv::Size2f(float(rng.uniform(60, 200)), float(rng.uniform(60, 200))),
                        float(rng.uniform(0.0, 180.0)))
            .points(p);
        std::vector<cv::Point> poly(p, p + 4);
        cv::fillConvexPoly(tex, poly, col, cv::LINE_AA);
        break;
      }
      case 1:  // coaster / plate
        cv::ellipse(tex, c, cv::Size(rng.uniform(20, 70), rng.uniform(20, 70)),
                    rng.uniform(0.0, 180.0), 0, 360, col, rng.uniform(0, 2) ? -1 : 3, cv::LINE_AA);
        break;
      case 2: {  // pen / cable
        const double a = rng.uniform(0.0, kPi), l = rng.uniform(60.0, 250.0);
        cv::line(tex, c, c + cv::Point2f(float(l * std::cos(a)), float(l * std::sin(a))), col,
                 rng.uniform(2, 7), cv::LINE_AA);
        break;
      }
      case 3:  // printed text
        cv::putText(tex, rng.uniform(0, 2) ? "BLORT notes" : "shopping list", c,
                    cv::FONT_HERSHEY_SIMPLEX, rng.uniform(0.6, 1.5), col, 2, cv::LINE_AA);
        break;
      default: {  // checker mat
        const int cell = rng.uniform(8, 20), n = rng.uniform(3, 7);
        for (int y = 0; y < n; ++y)
          for (int x = 0; x < n; ++x)
            if ((x + y) % 2)
              cv::rectangle(tex, cv::Rect(int(c.x) + x * cell, int(c.y) + y * cell, cell, cell),
                            col, cv::FILLED);
        break;
      }
    }
  }
  cv::GaussianBlur(tex, tex, cv::Size(), 0.8);
  return tex;
}

PlaygroundScene sceneFrame(const PlaygroundSpec& spec, cv::RNG& rng) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = spec.focal_px;
  K(0, 2) = (spec.width - 1) / 2.0;
  K(1, 2) = (spec.height - 1) / 2.0;
  PlaygroundScene s{Camera(spec.width, spec.height, K), {}, {}, {}, 2.4};
  const double height = spec.camera_height_m * rng.uniform(0.9, 1.1);
  const double tilt = (spec.tilt_deg + rng.uniform(-5.0, 5.0)) * kPi / 180;
  const double az0 = rng.uniform(0.0, 2 * kPi);
  const double dist = height / std::tan(tilt);
  for (int f = 0; f < spec.frames; ++f) {
    const double az = az0 + (spec.frames > 1 ? f / double(spec.frames - 1) - 0.5 : 0) *
                                spec.orbit_deg * kPi / 180;
    const double h = height * (1 + 0.04 * std::sin(1.3 * f));  // the camera bobs a little
    const Eigen::Vector3d pos(-dist * std::cos(az), -dist * std::sin(az), h);
    s.world_T_camera.push_back(lookAt(pos, Eigen::Vector3d(0, 0, 0)));
  }
  s.ground_texture = groundTexture(rng);
  return s;
}

}  // namespace

std::vector<Eigen::Vector3d> outlinePoints(const PlayObject& o) {
  std::vector<Eigen::Vector3d> pts;
  if (o.shape == PlayShape::Cuboid) {
    for (int k = 0; k < 8; ++k)
      pts.push_back(o.world_T_object * Eigen::Vector3d((k & 1 ? 0.5 : -0.5) * o.dimensions.x(),
                                                       (k & 2 ? 0.5 : -0.5) * o.dimensions.y(),
                                                       (k & 4 ? 0.5 : -0.5) * o.dimensions.z()));
  } else if (o.shape == PlayShape::Cone) {
    for (int k = 0; k < 24; ++k) {
      const double t = 2 * kPi * k / 24;
      pts.push_back(o.world_T_object * Eigen::Vector3d(o.dimensions.x() * std::cos(t),
                                                       o.dimensions.x() * std::sin(t),
                                                       -0.5 * o.dimensions.y()));
    }
    pts.push_back(o.world_T_object * Eigen::Vector3d(0, 0, 0.5 * o.dimensions.y()));
  } else {
    for (int k = 0; k < 24; ++k)
      for (double z : {-0.5, 0.5}) {
        const double t = 2 * kPi * k / 24;
        pts.push_back(o.world_T_object * Eigen::Vector3d(o.dimensions.x() * std::cos(t),
                                                         o.dimensions.x() * std::sin(t),
                                                         z * o.dimensions.y()));
      }
  }
  return pts;
}

PlaygroundScene makePlaygroundWith(const PlaygroundSpec& spec, std::vector<PlayObject> objects) {
  cv::RNG rng(uint64_t(spec.seed) * 7919 + 13);
  PlaygroundScene s = sceneFrame(spec, rng);
  s.objects = std::move(objects);
  return s;
}

PlaygroundScene makePlayground(const PlaygroundSpec& spec) {
  cv::RNG rng(uint64_t(spec.seed) * 7919 + 13);
  PlaygroundScene s = sceneFrame(spec, rng);
  for (int i = 0; i < spec.objects; ++i) {
    for (int attempt = 0; attempt < 300; ++attempt) {
      PlayObject o;
      const int kind = spec.cylinders ? rng.uniform(0, spec.cones ? 4 : 3) : rng.uniform(0, 2);
      if (kind == 0) {  // cube
        const double e = rng.uniform(0.05, 0.09);
        o.dimensions = Eigen::Vector3d(e, e, e);
      } else if (kind == 1) {  // box
        o.dimensions = Eigen::Vector3d(rng.uniform(0.04, 0.12), rng.uniform(0.04, 0.12),
                                       rng.uniform(0.04, 0.11));
      } else if (kind == 2) {
        o.shape = PlayShape::Cylinder;
        o.dimensions = Eigen::Vector3d(rng.uniform(0.025, 0.045), rng.uniform(0.06, 0.13), 0);
      } else {
        o.shape = PlayShape::Cone;
        o.dimensions = Eigen::Vector3d(rng.uniform(0.03, 0.05), rng.uniform(0.05, 0.11), 0);
      }
      o.textured = rng.uniform(0, 2) == 1 && o.shape != PlayShape::Cone;
      const double zc = o.shape == PlayShape::Cuboid ? o.dimensions.z() / 2 : o.dimensions.y() / 2;
      o.world_T_object = Isometry3d::Identity();
      o.world_T_object.linear() =
          Eigen::AngleAxisd(rng.uniform(0.0, 2 * kPi), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      o.world_T_object.translation() =
          Eigen::Vector3d(rng.uniform(-0.17, 0.17), rng.uniform(-0.2, 0.2), zc);
      bool ok = insideAllFrames(s, o, 12);
      for (const PlayObject& q : s.objects)
        ok &= (q.world_T_object.translation() - o.world_T_object.translation()).head<2>().norm() >
              footprintRadius(q) + footprintRadius(o) + 0.03;
      if (!ok) continue;
      const unsigned tex_seed = unsigned(rng.uniform(0, 1 << 30));
      // One colour: a grey from the texture seed, so the scene's random sequence is the same
      // either way. Otherwise the untextured mesh gives every face its own grey.
      const double grey = 90 + double(tex_seed % 131);
      const cv::Mat plain = spec.one_colour_plain
                                ? cv::Mat(64, 96, CV_8UC3, cv::Scalar(grey, grey, grey))
                                : cv::Mat();
      if (o.shape == PlayShape::Cuboid) {
        o.mesh = makeBox(
            o.dimensions.cast<float>(),
            o.textured ? synth::makeBoxTexture(o.dimensions.cast<float>(), tex_seed) : plain);
      } else if (o.shape == PlayShape::Cone) {
        // One colour of the seed's hue, Lambert-shaded (each facet its own grey would branch
        // the base rim's edgel chain at every facet border).
        o.mesh = detector::makeCone(float(o.dimensions.x()), float(o.dimensions.y()), 48);
        cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(double(tex_seed % 180), 170, 210)), bgr;
        cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
        o.mesh.texture = cv::Mat(16, 16, CV_8UC3, cv::Scalar(bgr.at<cv::Vec3b>(0, 0)));
        if (spec.one_colour_plain) o.mesh.texture = plain;
        o.mesh.face_textured.assign(o.mesh.face_textured.size(), true);
      } else {
        o.mesh = makeCylinder(float(o.dimensions.x()), float(o.dimensions.y()), 48,
                              o.textured ? synth::makeCylinderTexture(tex_seed) : plain);
      }
      s.objects.push_back(std::move(o));
      break;
    }
  }
  return s;
}

cv::Mat renderPlayground(gl::Context& context, const PlaygroundScene& scene, int index,
                         unsigned noise_seed) {
  if (index < 0 || index >= int(scene.world_T_camera.size()))
    throw Error("renderPlayground: frame index out of range");
  const Camera& cam = scene.camera;
  const Isometry3d camera_T_world = scene.world_T_camera[size_t(index)].inverse();
  // Ground: texture pixel (u, v) -> world (X, Y, 0) -> image, one exact homography.
  const int N = scene.ground_texture.cols;
  const double E = scene.ground_extent_m;
  Eigen::Matrix3d S;
  S << E / (N - 1), 0, -E / 2, 0, -E / (N - 1), E / 2, 0, 0, 1;
  Eigen::Matrix3d P;
  P.col(0) = camera_T_world.linear().col(0);
  P.col(1) = camera_T_world.linear().col(1);
  P.col(2) = camera_T_world.translation();
  const Eigen::Matrix3d H = cam.K() * P * S;
  cv::Mat Hcv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Hcv.at<double>(r, c) = H(r, c);
  cv::Mat ground;
  cv::warpPerspective(scene.ground_texture, ground, Hcv, cv::Size(cam.width(), cam.height()),
                      cv::INTER_AREA, cv::BORDER_CONSTANT, cv::Scalar(70, 75, 80));
  cv::Mat frame;
  ground.convertTo(frame, CV_32FC3);

  // Soft contact shadows: the footprints, darkened and blurred, shifted away from the light.
  cv::Mat shadow = cv::Mat::zeros(frame.size(), CV_32F);
  for (const PlayObject& o : scene.objects) {
    std::vector<cv::Point> poly;
    for (int k = 0; k < 32; ++k) {
      const double t = 2 * kPi * k / 32;
      Eigen::Vector3d p;
      if (o.shape == PlayShape::Cuboid) {
        const double c = std::cos(t), s = std::sin(t);
        const double m = std::max(std::fabs(c) / o.dimensions.x(), std::fabs(s) / o.dimensions.y());
        p = Eigen::Vector3d(0.55 * c / m, 0.55 * s / m, 0);
      } else {
        p = Eigen::Vector3d(1.1 * o.dimensions.x() * std::cos(t),
                            1.1 * o.dimensions.x() * std::sin(t), 0);
      }
      Eigen::Vector3d w = o.world_T_object * p;
      w.z() = 0;
      w += Eigen::Vector3d(0.01, 0.012, 0);
      const Eigen::Vector3d pc = camera_T_world * w;
      const Eigen::Vector2d uv = cam.project(pc);
      poly.emplace_back(cvRound(uv.x()), cvRound(uv.y()));
    }
    cv::fillPoly(shadow, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(1.0), cv::LINE_AA);
  }
  cv::GaussianBlur(shadow, shadow, cv::Size(), 5);
  cv::Mat keep = 1.0 - 0.4 * shadow, keep3;
  cv::merge(std::vector<cv::Mat>{keep, keep, keep}, keep3);
  frame = frame.mul(keep3);

  // Objects, far to near (they stand apart, so painter's order is exact enough).
  std::vector<size_t> order(scene.objects.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return (camera_T_world * scene.objects[a].world_T_object.translation()).z() >
           (camera_T_world * scene.objects[b].world_T_object.translation()).z();
  });
  const int ss = 2;
  const Camera cam_ss = cam.scaled(ss);
  const Eigen::Vector3d light_world = Eigen::Vector3d(-0.4, -0.3, 1.0).normalized();
  const bool bind = !context.isCurrent();
  if (bind) context.makeCurrent();
  for (size_t k : order) {
    const PlayObject& o = scene.objects[k];
    const Isometry3d camera_T_object = camera_T_world * o.world_T_object;
    const cv::Rect roi = gl::MeshRenderer::projectedBounds(o.mesh, cam, camera_T_object, 2);
    if (roi.area() <= 0) continue;
    gl::ShadingOptions shading;
    shading.light_textured = true;
    shading.light_direction = (camera_T_world.linear() * light_world).cast<float>();
    shading.ambient = 0.55f;
    gl::MeshRenderer renderer(context, o.mesh);
    const cv::Rect roi_ss(roi.x * ss, roi.y * ss, roi.width * ss, roi.height * ss);
    const gl::RenderedView view = renderer.render(cam_ss, camera_T_object, shading, roi_ss);
    cv::Mat colour, mask;
    view.colour.convertTo(colour, CV_32FC3);
    cv::Mat(view.face_id >= 0).convertTo(mask, CV_32F, 1.0 / 255);
    cv::resize(colour, colour, roi.size(), 0, 0, cv::INTER_AREA);
    cv::resize(mask, mask, roi.size(), 0, 0, cv::INTER_AREA);
    cv::Mat inv = 1.0 - mask, inv3;
    cv::merge(std::vector<cv::Mat>{inv, inv, inv}, inv3);
    cv::Mat f = frame(roi);
    cv::Mat blended = colour + f.mul(inv3);
    blended.copyTo(f);
  }
  if (bind) context.release();
  cv::GaussianBlur(frame, frame, cv::Size(), 0.6);
  cv::RNG rng(uint64_t(noise_seed) * 104729 + uint64_t(index) + 1);
  cv::Mat noise(frame.size(), CV_32FC3);
  rng.fill(noise, cv::RNG::NORMAL, 0, 2.0);
  frame += noise;
  cv::Mat out;
  frame.convertTo(out, CV_8UC3);
  return out;
}

double relativeSizeError(const Eigen::Vector3d& dimensions, const PlayObject& truth) {
  const Eigen::Vector3d& g = truth.dimensions;
  if (truth.shape == PlayShape::Cuboid) {
    double a[2] = {dimensions.x(), dimensions.y()}, b[2] = {g.x(), g.y()};
    std::sort(a, a + 2);
    std::sort(b, b + 2);
    return std::max({std::fabs(a[0] - b[0]) / b[0], std::fabs(a[1] - b[1]) / b[1],
                     std::fabs(dimensions.z() - g.z()) / g.z()});
  }
  return std::max(std::fabs(dimensions.x() - g.x()) / g.x(),
                  std::fabs(dimensions.y() - g.y()) / g.y());
}

BenchView benchView(gl::Context& context, int index, int frame) {
  PlaygroundSpec spec;
  spec.seed = 1000 + unsigned(index);
  BenchView view{makePlayground(spec), {}, index, frame};
  view.image = renderPlayground(context, view.scene, frame, spec.seed);
  return view;
}

std::string BenchView::name() const {
  return "scene " + std::to_string(index) + " frame " + std::to_string(frame);
}

}  // namespace blort::test
