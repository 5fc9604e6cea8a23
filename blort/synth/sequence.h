#pragma once
// Synthetic tracking sequences with exact ground truth: a lit, textured mesh moving along a
// smooth random trajectory in front of a cluttered, slowly panning background, with variants
// for changing light, sensor noise and partial occlusion. Used by tests, benchmarks and the CLI.
//
// Everything is deterministic given SequenceSpec::seed (and the presence of the optional ViSP
// photo directory, which only changes the background collage).
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/gl/context.h"

namespace blort::synth {

/// What makes a sequence hard besides the motion itself.
enum class Variant {
  Regular,    ///< fixed light, mild sensor noise
  Light,      ///< global gain 0.5..1.4 (slow drift plus one abrupt change), moving light direction
  Noise,      ///< Gaussian noise sigma 8/255 per channel after a slight defocus blur
  Occlusion,  ///< a textured occluder (hand-like blob or card) covers up to ~38% of the object
};
/// "regular", "light", "noise", "occlusion" <-> Variant; parseVariant throws blort::Error.
Variant parseVariant(const std::string& name);
const char* toString(Variant variant);

/// Parameters of one synthetic sequence.
struct SequenceSpec {
  int width = 640, height = 480;
  double fx = 600, fy = 600;  ///< principal point is the image centre
  int frames = 150;
  double distance_m = 0.5;               ///< mean camera-to-object-centre distance
  double max_rot_deg_per_frame = 2.5;    ///< regular-speed bound; bursts reach burst_factor x
  double max_trans_m_per_frame = 0.006;  ///< same, for the bounding-sphere centre
  double burst_factor = 2.0;             ///< speed multiplier of the occasional fast bursts
  Variant variant = Variant::Regular;
  unsigned seed = 1;
  /// Optional photo used as the base layer of the background (procedural clutter is still drawn
  /// over parts of it). Empty: procedural clutter only, plus photos from photo_dir if present.
  std::string background_image;
  /// Real photos mixed into the collage when the directory exists (Debian visp-images-data).
  std::string photo_dir = "/usr/share/visp-images-data/ViSP-images";
  double background_pan_px_per_frame = 1.5;  ///< peak speed of the background pan (0: static)
  int supersample = 2;  ///< object rendered at this factor and area-downsampled (antialiasing)

  /// Throws blort::Error naming the first bad field.
  void validate() const;
  /// Camera of this spec (no distortion).
  Camera camera() const;
};

/// Ground truth of a sequence: the camera and one camera_T_object per frame.
struct Sequence {
  Camera camera;
  std::vector<Isometry3d> camera_T_object;
};

/// Smooth random motion: the object's bounding sphere stays inside the image (with a margin) and
/// between 0.8x and 1.25x distance_m; per frame the rotation about the sphere centre is at most
/// max_rot_deg_per_frame and the centre moves at most max_trans_m_per_frame, except in a few
/// short bursts where both bounds are multiplied by burst_factor. The rotation axis drifts, so the
/// summed rotation is large (typically > 180 degrees over 150 frames) and the object shows
/// different sides. Throws blort::Error for an invalid spec or an object too large for the view.
Sequence makeTrajectory(const SequenceSpec& spec, const Mesh& mesh);

/// Per-frame side information of the last rendered frame (for tests and evaluation).
struct FrameInfo {
  cv::Mat object_alpha;    ///< CV_32F [0,1] coverage of the object before occlusion
  cv::Mat occluder_alpha;  ///< CV_32F [0,1] coverage of the occluder (zeros when none)
  double gain = 1.0;       ///< global illumination gain applied to the frame
  Eigen::Vector3f light_direction = Eigen::Vector3f::Zero();  ///< towards the light, camera frame
  double occluded_fraction = 0;   ///< share of the object's pixels hidden by the occluder
  cv::Point2d background_offset;  ///< pan of the background crop (pixels)
};

/// Renders the frames of one sequence: composites the lit, textured mesh over the background and
/// applies the variant's photometric effects. Holds the GL context's mesh upload; binds the
/// context around each call unless it is already current on the calling thread.
class SequenceRenderer {
 public:
  SequenceRenderer(gl::Context& context, const Mesh& mesh, const SequenceSpec& spec);
  ~SequenceRenderer();
  SequenceRenderer(const SequenceRenderer&) = delete;
  SequenceRenderer& operator=(const SequenceRenderer&) = delete;

  /// BGR CV_8UC3 frame `index` (0-based; drives background pan, light and occluder schedules)
  /// showing the object at camera_T_object. Frames depend only on (spec, index, pose).
  cv::Mat renderFrame(int index, const Isometry3d& camera_T_object);
  /// Side information of the last renderFrame call.
  const FrameInfo& lastFrameInfo() const;
  /// The static background scene (larger than the image; frames crop a panned window of it).
  const cv::Mat& backgroundScene() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Procedural cluttered background (BGR CV_8UC3, width x height): gradients, blurred far layer,
/// rectangles, polygons, ellipses, lines and text at many orientations and scales, plus photos
/// from photo_dir when it exists (pass "" to disable).
cv::Mat makeClutter(int width, int height, unsigned seed, const std::string& photo_dir = "");

/// Packaging-like texture atlas for makeBox (3x2 cells, layout of blort/core/mesh_primitives.cpp):
/// each side gets its own colour scheme, text, stripes and logos, drawn at the side's aspect
/// ratio so it looks undistorted on the box.
cv::Mat makeBoxTexture(const Eigen::Vector3f& extents, unsigned seed, int cell_px = 256);
/// Label-like atlas for makeCylinder (side label in the upper half, caps below).
cv::Mat makeCylinderTexture(unsigned seed, int width_px = 1024);
/// Like makeCylinderTexture, but the side label is three panels of box-side print (brand word,
/// logo, small print, one barcode) drawn for this seed: no part of it repeats around the
/// cylinder or recurs on another seed's label except the brand word "BLORT", as on real cans.
/// makeCylinderTexture's label repeats its stripes and logos and shares its band layout across
/// seeds, which is fine for edge tracking but leaves SIFT recognition little to tell apart.
cv::Mat makeCylinderLabelTexture(unsigned seed, int width_px = 1024);
/// A table-top scene as one rigid 1536-face model (the paper's "complex scene" of Table II):
/// four textured boxes (a 13 x 9 cm base plate, two standing, one stacked) and four cylinders
/// with their own labels (382 / 382 / 382 / 358 segments, one lying), about 8 cm tall, origin
/// at the bounding-box centre. Its parts are 1-7 cm, so at the bench box's apparent size its
/// structure stays trackable, unlike makeBlockScene's grid of 1 cm blocks.
Mesh makeTableScene(unsigned seed);

/// Writes everything the CLI needs under dir (created if missing):
///   frames/%04d.png, camera.yaml (Camera::save), groundtruth.csv (formatPose per frame),
///   model.obj (+ .mtl, texture; saveMeshObj), frames.csv (frame,gain,occluded_fraction) and
///   spec.yaml (the generator parameters). Throws blort::Error on I/O failure.
void writeSequence(const std::string& dir, gl::Context& context, const Mesh& mesh,
                   const SequenceSpec& spec, const Sequence& sequence);
/// makeTrajectory + writeSequence; returns the ground truth.
Sequence generateSequence(const std::string& dir, gl::Context& context, const Mesh& mesh,
                          const SequenceSpec& spec);

}  // namespace blort::synth
