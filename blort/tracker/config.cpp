#include "blort/tracker/config.h"

#include <opencv2/core.hpp>

#include "blort/core/config_file.h"
#include "blort/core/error.h"

namespace blort {
namespace {

// One table drives load and save, so the two can never disagree on names.
template <typename Visitor>
void visitFields(TrackerConfig& c, Visitor&& v) {
  v("filter_iterations", c.filter.iterations);
  v("filter_particles", c.filter.particles);
  v("filter_sigma_rotation_deg", c.filter.sigma_rotation_deg);
  v("filter_sigma_translation_rel", c.filter.sigma_translation_rel);
  v("filter_anneal", c.filter.anneal);
  v("filter_sigma_min_scale", c.filter.sigma_min_scale);
  v("filter_weight_power", c.filter.weight_power);
  v("filter_motion_model", c.filter.motion_model);
  v("filter_velocity_damping", c.filter.velocity_damping);
  v("filter_refine_rounds", c.filter.refine_rounds);
  v("filter_refine_rotation_deg", c.filter.refine_rotation_deg);
  v("filter_refine_translation_rel", c.filter.refine_translation_rel);
  v("filter_search_iterations", c.filter.search_iterations);
  v("filter_search_scale", c.filter.search_scale);
  v("filter_search_drop", c.filter.search_drop);
  v("filter_search_margin", c.filter.search_margin);
  v("filter_search_cooldown_frames", c.filter.search_cooldown_frames);
  v("filter_spin_search_deg", c.filter.spin_search_deg);
  v("filter_spin_search_step_deg", c.filter.spin_search_step_deg);
  v("filter_spin_search_margin", c.filter.spin_search_margin);
  v("filter_spin_search_level", c.filter.spin_search_level);
  v("align_iterations", c.alignment.iterations);
  v("align_search_px", c.alignment.search_px);
  v("align_final_search_px", c.alignment.final_search_px);
  v("align_max_angle_deg", c.alignment.max_angle_deg);
  v("flow_enabled", c.flow.enabled);
  v("flow_max_points", c.flow.max_points);
  v("flow_min_distance_px", c.flow.min_distance_px);
  v("flow_corner_quality", c.flow.corner_quality);
  v("flow_border_px", c.flow.border_px);
  v("flow_window_px", c.flow.window_px);
  v("flow_pyramid_levels", c.flow.pyramid_levels);
  v("flow_max_fb_error_px", c.flow.max_fb_error_px);
  v("flow_pixel_sigma_px", c.flow.pixel_sigma_px);
  v("flow_prior_rotation_deg", c.flow.prior_rotation_deg);
  v("flow_prior_translation_rel", c.flow.prior_translation_rel);
  v("flow_inlier_px", c.flow.inlier_px);
  v("flow_min_inliers", c.flow.min_inliers);
  v("flow_min_inlier_ratio", c.flow.min_inlier_ratio);
  v("flow_min_information", c.flow.min_information);
  v("flow_check_edges", c.flow.check_edges);
  v("schedule_frame_budget_ms", c.schedule.frame_budget_ms);
  v("schedule_min_particles", c.schedule.min_particles);
  v("schedule_max_particles", c.schedule.max_particles);
  v("schedule_base_priority", c.schedule.base_priority);
  v("schedule_motion_weight", c.schedule.motion_weight);
  v("quality_smoothing", c.quality.smoothing);
  v("quality_good_confidence", c.quality.good_confidence);
  v("quality_fair_confidence", c.quality.fair_confidence);
  v("quality_occluded_drop", c.quality.occluded_drop);
  v("quality_lost_confidence", c.quality.lost_confidence);
  v("quality_lost_drop", c.quality.lost_drop);
  v("quality_lost_frames", c.quality.lost_frames);
  v("quality_lost_motion_rel", c.quality.lost_motion_rel);
  v("quality_lost_drift_rel", c.quality.lost_drift_rel);
  v("edges_texture_max_angle_deg", c.edge_source.texture_max_angle_deg);
  v("edges_texture_max_angle_curved_deg", c.edge_source.texture_max_angle_curved_deg);
  v("edges_texture_min_confidence", c.edge_source.texture_min_confidence);
  v("capture_max_angle_deg", c.edge_source.capture_max_angle_deg);
  v("capture_atlas_size", c.edge_source.capture_atlas_size);
  v("camera_edges_sigma", c.camera_edges.gaussian_sigma);
  v("camera_edges_min_gradient", c.camera_edges.min_gradient);
  v("camera_edges_spread_levels", c.camera_edges.spread_levels);
  v("camera_edges_spread_decay", c.camera_edges.spread_decay);
  v("camera_edges_coarse_spread_levels", c.camera_edges.coarse_spread_levels);
  v("camera_edges_coarse_spread_decay", c.camera_edges.coarse_spread_decay);
  v("camera_edges_subpixel", c.camera_edges.subpixel);
  v("model_edges_subpixel", c.model_edges.subpixel);
  v("model_edges_sigma", c.model_edges.gaussian_sigma);
  v("model_edges_min_gradient", c.model_edges.min_gradient);
  v("max_model_edge_points", c.max_model_edge_points);
  v("geometry_edge_weight", c.geometry_edge_weight);
  v("backend", c.backend);
  v("gl_backend", c.gl_backend);
  v("gl_max_tile_px", c.gl_max_tile_px);
  v("seed", c.seed);
}

}  // namespace

TrackerConfig TrackerConfig::load(const std::string& path) {
  return loadConfigFile<TrackerConfig>(path, "tracker config",
                                       [](auto& c, auto&& v) { visitFields(c, v); });
}

void TrackerConfig::save(const std::string& path) const {
  saveConfigFile(*this, path, "tracker config", [](auto& c, auto&& v) { visitFields(c, v); });
}

void TrackerConfig::validate() const {
  auto check = [](bool ok, const char* what) {
    if (!ok) throw Error(std::string("invalid tracker config: ") + what);
  };
  check(filter.iterations >= 1 && filter.iterations <= 20, "filter_iterations must be 1..20");
  check(filter.particles >= 2 && filter.particles <= 100000, "filter_particles must be 2..100000");
  check(filter.sigma_rotation_deg >= 0 && filter.sigma_rotation_deg < 90,
        "filter_sigma_rotation_deg in [0,90)");
  check(filter.sigma_translation_rel >= 0 && filter.sigma_translation_rel < 10,
        "filter_sigma_translation_rel in [0,10)");
  check(filter.anneal > 0 && filter.anneal <= 1, "filter_anneal must be in (0,1]");
  check(filter.sigma_min_scale >= 0 && filter.sigma_min_scale <= 1,
        "filter_sigma_min_scale in [0,1]");
  check(filter.weight_power > 0 && filter.weight_power < 100, "filter_weight_power in (0,100)");
  check(filter.motion_model == "static" || filter.motion_model == "constant-velocity",
        "filter_motion_model is static|constant-velocity");
  check(filter.velocity_damping >= 0 && filter.velocity_damping <= 1,
        "filter_velocity_damping in [0,1]");
  check(filter.refine_rounds >= 0 && filter.refine_rounds <= 50, "filter_refine_rounds 0..50");
  check(filter.search_iterations >= 0 && filter.search_iterations <= 20,
        "filter_search_iterations 0..20");
  check(filter.search_scale >= 1 && filter.search_scale <= 50, "filter_search_scale 1..50");
  check(filter.search_drop >= 0 && filter.search_drop <= 1, "filter_search_drop in [0,1]");
  check(filter.search_margin >= 0 && filter.search_margin < 1, "filter_search_margin in [0,1)");
  check(filter.search_cooldown_frames >= 0 && filter.search_cooldown_frames <= 1000,
        "filter_search_cooldown_frames 0..1000");
  check(filter.spin_search_deg >= 0 && filter.spin_search_deg <= 180,
        "filter_spin_search_deg 0..180");
  check(filter.spin_search_step_deg >= 0.1 && filter.spin_search_step_deg <= 90,
        "filter_spin_search_step_deg 0.1..90");
  check(filter.spin_search_margin >= 0 && filter.spin_search_margin < 1,
        "filter_spin_search_margin in [0,1)");
  check(filter.spin_search_level >= 0 && filter.spin_search_level <= 2,
        "filter_spin_search_level in [0,2]");
  check(alignment.iterations >= 0 && alignment.iterations <= 50, "align_iterations 0..50");
  check(alignment.search_px >= 0.5 && alignment.search_px <= 100 &&
            alignment.final_search_px >= 0.5 && alignment.final_search_px <= alignment.search_px,
        "align_search_px / align_final_search_px: need 0.5 <= final <= search <= 100");
  check(alignment.max_angle_deg > 0 && alignment.max_angle_deg <= 90,
        "align_max_angle_deg in (0,90]");
  check(flow.max_points >= 6 && flow.max_points <= 5000, "flow_max_points 6..5000");
  check(flow.min_distance_px >= 1 && flow.min_distance_px <= 100, "flow_min_distance_px 1..100");
  check(flow.corner_quality > 0 && flow.corner_quality < 1, "flow_corner_quality in (0,1)");
  check(flow.border_px >= 0 && flow.border_px <= 50, "flow_border_px 0..50");
  check(flow.window_px >= 5 && flow.window_px <= 101, "flow_window_px 5..101");
  check(flow.pyramid_levels >= 0 && flow.pyramid_levels <= 8, "flow_pyramid_levels 0..8");
  check(flow.max_fb_error_px > 0 && flow.inlier_px > 0 && flow.pixel_sigma_px > 0,
        "flow_max_fb_error_px, flow_inlier_px and flow_pixel_sigma_px must be > 0");
  check(flow.prior_rotation_deg > 0 && flow.prior_translation_rel > 0,
        "flow_prior_rotation_deg and flow_prior_translation_rel must be > 0");
  check(flow.min_inliers >= 6, "flow_min_inliers must be >= 6");
  check(flow.min_inlier_ratio >= 0 && flow.min_inlier_ratio <= 1, "flow_min_inlier_ratio in [0,1]");
  check(flow.min_information >= 0, "flow_min_information must be >= 0");
  check(schedule.frame_budget_ms >= 0 && schedule.frame_budget_ms < 1e5,
        "schedule_frame_budget_ms in [0,100000)");
  check(schedule.min_particles >= 2 && schedule.min_particles <= schedule.max_particles &&
            schedule.max_particles <= 100000,
        "schedule_min_particles / schedule_max_particles: need 2 <= min <= max <= 100000");
  check(schedule.base_priority > 0, "schedule_base_priority must be > 0");
  check(schedule.motion_weight >= 0, "schedule_motion_weight must be >= 0");
  check(quality.smoothing > 0 && quality.smoothing <= 1, "quality_smoothing in (0,1]");
  check(quality.lost_drop >= 0 && quality.lost_drop < quality.occluded_drop,
        "quality_lost_drop must be in [0, quality_occluded_drop)");
  check(quality.lost_frames >= 1, "quality_lost_frames must be >= 1");
  check(quality.lost_drift_rel >= 0, "quality_lost_drift_rel must be >= 0");
  check(camera_edges.spread_levels >= 0 && camera_edges.spread_levels < 64,
        "camera_edges_spread_levels 0..63");
  check(geometry_edge_weight >= 0 && geometry_edge_weight <= 100, "geometry_edge_weight 0..100");
  check(camera_edges.coarse_spread_levels >= 0 && camera_edges.coarse_spread_levels < 60,
        "camera_edges_coarse_spread_levels 0..59");
  check(max_model_edge_points >= 50, "max_model_edge_points must be >= 50");
  check(gl_max_tile_px == 0 || (gl_max_tile_px >= 8 && gl_max_tile_px <= 4096),
        "gl_max_tile_px must be 0 (automatic) or in 8..4096");
  check(edge_source.texture_max_angle_deg >= 0 && edge_source.texture_max_angle_deg <= 90,
        "edges_texture_max_angle_deg in [0,90]");
  check(edge_source.texture_max_angle_curved_deg >= 0 &&
            edge_source.texture_max_angle_curved_deg <= 90,
        "edges_texture_max_angle_curved_deg in [0,90]");
  check(edge_source.capture_atlas_size >= 64 && edge_source.capture_atlas_size <= 8192,
        "capture_atlas_size 64..8192");
  check(backend == "auto" || backend == "cpu" || backend == "gl" || backend == "gl-samples",
        "backend is auto|cpu|gl|gl-samples");
}

void parseParticleBudget(const std::string& text, ParticleFilterConfig& filter) {
  const std::string message = "particle budget '" + text + "': expected RxN, e.g. 3x100";
  const size_t x = text.find_first_of("xX");
  auto parse = [&](const std::string& part) {
    if (part.empty() || part.size() > 6 ||
        part.find_first_not_of("0123456789") != std::string::npos)
      throw Error(message);
    return std::stoi(part);
  };
  if (x == std::string::npos) throw Error(message);
  filter.iterations = parse(text.substr(0, x));
  filter.particles = parse(text.substr(x + 1));
  if (filter.iterations < 1 || filter.particles < 2)
    throw Error("particle budget '" + text + "': need R >= 1 and N >= 2");
}

}  // namespace blort
