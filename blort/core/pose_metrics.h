#pragma once
// Accuracy metrics of estimated camera_T_object against ground truth.
#include <vector>

#include "blort/core/se3.h"

namespace blort {

/// Translation (metres) and rotation (radians) difference of two camera_T_object.
struct PoseError {
  double translation_m = 0;
  double rotation_rad = 0;
};
PoseError poseError(const Isometry3d& estimate, const Isometry3d& truth);

/// Summary over a sequence: success within thresholds and medians.
struct AccuracySummary {
  int frames = 0;
  double success_rate = 0;  ///< fraction within max_translation_m and max_rotation_rad
  double median_translation_m = 0;
  double median_rotation_rad = 0;
};
AccuracySummary summarizeAccuracy(const std::vector<PoseError>& errors,
                                  double max_translation_m = 0.05,
                                  double max_rotation_rad = 5.0 * M_PI / 180.0);

}  // namespace blort
