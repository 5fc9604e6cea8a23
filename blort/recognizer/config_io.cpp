// YAML load/save of RecognizerConfig and LearnConfig (flat keys; see each field's documentation
// in recognizer.h, pose_ransac.h, features.h, codebook.h and learner.h).
#include "blort/core/config_file.h"
#include "blort/recognizer/learner.h"
#include "blort/recognizer/recognizer.h"

namespace blort {
namespace {

template <typename Visitor>
void visitFeatureFields(FeatureConfig& c, Visitor&& v) {
  v("features_max_features", c.max_features);
  v("features_octave_layers", c.octave_layers);
  v("features_contrast_threshold", c.contrast_threshold);
  v("features_edge_threshold", c.edge_threshold);
  v("features_sigma", c.sigma);
  v("features_stretch_fraction", c.stretch_fraction);
}

// One table per config drives load and save, so the two can never disagree on names.
template <typename Visitor>
void visitFields(RecognizerConfig& c, Visitor&& v) {
  visitFeatureFields(c.features, v);
  v("matcher", c.matcher);
  v("ratio", c.ratio);
  v("ratio_to_other_point", c.ratio_to_other_point);
  v("root_sift", c.root_sift);
  v("flann_trees", c.flann_trees);
  v("flann_checks", c.flann_checks);
  v("max_candidates", c.max_candidates);
  v("ransac_inlier_px", c.ransac.inlier_px);
  v("ransac_eta0", c.ransac.eta0);
  v("ransac_max_iterations", c.ransac.max_iterations);
  v("ransac_guided_sampling", c.ransac.guided_sampling);
  v("ransac_local_sampling_px", c.ransac.local_sampling_px);
  v("ransac_local_optimization", c.ransac.local_optimization);
  v("ransac_keep", c.ransac.keep);
  v("polish_px", c.polish_px);
  v("outline_alignment", c.outline_alignment);
  v("outline_min_gain", c.outline_min_gain);
  v("outline_truncation_px", c.outline.truncation_px);
  v("outline_min_truncation_px", c.outline.min_truncation_px);
  v("outline_anchor_truncation_px", c.outline.anchor_truncation_px);
  v("outline_use_creases", c.outline.use_creases);
  v("outline_translation_from_anchors", c.outline.translation_from_anchors);
  v("outline_weight", c.outline.outline_weight);
  v("outline_sample_spacing_px", c.outline.sample_spacing_px);
  v("outline_initial_step_px", c.outline.initial_step_px);
  v("outline_final_step_px", c.outline.final_step_px);
  v("rematch_ratio", c.rematch_ratio);
  v("min_inliers", c.min_inliers);
  v("min_confidence", c.min_confidence);
  v("max_instances", c.max_instances);
  v("max_overlap", c.max_overlap);
  v("seed", c.seed);
}

template <typename Visitor>
void visitFields(LearnConfig& c, Visitor&& v) {
  visitFeatureFields(c.features, v);
  v("codebook_bandwidth", c.codebook.bandwidth);
  v("codebook_merge_fraction", c.codebook.merge_fraction);
  v("codebook_max_iterations", c.codebook.max_iterations);
  v("codebook_convergence", c.codebook.convergence);
  v("codebook_location_merge_m", c.codebook.location_merge_m);
  v("max_view_angle_deg", c.max_view_angle_deg);
  v("silhouette_margin_px", c.silhouette_margin_px);
  v("keyframe_min_angle_deg", c.keyframe_min_angle_deg);
  v("keyframe_min_confidence", c.keyframe_min_confidence);
  v("refine_keyframe_pose", c.refine_keyframe_pose);
  v("verify_search_px", c.verify_search_px);
  v("verify_max_m", c.verify_max_m);
  v("verify_max_deg", c.verify_max_deg);
  v("verify_min_inliers", c.verify_min_inliers);
  v("verify_min_gain", c.verify_min_gain);
  v("adjust_rounds", c.adjust_rounds);
  v("zoom_out_views", c.zoom_out_views);
  v("zoom_out_step", c.zoom_out_step);
  v("correct_tracker", c.correct_tracker);
  v("sharpness_ratio", c.sharpness_ratio);
  v("sharpness_window", c.sharpness_window);
}

/// visitFields of whichever config, as loadConfigFile/saveConfigFile take it.
constexpr auto kFields = [](auto& c, auto&& v) { visitFields(c, v); };

}  // namespace

RecognizerConfig RecognizerConfig::load(const std::string& path) {
  return loadConfigFile<RecognizerConfig>(path, "recognizer config", kFields);
}
void RecognizerConfig::save(const std::string& path) const {
  saveConfigFile(*this, path, "recognizer config", kFields);
}
LearnConfig LearnConfig::load(const std::string& path) {
  return loadConfigFile<LearnConfig>(path, "learning config", kFields);
}
void LearnConfig::save(const std::string& path) const {
  saveConfigFile(*this, path, "learning config", kFields);
}

}  // namespace blort
