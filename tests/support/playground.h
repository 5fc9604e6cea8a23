#pragma once
// "Playground" scenes for the shape detector: cubes, boxes and cylinders (textured and plain)
// standing on a textured, cluttered ground plane, lit and rendered from a camera moving on a
// circle at known height and tilt. Used by tests/test_detector.cpp and benchmarks/
// detect_playground.cpp (blort_detect_bench). Deterministic given the seed.
#include <opencv2/core.hpp>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/gl/context.h"

namespace blort::test {

/// Kind of a playground object (same meaning as blort::detector::ShapeType).
enum class PlayShape { Cuboid, Cylinder, Cone };

/// One object standing on the ground (world z = 0, z up), origin at its centre.
struct PlayObject {
  PlayShape shape = PlayShape::Cuboid;
  Eigen::Vector3d dimensions;  ///< cuboid: x, y, z extents; cylinder, cone: radius, height, 0
  Isometry3d world_T_object = Isometry3d::Identity();
  bool textured = false;
  Mesh mesh;
};

/// A scene and the camera poses it is seen from.
struct PlaygroundScene {
  Camera camera;
  std::vector<PlayObject> objects;
  std::vector<Isometry3d> world_T_camera;  ///< one per frame
  cv::Mat ground_texture;                  ///< BGR, covers ground_extent_m x ground_extent_m
  double ground_extent_m = 2.4;
};

/// Scene parameters.
struct PlaygroundSpec {
  int width = 640, height = 480;
  double focal_px = 600;
  int objects = 3;                ///< objects per scene
  int frames = 4;                 ///< camera poses per scene
  double camera_height_m = 0.55;  ///< mean height of the camera over the ground
  double tilt_deg = 45;           ///< mean angle of the optical axis below the horizon
  double orbit_deg = 12;          ///< azimuth swept by the camera over the frames
  bool cylinders = true;          ///< include cylinders (else cuboids only)
  /// Also cones (with cylinders only), plain in one colour: the detector's cone mesh has no
  /// texture coordinates. Off by default, so the benchmark's tables keep their scenes.
  bool cones = false;
  /// Plain objects in one colour, their faces differing only by shading (harder, and what a
  /// real plain object looks like); false: the renderer's well-separated grey per face (a
  /// plain cylinder then shows its 48 facets as grey stripes). The benchmark's tables use
  /// false; blort_detect_bench --plain one-colour measures the other.
  bool one_colour_plain = false;
  unsigned seed = 1;
};

/// Random scene: objects do not overlap on the ground and all are inside every frame.
PlaygroundScene makePlayground(const PlaygroundSpec& spec);
/// Same objects, explicit object list (for tests that need one specific object).
PlaygroundScene makePlaygroundWith(const PlaygroundSpec& spec, std::vector<PlayObject> objects);

/// Renders frame `index` (BGR CV_8UC3): ground by exact plane homography, objects by the GL
/// renderer (2x supersampled, Lambert-lit texture or flat grey faces), then blur and noise.
cv::Mat renderPlayground(gl::Context& context, const PlaygroundScene& scene, int index,
                         unsigned noise_seed = 0);

/// Relative size error of detected `dimensions` (cuboid: x, y, z extents; cylinder: radius,
/// height) against object `truth`: the largest over a cuboid's sorted horizontal pair and its
/// height, or over a cylinder's radius and height.
double relativeSizeError(const Eigen::Vector3d& dimensions, const PlayObject& truth);

/// World points on the object's surface that bound its image: a cuboid's 8 corners (corner k
/// at (+-x, +-y, +-z) / 2 with bit 0, 1, 2 of k choosing +), a cylinder's rim samples, or a
/// cone's base rim samples and its apex.
std::vector<Eigen::Vector3d> outlinePoints(const PlayObject& object);

/// Playground scene `index` of blort_detect_bench (seed 1000 + index, the bench's defaults)
/// and its rendered frame `frame`.
struct BenchView {
  PlaygroundScene scene;
  cv::Mat image;
  int index = 0, frame = 0;  ///< the bench's scene and camera pose
  const Isometry3d& worldTCamera(int pose) const { return scene.world_T_camera[size_t(pose)]; }
  /// The camera pose `image` was rendered from.
  const Isometry3d& worldTCamera() const { return worldTCamera(frame); }
  /// "scene S frame F", for failure messages.
  std::string name() const;
};
BenchView benchView(gl::Context& context, int index, int frame);

}  // namespace blort::test
