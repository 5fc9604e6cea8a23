#include "blort/core/pose_metrics.h"

#include <algorithm>

namespace blort {

PoseError poseError(const Isometry3d& estimate, const Isometry3d& truth) {
  return {(estimate.translation() - truth.translation()).norm(), rotationDistance(estimate, truth)};
}

namespace {
double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}
}  // namespace

AccuracySummary summarizeAccuracy(const std::vector<PoseError>& errors, double max_translation_m,
                                  double max_rotation_rad) {
  AccuracySummary s;
  s.frames = static_cast<int>(errors.size());
  if (errors.empty()) return s;
  std::vector<double> t, r;
  int ok = 0;
  for (const PoseError& e : errors) {
    t.push_back(e.translation_m);
    r.push_back(e.rotation_rad);
    ok += e.translation_m <= max_translation_m && e.rotation_rad <= max_rotation_rad;
  }
  s.success_rate = static_cast<double>(ok) / errors.size();
  s.median_translation_m = median(t);
  s.median_rotation_rad = median(r);
  return s;
}

}  // namespace blort
