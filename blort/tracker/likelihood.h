#pragma once
// The render-and-compare interface: edge likelihood of pose hypotheses against a camera frame.
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "blort/core/camera.h"
#include "blort/core/se3.h"
#include "blort/gl/renderer.h"

namespace blort {

/// Raw match counts of one pose hypothesis (paper eq. 2): m = sum Phi, n = sum |I_S^e|.
struct EdgeScore {
  float m = 0;
  float n = 0;
};

/// c = 1/2 (m/n + m/n_max) with the conventions for empty views (c = 0 when n == 0).
inline double edgeConfidence(const EdgeScore& s, double n_max) {
  if (s.n <= 0 || n_max <= 0) return 0.0;
  return 0.5 * (s.m / s.n + s.m / n_max);
}

/// Gauss-Newton edge alignment (not in the paper; see Likelihood::align).
struct AlignmentParams {
  int iterations = 5;            ///< Gauss-Newton iterations, each re-matching the samples
  double search_px = 12.0;       ///< half-length of the search along each sample's normal, first
                                 ///< iteration (px); shrinks linearly to final_search_px
  double final_search_px = 3.0;  ///< half-length of the search in the last iteration (px)
  double max_angle_deg = 25.0;   ///< largest orientation difference of a matching camera edge
};

/// Evaluates edge scores of many pose hypotheses for the objects of one tracker. A backend owns
/// the camera edge image of the current frame and, per object, the edge texture re-projected
/// from the representative pose (paper §4.1).
class Likelihood {
 public:
  virtual ~Likelihood() = default;
  virtual std::string name() const = 0;
  /// Registers an object whose mesh is drawn by `renderer` (not owned; must outlive this).
  virtual int addObject(const gl::MeshRenderer& renderer) = 0;
  /// Per frame: camera edges of the undistorted frame (CV_32F grey in [0,1]) inside roi.
  virtual void setFrame(const cv::Mat& grey, cv::Rect roi) = 0;
  /// Per frame and object: render at the representative pose, extract its edges and re-project
  /// them as the object's temporary edge texture.
  virtual void setRepresentative(int object, const Isometry3d& camera_T_object,
                                 const gl::ShadingOptions& shading) = 0;
  /// Coarse-to-fine control of the camera edge spreading for the following evaluate() calls:
  /// 1 = the coarsest spreading of EdgeParams (first particle iteration), 0 = the finest.
  /// Backends that keep one spreading per frame use the finest and ignore this.
  virtual void setCoarseness(double coarseness) { (void)coarseness; }
  /// Scores of each hypothesis against the current frame's camera edges.
  virtual void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                        std::vector<EdgeScore>& scores) = 0;
  /// Like evaluate, but each texture-edge sample takes its orientation from its surface tangent
  /// projected in the hypothesis' own view instead of from the representative view. The paper's
  /// edge texture keeps the representative view's orientations, which costs a hypothesis turned
  /// away from that view part of every Phi: a pull towards the previous pose that is harmless for
  /// small steps but makes a cylinder whose spin slid keep sliding (the truth 20 deg away scored
  /// 0.65 against the estimate's 0.82; with its own view 0.87). Used to compare hypotheses far
  /// apart along a direction the geometry does not observe. Returns false (scores untouched) for
  /// backends without it.
  virtual bool evaluateViewCorrected(int object, const std::vector<Isometry3d>& camera_T_object,
                                     std::vector<EdgeScore>& scores) {
    (void)object, (void)camera_T_object, (void)scores;
    return false;
  }
  /// Deterministic refinement of one pose: each model edge sample looks along its projected
  /// normal for the nearest camera edge of similar orientation, and a robust Gauss-Newton step
  /// on the point-to-edge distances moves the pose (rotation about object_centre, which is in
  /// the object frame). Returns the number of matched samples of the last iteration; 0 when
  /// nothing was aligned (the pose is then unchanged). Backends without it return 0.
  virtual int align(int object, Isometry3d& camera_T_object, const Eigen::Vector3d& object_centre,
                    const AlignmentParams& params) {
    (void)object, (void)camera_T_object, (void)object_centre, (void)params;
    return 0;
  }
};

}  // namespace blort
