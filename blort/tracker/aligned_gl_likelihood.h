#pragma once
// The GL likelihood with the CPU backend's Gauss-Newton edge alignment as its finishing step.
#include <memory>

#include "blort/tracker/cpu_likelihood.h"
#include "blort/tracker/gl_likelihood.h"

namespace blort {

/// GL evaluation of every hypothesis (GlLikelihood) and CpuLikelihood::align for the final
/// pose. The GL atlas has no per-sample model edges to align, and without the alignment the
/// GL path stops at the particle estimate (quick suite cut to 60 frames, on llvmpipe: 77.2%
/// of frames within 5 cm / 5 deg without, 84.0% with it; the CPU backend 97.6%). The aligner
/// sees the same frames and representative poses; it costs one CPU thin-edge extraction of
/// the frame's ROI (no spreading) and one more representative render per object and frame.
class AlignedGlLikelihood : public Likelihood {
 public:
  /// Both backends must be built for the same camera and edge parameters; neither may be null.
  AlignedGlLikelihood(std::unique_ptr<GlLikelihood> evaluator,
                      std::unique_ptr<CpuLikelihood> aligner);

  std::string name() const override { return "gl+cpu-align"; }
  int addObject(const gl::MeshRenderer& renderer) override;
  void setFrame(const cv::Mat& grey, cv::Rect roi) override;
  void setRepresentative(int object, const Isometry3d& camera_T_object,
                         const gl::ShadingOptions& shading) override;
  void setCoarseness(double coarseness) override { evaluator_->setCoarseness(coarseness); }
  void evaluate(int object, const std::vector<Isometry3d>& camera_T_object,
                std::vector<EdgeScore>& scores) override {
    evaluator_->evaluate(object, camera_T_object, scores);
  }
  bool evaluateViewCorrected(int object, const std::vector<Isometry3d>& camera_T_object,
                             std::vector<EdgeScore>& scores) override {
    return evaluator_->evaluateViewCorrected(object, camera_T_object, scores);
  }
  int align(int object, Isometry3d& camera_T_object, const Eigen::Vector3d& object_centre,
            const AlignmentParams& params) override {
    return aligner_->align(object, camera_T_object, object_centre, params);
  }

 private:
  std::unique_ptr<GlLikelihood> evaluator_;
  std::unique_ptr<CpuLikelihood> aligner_;
};

}  // namespace blort
