// blort_eval: accuracy / speed evaluation of the tracker on a suite of generated RBOT-like
// sequences (textured boxes and cylinders at 0.35-0.8 m, 640x480, up to 3 deg / 8 mm per frame
// with 2.5x bursts, all four variants, several seeds), for one or more tracker configurations.
//
// Frames are rendered once per sequence (and cached under --cache, /tmp by default, as raw BGR
// so repeated sweeps skip rendering); every configuration is then tracked on the same frames.
// The model the tracker sees goes through OBJ+MTL+PNG and loadMesh, like the CLI's `track`.
//
//   blort_eval [--suite quick|full|holdout] [--config a.yaml,b.yaml|default] [--csv out.csv]
//              [--threads N] [--frames N] [--filter SUBSTR] [--cache DIR|none] [--verbose]
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_metrics.h"
#include "blort/gl/context.h"
#include "blort/gl/renderer.h"
#include "blort/synth/sequence.h"
#include "blort/tracker/config.h"
#include "blort/tracker/cpu_likelihood.h"
#include "blort/tracker/gl_likelihood.h"
#include "blort/tracker/tracker.h"

namespace fs = std::filesystem;
using namespace blort;

namespace {

const char* kUsage =
    "usage: blort_eval [options]\n"
    "  --suite quick|full|holdout|unit  sequence suite [quick]\n"
    "        quick:   4 objects x 3 distances x 2 variants = 24 seqs x 100 frames\n"
    "        holdout: like quick with other seeds and object sizes (confirmation)\n"
    "        unit:    tests/test_tracking.cpp's 9x6x4 box sequences (add --motion 2.5,6,2)\n"
    "        full:    6 objects x 3 distances x 4 variants x 2 seeds = 144 seqs x 150 frames\n"
    "  --config LIST      comma-separated tracker YAML files; 'default' = built-in defaults\n"
    "                     [default]\n"
    "  --csv FILE         per-sequence results of every config\n"
    "  --threads N        OpenMP threads (sets OMP_NUM_THREADS) [OpenMP default]\n"
    "  --frames N         override frames per sequence\n"
    "  --filter S         only sequences whose name contains S (e.g. cyl, d0.80, occlusion)\n"
    "  --cache DIR|none   frame cache directory [/tmp/blort_eval_cache]\n"
    "  --motion R,T,B     per-frame bounds: rotation deg, translation mm, burst factor [3,8,2.5]\n"
    "  --verbose          print every sequence of every config\n"
    "  --trace            per-frame errors, confidence and state on stderr\n"
    "  --dump DIR         per-frame PNGs: the estimate's overlay, the truth's sharp edges in red\n"
    "  --direct-model     track with the generated mesh itself (no OBJ+MTL+PNG round trip)\n";

struct ObjectDef {
  std::string name;
  bool cylinder = false;
  Eigen::Vector3f extents = Eigen::Vector3f::Zero();  // box
  float radius = 0, height = 0;                       // cylinder
  unsigned texture_seed = 1;
};

struct SeqDef {
  std::string name;
  ObjectDef object;
  synth::SequenceSpec spec;
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

double g_rot = 3.0, g_trans = 0.008, g_burst = 2.5;  // RBOT-like motion bounds (--motion)

SeqDef makeSeq(const ObjectDef& o, double distance, synth::Variant v, unsigned seed, int frames) {
  SeqDef s;
  s.object = o;
  s.spec.frames = frames;
  s.spec.distance_m = distance;
  s.spec.max_rot_deg_per_frame = g_rot;
  s.spec.max_trans_m_per_frame = g_trans;
  s.spec.burst_factor = g_burst;
  s.spec.variant = v;
  s.spec.seed = seed;
  s.name = o.name + "_d" + fmt("%.2f", distance) + "_" + synth::toString(v) + "_s" +
           std::to_string(seed);
  if (g_rot != 3.0 || g_trans != 0.008 || g_burst != 2.5)
    s.name += "_m" + fmt("%g", g_rot) + "-" + fmt("%g", g_trans * 1000) + "-" + fmt("%g", g_burst);
  return s;
}

ObjectDef box(float x, float y, float z, unsigned tex) {
  ObjectDef o;
  o.extents = {x, y, z};
  o.texture_seed = tex;
  o.name = "box" + fmt("%.0f", x * 100) + "x" + fmt("%.0f", y * 100) + "x" + fmt("%.0f", z * 100);
  return o;
}
ObjectDef cyl(float r, float h, unsigned tex) {
  ObjectDef o;
  o.cylinder = true;
  o.radius = r;
  o.height = h;
  o.texture_seed = tex;
  o.name = "cyl" + fmt("%.1f", r * 100) + "x" + fmt("%.0f", h * 100);
  return o;
}

std::vector<SeqDef> makeSuite(const std::string& suite, int frames_override) {
  using V = synth::Variant;
  const V variants[4] = {V::Regular, V::Light, V::Noise, V::Occlusion};
  const double distances[3] = {0.35, 0.5, 0.8};
  std::vector<SeqDef> out;
  if (suite == "quick" || suite == "holdout") {
    const bool hold = suite == "holdout";
    const std::vector<ObjectDef> objects =
        hold ? std::vector<ObjectDef>{box(0.11f, 0.07f, 0.05f, 21), box(0.06f, 0.06f, 0.09f, 22),
                                      cyl(0.04f, 0.09f, 23), cyl(0.032f, 0.12f, 24)}
             : std::vector<ObjectDef>{box(0.09f, 0.06f, 0.04f, 1), box(0.12f, 0.05f, 0.08f, 2),
                                      cyl(0.035f, 0.10f, 3), cyl(0.045f, 0.08f, 4)};
    const int frames = frames_override > 0 ? frames_override : 100;
    for (size_t o = 0; o < objects.size(); ++o)
      for (int d = 0; d < 3; ++d) {
        // Two variants per (object, distance), so every variant meets every object kind and
        // every distance once per kind.
        const int v1 = static_cast<int>(o * 3 + d) % 4, v2 = (v1 + 2) % 4;
        for (int v : {v1, v2}) {
          const unsigned seed = (hold ? 1000u : 100u) + static_cast<unsigned>(o * 12 + d * 4 + v);
          out.push_back(makeSeq(objects[o], distances[d], variants[v], seed, frames));
        }
      }
  } else if (suite == "unit") {
    // The unit test's setting (tests/test_tracking.cpp): default generator motion, 0.5 m, the
    // 9x6x4 box textured with the sequence seed; combine with --motion 2.5,6,2 to match it.
    const int frames = frames_override > 0 ? frames_override : 120;
    for (unsigned seed : {11u, 12u})
      out.push_back(makeSeq(box(0.09f, 0.06f, 0.04f, seed), 0.5, V::Regular, seed, frames));
    for (int v = 0; v < 4; ++v)
      out.push_back(makeSeq(box(0.09f, 0.06f, 0.04f, 21), 0.5, variants[v], 21, frames));
  } else if (suite == "full") {
    const std::vector<ObjectDef> objects = {
        box(0.09f, 0.06f, 0.04f, 31), box(0.12f, 0.08f, 0.05f, 32), box(0.05f, 0.05f, 0.05f, 33),
        cyl(0.03f, 0.08f, 34),        cyl(0.04f, 0.12f, 35),        cyl(0.045f, 0.10f, 36)};
    const int frames = frames_override > 0 ? frames_override : 150;
    for (size_t o = 0; o < objects.size(); ++o)
      for (int d = 0; d < 3; ++d)
        for (int v = 0; v < 4; ++v)
          for (int k = 0; k < 2; ++k)
            out.push_back(makeSeq(objects[o], distances[d], variants[v],
                                  5000u + static_cast<unsigned>(((o * 3 + d) * 4 + v) * 2 + k),
                                  frames));
  } else {
    throw Error("unknown suite '" + suite + "' (quick|full|holdout)");
  }
  return out;
}

Mesh buildMesh(const ObjectDef& o) {
  Mesh m = o.cylinder
               ? makeCylinder(o.radius, o.height, 32, synth::makeCylinderTexture(o.texture_seed))
               : makeBox(o.extents, synth::makeBoxTexture(o.extents, o.texture_seed));
  m.name = o.name;
  return m;
}

/// Frames of one sequence, from the raw cache when present, else rendered (and cached).
std::vector<cv::Mat> loadOrRender(const SeqDef& s, const Mesh& mesh, const synth::Sequence& truth,
                                  const std::string& cache_dir, double& render_s) {
  const synth::SequenceSpec& spec = s.spec;
  const size_t frame_bytes = static_cast<size_t>(spec.width) * spec.height * 3;
  std::vector<cv::Mat> frames;
  fs::path file;
  if (!cache_dir.empty()) {
    file = fs::path(cache_dir) / (s.name + "_f" + std::to_string(spec.frames) + "_t" +
                                  std::to_string(s.object.texture_seed) + ".bgr");
    std::ifstream in(file, std::ios::binary);
    if (in && fs::file_size(file) == frame_bytes * spec.frames) {
      for (int i = 0; i < spec.frames; ++i) {
        cv::Mat f(spec.height, spec.width, CV_8UC3);
        in.read(reinterpret_cast<char*>(f.data), static_cast<std::streamsize>(frame_bytes));
        frames.push_back(f);
      }
      if (in) return frames;
      frames.clear();
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  {
    auto context = gl::Context::create();
    synth::SequenceRenderer renderer(*context, mesh, spec);
    for (int i = 0; i < spec.frames; ++i)
      frames.push_back(renderer.renderFrame(i, truth.camera_T_object[i]).clone());
  }
  render_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!file.empty()) {
    fs::create_directories(file.parent_path());
    const fs::path tmp = file.string() + ".tmp" + std::to_string(getpid());
    {
      std::ofstream out(tmp, std::ios::binary);
      for (const cv::Mat& f : frames)
        out.write(reinterpret_cast<const char*>(f.data), static_cast<std::streamsize>(frame_bytes));
    }
    fs::rename(tmp, file);
  }
  return frames;
}

bool g_trace = false;
std::string g_dump_dir;  // --dump: per-frame overlay PNGs

/// The frame with the tracker's overlay and the truth's sharp mesh edges in red.
void dumpFrame(const Tracker& tracker, const Mesh& model, const cv::Mat& frame,
               const Isometry3d& truth, const std::string& seq, size_t index) {
  cv::Mat canvas = tracker.drawOverlay(frame);
  const Camera& camera = tracker.camera();
  for (const GeometryEdge& e : creaseEdges(model, 30.0 * M_PI / 180.0)) {
    const Eigen::Vector3d a = truth * e.a.cast<double>(), b = truth * e.b.cast<double>();
    if (a.z() <= 0 || b.z() <= 0) continue;
    const Eigen::Vector2d pa = camera.project(a), pb = camera.project(b);
    cv::line(canvas, cv::Point2d(pa.x(), pa.y()), cv::Point2d(pb.x(), pb.y()),
             cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
  }
  const fs::path dir = fs::path(g_dump_dir) / seq;
  fs::create_directories(dir);
  char name[32];
  std::snprintf(name, sizeof name, "%04zu.png", index);
  cv::imwrite((dir / name).string(), canvas);
}

struct SeqResult {
  std::string config, seq, kind, variant;
  double distance = 0;
  unsigned seed = 0;
  int frames = 0, lost = 0, first_fail = -1;
  AccuracySummary acc;
  double ms = 0;
};

SeqResult trackSequence(const std::string& label, const TrackerConfig& config, const SeqDef& s,
                        const Mesh& model, const synth::Sequence& truth,
                        const std::vector<cv::Mat>& frames) {
  Tracker tracker(truth.camera, config);
  const int id = tracker.addModel(model);
  tracker.setPose(id, truth.camera_T_object[0]);
  std::vector<PoseError> errors;
  SeqResult r;
  r.config = label;
  r.seq = s.name;
  r.kind = s.object.cylinder ? "cylinder" : "box";
  r.variant = synth::toString(s.spec.variant);
  r.distance = s.spec.distance_m;
  r.seed = s.spec.seed;
  double total_ms = 0;
  const bool compare = g_trace && getenv("BLORT_EVAL_COMPARE");
  const bool trace_path = compare && getenv("BLORT_EVAL_PATH");
  std::unique_ptr<gl::Context> compare_context;
  std::unique_ptr<gl::MeshRenderer> compare_renderer;
  std::unique_ptr<Likelihood> compare_lh;
  int compare_id = 0;
  if (compare) {
    compare_context = gl::Context::create();
    gl::ScopedCurrent current(*compare_context);
    compare_renderer = std::make_unique<gl::MeshRenderer>(*compare_context, model);
    // Scored under the likelihood the tracker evaluates with: the GL atlas for backend gl,
    // else the CPU backend's function (gl-samples evaluates that one on the GPU).
    if (chooseLikelihoodBackend(config, *compare_context) == LikelihoodBackend::GlAtlas)
      compare_lh = std::make_unique<GlLikelihood>(*compare_context, truth.camera,
                                                  config.camera_edges, config.model_edges,
                                                  glLikelihoodOptions(config, *compare_context));
    else
      compare_lh = std::make_unique<CpuLikelihood>(truth.camera, config.camera_edges,
                                                   config.model_edges, config.max_model_edge_points,
                                                   static_cast<float>(config.geometry_edge_weight));
    compare_id = compare_lh->addObject(*compare_renderer);
    std::fprintf(stderr, "    compare: scored under the %s likelihood\n",
                 compare_lh->name().c_str());
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const ObjectEstimate e = tracker.track(frames[i]).at(id);
    total_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const PoseError err = poseError(e.camera_T_object, truth.camera_T_object[i]);
    errors.push_back(err);
    if (e.state == TrackState::Lost) ++r.lost;
    if (compare) {  // debugging aid: does the truth score better than the estimate?
      gl::ScopedCurrent current(*compare_context);
      compare_lh->setFrame(toGreyFloat(frames[i]), cv::Rect(0, 0, frames[i].cols, frames[i].rows));
      gl::ShadingOptions sh;
      sh.use_texture = model.face_textured;
      compare_lh->setRepresentative(compare_id, e.camera_T_object, sh);
      compare_lh->setCoarseness(0.0);
      std::vector<EdgeScore> sc;
      compare_lh->evaluate(compare_id, {e.camera_T_object, truth.camera_T_object[i]}, sc);
      // Under the same re-projection: c along the straight se(3) path estimate -> truth.
      std::vector<EdgeScore> path_scores;
      if (trace_path) {
        const Vector6d step = se3Log(e.camera_T_object.inverse() * truth.camera_T_object[i]);
        std::vector<Isometry3d> path;
        for (int k = 0; k <= 10; ++k) path.push_back(e.camera_T_object * se3Exp(step * (k / 10.0)));
        compare_lh->evaluate(compare_id, path, path_scores);
      }
      // The truth again, with the edge texture re-projected at the truth itself: the first
      // comparison favours the estimate, whose own view supplied the texture edges.
      compare_lh->setRepresentative(compare_id, truth.camera_T_object[i], sh);
      std::vector<EdgeScore> own;
      compare_lh->evaluate(compare_id, {truth.camera_T_object[i]}, own);
      const double nm = std::max({sc[0].n, sc[1].n, own[0].n});
      const Eigen::AngleAxisd error_axis(
          (truth.camera_T_object[i].inverse() * e.camera_T_object).rotation());
      std::fprintf(
          stderr,
          "    compare %3zu  c(est) %.3f c(gt) %.3f c(gt|gt) %.3f  n %.0f %.0f %.0f  m %.0f "
          "%.0f %.0f  error axis (object) %.2f %.2f %.2f\n",
          i, edgeConfidence(sc[0], nm), edgeConfidence(sc[1], nm), edgeConfidence(own[0], nm),
          sc[0].n, sc[1].n, own[0].n, sc[0].m, sc[1].m, own[0].m, error_axis.axis().x(),
          error_axis.axis().y(), error_axis.axis().z());
      if (trace_path) {
        double path_n_max = 0;
        for (const EdgeScore& x : path_scores) path_n_max = std::max<double>(path_n_max, x.n);
        std::fprintf(stderr, "    path %3zu ", i);
        for (const EdgeScore& x : path_scores)
          std::fprintf(stderr, " %.3f", edgeConfidence(x, path_n_max));
        std::fprintf(stderr, "\n");
      }
    }
    if (!g_dump_dir.empty())
      dumpFrame(tracker, model, frames[i], truth.camera_T_object[i], s.name, i);
    if (g_trace) {
      const Eigen::Vector3d d =
          e.camera_T_object.translation() - truth.camera_T_object[i].translation();
      const PoseError motion =
          poseError(truth.camera_T_object[i], truth.camera_T_object[i > 0 ? i - 1 : 0]);
      std::fprintf(stderr,
                   "    %s %3zu  t %7.2f mm (%6.2f %6.2f %6.2f)  r %6.2f deg  c %.3f raw %.3f %s  "
                   "motion %.1f mm %.1f deg\n",
                   s.name.c_str(), i, 1000 * err.translation_m, 1000 * d.x(), 1000 * d.y(),
                   1000 * d.z(), err.rotation_rad * 180 / M_PI, e.confidence, e.raw_confidence,
                   toString(e.state), 1000 * motion.translation_m,
                   motion.rotation_rad * 180 / M_PI);
    }
    if (r.first_fail < 0 && (err.translation_m > 0.05 || err.rotation_rad > 5 * M_PI / 180))
      r.first_fail = static_cast<int>(i);
  }
  r.frames = static_cast<int>(frames.size());
  r.acc = summarizeAccuracy(errors);
  r.ms = total_ms / std::max<size_t>(1, frames.size());
  return r;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// 95% interval of the mean of `values`, by bootstrap over them (2000 resamples, fixed seed).
/// For success rates per sequence it says how far a suite's mean could move with other
/// sequences of the same kind: differences between configs inside it are not evidence.
std::pair<double, double> bootstrapMeanInterval(const std::vector<double>& values) {
  if (values.size() < 2)
    return {values.empty() ? 0.0 : values[0], values.empty() ? 0.0 : values[0]};
  std::mt19937 rng(12345);
  std::uniform_int_distribution<size_t> pick(0, values.size() - 1);
  std::vector<double> means(2000);
  for (double& m : means) {
    double sum = 0;
    for (size_t i = 0; i < values.size(); ++i) sum += values[pick(rng)];
    m = sum / values.size();
  }
  std::sort(means.begin(), means.end());
  return {means[50], means[1949]};
}

struct Group {
  int seqs = 0, frames = 0, lost = 0, perfect = 0;
  double success_sum = 0, ms_sum = 0, min_success = 1;
  std::vector<double> med_t, med_r, success;
  void add(const SeqResult& r) {
    ++seqs;
    success.push_back(r.acc.success_rate);
    frames += r.frames;
    lost += r.lost;
    perfect += r.acc.success_rate >= 0.999;
    success_sum += r.acc.success_rate;
    min_success = std::min(min_success, r.acc.success_rate);
    ms_sum += r.ms * r.frames;
    med_t.push_back(r.acc.median_translation_m);
    med_r.push_back(r.acc.median_rotation_rad);
  }
};

void printGroups(const std::vector<SeqResult>& results, const std::string& label) {
  std::map<std::string, Group> groups;
  std::vector<std::string> order;
  auto add = [&](const std::string& key, const SeqResult& r) {
    if (!groups.count(key)) order.push_back(key);
    groups[key].add(r);
  };
  for (const SeqResult& r : results) {
    if (r.config != label) continue;
    add("ALL", r);
    add("variant=" + r.variant, r);
    add("kind=" + r.kind, r);
    add("dist=" + fmt("%.2f", r.distance), r);
  }
  std::sort(order.begin() + 1, order.end());
  std::printf("\n## config %s\n", label.c_str());
  std::printf(
      "| group | seqs | success (mean) | 95%% interval | min seq | seqs 100%% | median t mm | "
      "median r deg | lost frames | ms/frame |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (const std::string& k : order) {
    const Group& g = groups[k];
    const auto interval = bootstrapMeanInterval(g.success);
    std::printf("| %s | %d | %.1f%% | %.1f-%.1f%% | %.0f%% | %d | %.2f | %.2f | %d | %.2f |\n",
                k.c_str(), g.seqs, 100 * g.success_sum / g.seqs, 100 * interval.first,
                100 * interval.second, 100 * g.min_success, g.perfect, 1000 * median(g.med_t),
                median(g.med_r) * 180 / M_PI, g.lost, g.ms_sum / std::max(1, g.frames));
  }
  std::fflush(stdout);
}

std::vector<std::string> split(const std::string& s, char c) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, c);)
    if (!item.empty()) out.push_back(item);
  return out;
}

int run(int argc, char** argv) {
  std::map<std::string, std::string> opt;
  bool verbose = false, direct_model = false;
  g_trace = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("%s", kUsage);
      return 0;
    }
    if (a == "--trace") {
      g_trace = true;
      continue;
    }
    if (a == "--verbose" || a == "--direct-model") {
      (a == "--verbose" ? verbose : direct_model) = true;
      continue;
    }
    if (a.rfind("--", 0) != 0 || i + 1 >= argc)
      throw Error("bad argument '" + a + "' (see --help)");
    const std::string key = a.substr(2);
    if (key != "suite" && key != "config" && key != "csv" && key != "threads" && key != "frames" &&
        key != "filter" && key != "cache" && key != "motion" && key != "dump")
      throw Error("unknown option '" + a + "' (see --help)");
    opt[key] = argv[++i];
  }
  auto get = [&](const std::string& k, const std::string& def) {
    return opt.count(k) ? opt[k] : def;
  };
  const std::string suite = get("suite", "quick");
  std::string cache = get("cache", "/tmp/blort_eval_cache");
  if (cache == "none") cache.clear();
  const std::string filter = get("filter", "");
  g_dump_dir = get("dump", "");
  if (opt.count("motion")) {
    const std::vector<std::string> m = split(opt["motion"], ',');
    if (m.size() != 3) throw Error("--motion expects R,T,B");
    g_rot = std::stod(m[0]);
    g_trans = std::stod(m[1]) / 1000;
    g_burst = std::stod(m[2]);
  }

  std::vector<std::pair<std::string, TrackerConfig>> configs;
  for (const std::string& path : split(get("config", "default"), ',')) {
    if (path == "default")
      configs.emplace_back("default", TrackerConfig());
    else
      configs.emplace_back(fs::path(path).stem().string(), TrackerConfig::load(path));
  }
  std::vector<SeqDef> seqs;
  for (const SeqDef& s : makeSuite(suite, std::atoi(get("frames", "0").c_str())))
    if (filter.empty() || s.name.find(filter) != std::string::npos) seqs.push_back(s);
  if (seqs.empty()) throw Error("no sequence matches the filter");
  std::fprintf(stderr, "blort_eval: suite %s, %zu sequences, %zu configs, OMP_NUM_THREADS=%s\n",
               suite.c_str(), seqs.size(), configs.size(),
               getenv("OMP_NUM_THREADS") ? getenv("OMP_NUM_THREADS") : "(default)");

  std::vector<SeqResult> results;
  std::map<std::string, Mesh> models;  // what the tracker sees: OBJ round trip, like the CLI
  double render_s = 0;
  const fs::path model_dir =
      (cache.empty() ? fs::temp_directory_path() / ("blort_eval_models_" + std::to_string(getpid()))
                     : fs::path(cache) / "models");
  for (size_t si = 0; si < seqs.size(); ++si) {
    const SeqDef& s = seqs[si];
    const Mesh mesh = buildMesh(s.object);
    if (!models.count(s.object.name)) {
      const fs::path dir =
          model_dir / (s.object.name + "_t" + std::to_string(s.object.texture_seed));
      fs::create_directories(dir);
      saveMeshObj(mesh, (dir / "model.obj").string());
      models[s.object.name] = direct_model ? mesh : loadMesh((dir / "model.obj").string());
    }
    const synth::Sequence truth = synth::makeTrajectory(s.spec, mesh);
    if (getenv("BLORT_EVAL_PROFILE")) {  // debugging aid: likelihood along z and x around the truth
      const TrackerConfig& c = configs.front().second;
      auto context = gl::Context::create();
      gl::ScopedCurrent current(*context);
      gl::MeshRenderer r(*context, models[s.object.name]);
      CpuLikelihood lh(truth.camera, c.camera_edges, c.model_edges, c.max_model_edge_points,
                       static_cast<float>(c.geometry_edge_weight));
      const int id = lh.addObject(r);
      const int f = std::atoi(getenv("BLORT_EVAL_PROFILE"));
      std::vector<cv::Mat> one = loadOrRender(s, mesh, truth, cache, render_s);
      lh.setFrame(toGreyFloat(one[f]), cv::Rect(0, 0, 640, 480));
      lh.setRepresentative(id, truth.camera_T_object[f], {});
      std::vector<Isometry3d> poses;
      for (int axis = 0; axis < 3; ++axis)
        for (int k = -10; k <= 10; ++k) {
          Isometry3d p = truth.camera_T_object[f];
          p.translation()(axis) += 0.001 * k;
          poses.push_back(p);
        }
      std::vector<EdgeScore> sc;
      lh.evaluate(id, poses, sc);
      double nmax = 0;
      for (auto& e : sc) nmax = std::max<double>(nmax, e.n);
      for (int axis = 0; axis < 3; ++axis) {
        std::fprintf(stderr, "profile %s axis %c:", s.name.c_str(), "xyz"[axis]);
        for (int k = 0; k <= 20; ++k)
          std::fprintf(stderr, " %+dmm:%.4f", k - 10, edgeConfidence(sc[axis * 21 + k], nmax));
        std::fprintf(stderr, "\n");
      }
      continue;
    }
    if (getenv("BLORT_EVAL_DUMP")) {  // debugging aid: generated vs tracked model at frame 0
      auto context = gl::Context::create();
      gl::ScopedCurrent current(*context);
      gl::MeshRenderer a(*context, mesh), b(*context, models[s.object.name]);
      const std::string base = std::string(getenv("BLORT_EVAL_DUMP")) + "/" + s.name;
      cv::imwrite(base + "_gen.png", a.render(truth.camera, truth.camera_T_object[0]).colour);
      cv::imwrite(base + "_obj.png", b.render(truth.camera, truth.camera_T_object[0]).colour);
    }
    const std::vector<cv::Mat> frames = loadOrRender(s, mesh, truth, cache, render_s);
    for (const auto& [label, config] : configs) {
      SeqResult r = trackSequence(label, config, s, models[s.object.name], truth, frames);
      if (verbose || configs.size() == 1)
        std::fprintf(stderr,
                     "  [%zu/%zu] %-10s %-34s success %5.1f%%  t %6.2f mm  r %5.2f deg  lost %3d  "
                     "fail@%4d  %6.2f ms\n",
                     si + 1, seqs.size(), label.c_str(), s.name.c_str(), 100 * r.acc.success_rate,
                     1000 * r.acc.median_translation_m, r.acc.median_rotation_rad * 180 / M_PI,
                     r.lost, r.first_fail, r.ms);
      results.push_back(r);
    }
    if (configs.size() > 1 && !verbose)
      std::fprintf(stderr, "  [%zu/%zu] %s done\n", si + 1, seqs.size(), s.name.c_str());
  }
  if (render_s > 0) std::fprintf(stderr, "rendered frames in %.1f s\n", render_s);

  std::printf("# blort_eval suite %s: %zu sequences, success = within 5 cm / 5 deg\n",
              suite.c_str(), seqs.size());
  for (const auto& c : configs) printGroups(results, c.first);
  if (configs.size() > 1) {
    // Paired over sequences: config minus the first config, sequence by sequence. Its interval
    // holds the chaotic part too (a changed parameter flips some divergences either way).
    std::map<std::string, double> first_success;
    for (const SeqResult& r : results)
      if (r.config == configs.front().first) first_success[r.seq] = r.acc.success_rate;
    std::printf(
        "\n## comparison (difference: paired over sequences, vs %s)\n"
        "| config | success | difference | 95%% interval | min seq | median t mm | median r deg | "
        "lost | ms/frame |\n"
        "|---|---|---|---|---|---|---|---|---|\n",
        configs.front().first.c_str());
    for (const auto& c : configs) {
      Group g;
      std::vector<double> differences;
      for (const SeqResult& r : results)
        if (r.config == c.first) {
          g.add(r);
          const auto it = first_success.find(r.seq);
          if (it != first_success.end()) differences.push_back(r.acc.success_rate - it->second);
        }
      const auto interval = bootstrapMeanInterval(differences);
      const double mean_difference = std::accumulate(differences.begin(), differences.end(), 0.0) /
                                     std::max<size_t>(1, differences.size());
      std::printf("| %s | %.1f%% | %+.1f | %+.1f..%+.1f | %.0f%% | %.2f | %.2f | %d | %.2f |\n",
                  c.first.c_str(), 100 * g.success_sum / g.seqs, 100 * mean_difference,
                  100 * interval.first, 100 * interval.second, 100 * g.min_success,
                  1000 * median(g.med_t), median(g.med_r) * 180 / M_PI, g.lost,
                  g.ms_sum / std::max(1, g.frames));
    }
  }
  if (opt.count("csv")) {
    std::ofstream csv(opt["csv"]);
    if (!csv) throw Error(opt["csv"] + ": cannot write CSV");
    csv << "config,sequence,kind,distance_m,variant,seed,frames,success_rate,median_translation_mm,"
           "median_rotation_deg,lost_frames,first_fail,ms_per_frame\n";
    for (const SeqResult& r : results)
      csv << r.config << ',' << r.seq << ',' << r.kind << ',' << r.distance << ',' << r.variant
          << ',' << r.seed << ',' << r.frames << ',' << r.acc.success_rate << ','
          << 1000 * r.acc.median_translation_m << ',' << r.acc.median_rotation_rad * 180 / M_PI
          << ',' << r.lost << ',' << r.first_fail << ',' << r.ms << '\n';
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // libgomp reads its environment when the library is loaded, before main: set the OpenMP
  // variables and re-execute once so that they take effect.
  if (!getenv("BLORT_EVAL_REEXEC")) {
    setenv("BLORT_EVAL_REEXEC", "1", 1);
    setenv("OMP_WAIT_POLICY", "PASSIVE", 0);  // like the CLI: no spinning next to llvmpipe
    for (int i = 1; i + 1 < argc; ++i)
      if (!std::strcmp(argv[i], "--threads")) setenv("OMP_NUM_THREADS", argv[i + 1], 1);
    execv("/proc/self/exe", argv);  // falls through on failure: run with the current settings
  }
  cv::setNumThreads(1);
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "blort_eval: error: %s\n", e.what());
    return 1;
  }
}
