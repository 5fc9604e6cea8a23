#include "blort/tracker/aligned_gl_likelihood.h"

#include <string>

#include "blort/core/error.h"

namespace blort {

AlignedGlLikelihood::AlignedGlLikelihood(std::unique_ptr<GlLikelihood> evaluator,
                                         std::unique_ptr<CpuLikelihood> aligner)
    : evaluator_(std::move(evaluator)), aligner_(std::move(aligner)) {
  if (!evaluator_ || !aligner_) throw Error("AlignedGlLikelihood needs both backends");
}

int AlignedGlLikelihood::addObject(const gl::MeshRenderer& renderer) {
  const int id = evaluator_->addObject(renderer);
  const int aligner_id = aligner_->addObject(renderer);
  // Both number their objects from 0 in the order added; the ids are shared.
  if (aligner_id != id)
    throw Error("AlignedGlLikelihood: object ids diverged (" + std::to_string(id) + " and " +
                std::to_string(aligner_id) + ")");
  return id;
}

void AlignedGlLikelihood::setFrame(const cv::Mat& grey, cv::Rect roi) {
  evaluator_->setFrame(grey, roi);
  aligner_->setFrameForAlignment(grey, roi);
}

void AlignedGlLikelihood::setRepresentative(int object, const Isometry3d& camera_T_object,
                                            const gl::ShadingOptions& shading) {
  evaluator_->setRepresentative(object, camera_T_object, shading);
  aligner_->setRepresentative(object, camera_T_object, shading);
}

}  // namespace blort
