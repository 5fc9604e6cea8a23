// Likelihood backends against the plain C++ reference (tests/support/reference_likelihood.h)
// on a real GL context: a textured box rendered at a "true" pose over mid-grey, a
// representative pose near it and 40 particles around that.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <numeric>
#include <random>

#include "blort/core/error.h"
#include "blort/gl/renderer.h"
#include "blort/synth/sequence.h"
#include "blort/tracker/config.h"
#include "blort/tracker/cpu_likelihood.h"
#include "blort/tracker/gl_likelihood.h"
#include "blort/tracker/gl_sample_likelihood.h"
#include "support/reference_likelihood.h"

namespace blort {
namespace {

const Eigen::Vector3f kExtents(0.10f, 0.07f, 0.05f);
constexpr int kParticles = 40;

Isometry3d poseFrom(const Eigen::Vector3d& rotation, const Eigen::Vector3d& translation) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = so3Exp(rotation);
  T.translation() = translation;
  return T;
}

/// Per face of the mesh: cosine between the outward normal and the direction to the camera.
std::vector<double> faceCosines(const Mesh& mesh, const Isometry3d& pose) {
  std::vector<double> best(mesh.faceCount(), -1.0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (uint32_t v : mesh.triangles[t]) centre += pose * mesh.vertices[v].cast<double>();
    centre /= 3;
    const Eigen::Vector3d n = pose.linear() * mesh.triangleNormal(t).cast<double>();
    double& b = best[mesh.triangle_face[t]];
    b = std::max(b, -n.dot(centre.normalized()));
  }
  return best;
}

/// Mean image displacement of the projected box corners between two poses (pixels): what the
/// edge likelihood can see, unlike depth errors.
double cornerDistance(const Camera& camera, const Mesh& mesh, const Isometry3d& a,
                      const Isometry3d& b) {
  double sum = 0;
  for (const Eigen::Vector3f& v : mesh.vertices)
    sum += (camera.project(a * v.cast<double>()) - camera.project(b * v.cast<double>())).norm();
  return sum / mesh.vertices.size();
}

std::vector<double> confidences(const std::vector<EdgeScore>& scores) {
  double n_max = 0;
  for (const EdgeScore& s : scores) n_max = std::max<double>(n_max, s.n);
  std::vector<double> c;
  for (const EdgeScore& s : scores) c.push_back(edgeConfidence(s, n_max));
  return c;
}

std::vector<double> ranks(const std::vector<double>& v) {
  std::vector<int> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    for (size_t k = i; k <= j; ++k) r[order[k]] = 0.5 * (i + j);  // ties share the mean rank
    i = j + 1;
  }
  return r;
}

double spearman(const std::vector<double>& a, const std::vector<double>& b) {
  const std::vector<double> ra = ranks(a), rb = ranks(b);
  const double mean = (ra.size() - 1) / 2.0;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - mean) * (rb[i] - mean);
    saa += (ra[i] - mean) * (ra[i] - mean);
    sbb += (rb[i] - mean) * (rb[i] - mean);
  }
  return sab / std::sqrt(saa * sbb);
}

/// 0-based rank of element i when sorted by decreasing value.
int rankFromTop(const std::vector<double>& v, size_t i) {
  int above = 0;
  for (double x : v) above += x > v[i];
  return above;
}

double maxAbsDifference(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

/// The shared scene: GL context, textured box, camera frame, representative pose, particles.
class LikelihoodTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    context = gl::Context::create();
    context->makeCurrent();
    camera = std::make_unique<Camera>(
        640, 480, (Eigen::Matrix3d() << 600, 0, 320, 0, 600, 240, 0, 0, 1).finished());
    mesh = makeBox(kExtents, synth::makeBoxTexture(kExtents, 3));
    renderer = std::make_unique<gl::MeshRenderer>(*context, mesh);
    truth = poseFrom({0.45, 0.6, 0.12}, {0.012, -0.008, 0.5});
    representative =
        poseFrom(Eigen::Vector3d(0.45, 0.6, 0.12) + Eigen::Vector3d(0.012, -0.01, 0.008),
                 {0.0135, -0.0065, 0.502});

    // Camera frame: the lit, textured box over a mid-grey background.
    gl::ShadingOptions lit;
    lit.light_textured = true;
    const gl::RenderedView view = renderer->render(*camera, truth, lit);
    cv::Mat frame(view.colour.size(), CV_8UC3, cv::Scalar::all(128));
    view.colour.copyTo(frame, view.depth > 0);
    grey = toGreyFloat(frame);
    const cv::Rect r = gl::MeshRenderer::projectedBounds(mesh, *camera, representative, 0);
    const int margin = static_cast<int>(0.4 * std::max(r.width, r.height)) + 24;
    roi = cv::Rect(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin) &
          cv::Rect(0, 0, 640, 480);

    // Fig. 5 decision as the tracker makes it: texture edges on faces seen within 70 degrees.
    const std::vector<double> cosine = faceCosines(mesh, representative);
    shading.use_texture.resize(mesh.faceCount());
    for (size_t f = 0; f < mesh.faceCount(); ++f)
      shading.use_texture[f] = cosine[f] >= std::cos(70 * M_PI / 180);

    std::mt19937 rng(11);
    std::uniform_real_distribution<double> unit(-1, 1);
    particles.clear();
    for (int i = 0; i < kParticles; ++i) {
      Eigen::Vector3d axis(unit(rng), unit(rng), unit(rng));
      const double angle = std::abs(unit(rng)) * 3 * M_PI / 180;
      Isometry3d p = representative;
      p.linear() = so3Exp(axis.normalized() * angle) * representative.linear();
      p.translation() += 0.005 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
      particles.push_back(p);
    }
  }

  static void TearDownTestSuite() {
    renderer.reset();
    context->release();
    context.reset();
  }

  /// Runs one backend over the scene's frame, representative view and particles.
  static std::vector<EdgeScore> run(Likelihood& likelihood, const std::vector<Isometry3d>& poses) {
    const int id = likelihood.addObject(*renderer);
    likelihood.setFrame(grey, roi);
    likelihood.setRepresentative(id, representative, shading);
    std::vector<EdgeScore> scores;
    likelihood.evaluate(id, poses, scores);
    return scores;
  }

  static std::unique_ptr<test::ReferenceLikelihood> makeReference(double scale = 1.0) {
    auto reference = std::make_unique<test::ReferenceLikelihood>(
        *camera, config.camera_edges, config.model_edges,
        test::ReferenceLikelihood::Bias{EdgeVisibilityBias::kAbsoluteM,
                                        EdgeVisibilityBias::kRelative});
    reference->setScale(scale);
    return reference;
  }

  static GlLikelihoodOptions fullResolution(AtlasReduction reduction = AtlasReduction::Auto) {
    GlLikelihoodOptions options;
    options.reduction = reduction;
    options.scale = 1.0;
    return options;
  }

  /// Index of the particle closest to the truth.
  static size_t closestToTruth() {
    size_t best = 0;
    for (size_t i = 1; i < particles.size(); ++i)
      if (cornerDistance(*camera, mesh, particles[i], truth) <
          cornerDistance(*camera, mesh, particles[best], truth))
        best = i;
    return best;
  }

  static inline std::unique_ptr<gl::Context> context;
  static inline std::unique_ptr<Camera> camera;
  static inline Mesh mesh;
  static inline std::unique_ptr<gl::MeshRenderer> renderer;
  static inline Isometry3d truth, representative;
  static inline cv::Mat grey;
  static inline cv::Rect roi;
  static inline gl::ShadingOptions shading;
  static inline std::vector<Isometry3d> particles;
  // The GL edge chain locates edges on pixel centres; EdgeParams::subpixel (a CPU-chain
  // refinement) is off so that GL, CPU and reference compute the same function here.
  static TrackerConfig pixelAccurateConfig() {
    TrackerConfig c;
    c.camera_edges.subpixel = false;
    c.model_edges.subpixel = false;
    return c;
  }
  static inline const TrackerConfig config = pixelAccurateConfig();
};

TEST(OrientationCode, AgreesWithAtan2OnEveryDirection) {
  // The polynomial arctangent against std::atan2: the same code except where the exact angle is
  // within 1e-4 rad of a rounding boundary, never more than one step off, and mod pi.
  auto reference = [](double gx, double gy) {
    double theta = std::atan2(gy, gx);
    if (theta < 0) theta += M_PI;
    return static_cast<int>(std::lround(theta / M_PI * 256.0)) & 255;
  };
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  int differing = 0;
  for (int i = 0; i < 200000; ++i) {
    const float gx = u(rng) * (i % 3 == 0 ? 1e-3f : 1.0f), gy = u(rng);
    const int exact = reference(gx, gy), fast = orientationCode(gx, gy);
    const int step = std::min((exact - fast) & 255, (fast - exact) & 255);
    ASSERT_LE(step, 1) << gx << "," << gy;
    if (step == 0) continue;
    ++differing;
    double theta = std::atan2(static_cast<double>(gy), static_cast<double>(gx));
    const double boundary = std::fabs(std::remainder(theta / M_PI * 256.0 - 0.5, 1.0));
    EXPECT_LT(boundary * M_PI / 256.0, 1e-4) << gx << "," << gy;
  }
  EXPECT_LT(differing, 200);
  // Axis directions and their opposites (mod pi).
  EXPECT_EQ(orientationCode(1, 0), 0);
  EXPECT_EQ(orientationCode(-1, 0), 0);
  EXPECT_EQ(orientationCode(0, 1), 128);
  EXPECT_EQ(orientationCode(0, -1), 128);
  EXPECT_EQ(orientationCode(1, 1), 64);
  EXPECT_EQ(orientationCode(-1, -1), 64);
  EXPECT_EQ(orientationCode(-1, 1), 192);
  EXPECT_EQ(orientationCode(0, 0), 0);
}

TEST(NearestSeeds, MatchesBruteForce) {
  std::mt19937 rng(5);
  for (const double density : {0.002, 0.02, 0.2}) {
    cv::Mat seeds(61, 97, CV_8U, cv::Scalar(0));
    std::bernoulli_distribution is_seed(density);
    for (int y = 0; y < seeds.rows; ++y)
      for (int x = 0; x < seeds.cols; ++x) seeds.at<uint8_t>(y, x) = is_seed(rng) ? 255 : 0;
    seeds.at<uint8_t>(30, 0) = 255;  // at least one seed, on the border
    const float max_distance = 10.5f;
    cv::Mat nearest, squared;
    blort::nearestSeeds(seeds, max_distance, nearest, squared);
    int mismatches = 0, reached = 0;
    for (int y = 0; y < seeds.rows; ++y)
      for (int x = 0; x < seeds.cols; ++x) {
        int best = std::numeric_limits<int>::max();
        for (int v = 0; v < seeds.rows; ++v)
          for (int u = 0; u < seeds.cols; ++u)
            if (seeds.at<uint8_t>(v, u))
              best = std::min(best, (u - x) * (u - x) + (v - y) * (v - y));
        const cv::Vec2i seed = nearest.at<cv::Vec2i>(y, x);
        if (best > max_distance * max_distance) {
          mismatches += seed != cv::Vec2i(-1, -1);
          continue;
        }
        ++reached;
        if (seed[0] < 0 || seed[1] < 0) {
          ++mismatches;
          continue;
        }
        const int u = seed[0], v = seed[1];
        const int d = (u - x) * (u - x) + (v - y) * (v - y);
        mismatches += !seeds.at<uint8_t>(v, u) || d != best || squared.at<int>(y, x) != best;
      }
    EXPECT_EQ(mismatches, 0) << "density " << density;
    EXPECT_GT(reached, 300) << "density " << density;
  }
  cv::Mat nearest, squared;
  blort::nearestSeeds(cv::Mat::zeros(8, 8, CV_8U), 5.0f, nearest, squared);
  cv::Mat none;
  cv::extractChannel(nearest, none, 0);
  EXPECT_EQ(cv::countNonZero(none == -1), 64);
  EXPECT_THROW(blort::nearestSeeds(cv::Mat::zeros(8, 8, CV_32F), 5.0f, nearest, squared),
               blort::Error);
}

TEST_F(LikelihoodTest, CameraEdgesMatchCpuChain) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges);
  gl_likelihood.setFrame(grey, roi);
  const EdgeImage gpu = gl_likelihood.cameraEdges();
  const EdgeImage cpu = spreadEdges(thinEdges(grey, roi, config.camera_edges), config.camera_edges);
  ASSERT_EQ(gpu.roi, cpu.roi);
  const cv::Mat thin_gpu = gpu.distance == 0, thin_cpu = cpu.distance == 0;
  const int both = cv::countNonZero(thin_gpu & thin_cpu),
            either = cv::countNonZero(thin_gpu | thin_cpu);
  ASSERT_GT(either, 500);
  EXPECT_GT(double(both) / either, 0.97) << both << " of " << either << " thin pixels agree";
  // Spreading: distance codes (quarter pixels, all coarseness levels) and finest strengths.
  const double same_distance =
      cv::countNonZero(gpu.distance == cpu.distance) / double(gpu.distance.total());
  // Strength from the quarter-pixel distance differs from the CPU's exact-distance rounding by
  // at most a few levels.
  cv::Mat strength_difference;
  cv::absdiff(gpu.strength, cpu.strength, strength_difference);
  const double same_strength =
      cv::countNonZero(strength_difference <= 3) / double(gpu.strength.total());
  std::printf("camera edges: thin IoU %.4f, equal distance %.4f, strength within 3/255 %.4f\n",
              double(both) / either, same_distance, same_strength);
  EXPECT_GT(same_distance, 0.97);
  EXPECT_GT(same_strength, 0.99);
  int close_orientation = 0;
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x) {
      if (!thin_gpu.at<uint8_t>(y, x) || !thin_cpu.at<uint8_t>(y, x)) continue;
      const int d = (gpu.orientation.at<uint8_t>(y, x) - cpu.orientation.at<uint8_t>(y, x)) & 255;
      close_orientation += std::min(d, 256 - d) <= 1;
    }
  EXPECT_GT(double(close_orientation) / both, 0.99);
}

TEST_F(LikelihoodTest, ModelEdgeTextureMatchesReference) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges,
                             fullResolution());
  const auto reference = makeReference();
  run(gl_likelihood, {});
  run(*reference, {});
  cv::Rect gl_roi;
  const cv::Mat texture = gl_likelihood.modelEdgeTexture(0, &gl_roi);
  ASSERT_FALSE(texture.empty());
  std::vector<cv::Mat> channels;
  cv::split(texture, channels);
  const int gl_count = cv::countNonZero(channels[0] >= 0);
  const int ref_count = reference->modelEdgeCount(0);
  ASSERT_GT(ref_count, 300);
  EXPECT_NEAR(gl_count, ref_count, 0.03 * ref_count);
  // Texels with an offset are silhouette edges attached from the background side.
  EXPECT_GT(cv::countNonZero(channels[2] != 0) + cv::countNonZero(channels[3] != 0), 20);
}

TEST_F(LikelihoodTest, GlAgreesWithReference) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges,
                             fullResolution());
  const auto reference = makeReference();
  const std::vector<EdgeScore> gl_scores = run(gl_likelihood, particles);
  const std::vector<EdgeScore> ref_scores = run(*reference, particles);
  ASSERT_EQ(gl_likelihood.workingScale(0), 1.0);
  double n_difference = 0;
  for (size_t i = 0; i < particles.size(); ++i) {
    ASSERT_GT(ref_scores[i].n, 200) << i;
    EXPECT_NEAR(gl_scores[i].n, ref_scores[i].n, 0.1 * ref_scores[i].n) << i;
    n_difference = std::max<double>(n_difference,
                                    std::abs(gl_scores[i].n - ref_scores[i].n) / ref_scores[i].n);
  }
  std::printf("gl vs reference: max relative |dn| = %.4f\n", n_difference);
  const std::vector<double> c_gl = confidences(gl_scores), c_ref = confidences(ref_scores);
  const double difference = maxAbsDifference(c_gl, c_ref);
  const double rho = spearman(c_gl, c_ref);
  std::printf("gl vs reference: max |dc| = %.4f, spearman %.3f\n", difference, rho);
  EXPECT_LT(difference, 0.03);
  EXPECT_GT(rho, 0.8);

  // The coarsest spreading of the coarse-to-fine schedule agrees just as well.
  gl_likelihood.setCoarseness(1.0);
  reference->setCoarseness(1.0);
  std::vector<EdgeScore> gl_coarse, ref_coarse;
  gl_likelihood.evaluate(0, particles, gl_coarse);
  reference->evaluate(0, particles, ref_coarse);
  const std::vector<double> cc_gl = confidences(gl_coarse), cc_ref = confidences(ref_coarse);
  std::printf("coarse: gl vs reference: max |dc| = %.4f, spearman %.3f\n",
              maxAbsDifference(cc_gl, cc_ref), spearman(cc_gl, cc_ref));
  EXPECT_LT(maxAbsDifference(cc_gl, cc_ref), 0.03);
  EXPECT_GT(maxAbsDifference(cc_gl, c_gl), 0.01) << "coarseness should change the scores";
}

// The strength texture is rewritten only when the coarseness or the frame changes, and only
// the previous ROI is cleared: a moved ROI and a round trip through another coarseness must
// leave exactly the scores of a fresh backend.
TEST_F(LikelihoodTest, GlStrengthFollowsRoiAndCoarseness) {
  // The second frame's ROI covers only the left half of the object: stale strength from the
  // first frame's wider ROI would show up in the right half.
  const cv::Rect half(roi.x, roi.y, roi.width / 2, roi.height);
  GlLikelihood fresh(*context, *camera, config.camera_edges, config.model_edges, fullResolution());
  const int fresh_id = fresh.addObject(*renderer);
  fresh.setFrame(grey, half);
  fresh.setRepresentative(fresh_id, representative, shading);
  std::vector<EdgeScore> expected;
  fresh.evaluate(fresh_id, particles, expected);

  GlLikelihood reused(*context, *camera, config.camera_edges, config.model_edges, fullResolution());
  const int id = reused.addObject(*renderer);
  // First a frame whose ROI covers the object's neighbourhood and more (strength written there).
  reused.setFrame(grey, cv::Rect(0, 0, camera->width(), camera->height()));
  reused.setRepresentative(id, representative, shading);
  std::vector<EdgeScore> scores;
  reused.setCoarseness(1.0);
  reused.evaluate(id, particles, scores);
  reused.setCoarseness(0.0);
  reused.evaluate(id, particles, scores);
  reused.evaluate(id, particles, scores);
  std::vector<EdgeScore> wide = scores;
  // Then the half ROI: edges outside it must be gone.
  reused.setFrame(grey, half);
  reused.setRepresentative(id, representative, shading);
  reused.setCoarseness(1.0);
  reused.evaluate(id, particles, scores);
  reused.setCoarseness(0.0);
  reused.evaluate(id, particles, scores);
  ASSERT_EQ(scores.size(), expected.size());
  double wide_m = 0, half_m = 0;
  for (size_t i = 0; i < scores.size(); ++i) {
    wide_m += wide[i].m;
    half_m += expected[i].m;
    EXPECT_FLOAT_EQ(scores[i].m, expected[i].m) << i;
    EXPECT_FLOAT_EQ(scores[i].n, expected[i].n) << i;
  }
  EXPECT_GT(wide_m, 1.2 * half_m) << "the half ROI should lose camera edges";
}

TEST_F(LikelihoodTest, CpuAgreesWithReference) {
  CpuLikelihood cpu(*camera, config.camera_edges, config.model_edges, 1 << 20);
  const auto reference = makeReference();
  const std::vector<double> c_cpu = confidences(run(cpu, particles));
  const std::vector<double> c_ref = confidences(run(*reference, particles));
  const double difference = maxAbsDifference(c_cpu, c_ref);
  const double rho = spearman(c_cpu, c_ref);
  std::printf("cpu vs reference: max |dc| = %.4f, spearman %.3f\n", difference, rho);
  EXPECT_LT(difference, 0.05);
  EXPECT_GT(rho, 0.8);
}

TEST_F(LikelihoodTest, GlSamplesAgreeWithCpu) {
  // The compute-shader evaluation is the CPU backend's function on the GPU: the same m and n up
  // to float summation order and the 16-bit strengths, for every particle, at the finest and the
  // coarsest spreading and back (the strengths follow the coarseness), with the strengths
  // computed by the GPU pass and by the CPU, and zero for poses that show nothing (behind the
  // camera, outside the image, NaN).
  using PairsOn = GlSampleLikelihood::StrengthPairsOn;
  for (PairsOn pairs_on : {PairsOn::Gpu, PairsOn::Cpu}) {
    SCOPED_TRACE(pairs_on == PairsOn::Gpu ? "strength pairs on the GPU" : "on the CPU");
    GlSampleLikelihood gpu(
        *context,
        std::make_unique<CpuLikelihood>(*camera, config.camera_edges, config.model_edges, 1 << 20),
        pairs_on);
    CpuLikelihood cpu(*camera, config.camera_edges, config.model_edges, 1 << 20);
    Isometry3d behind = representative, outside = representative, nan_pose = representative;
    behind.translation().z() = -0.5;
    outside.translation().x() = 3.0;
    nan_pose.translation().y() = std::nan("");
    std::vector<Isometry3d> poses = particles;
    poses.insert(poses.end(), {behind, outside, nan_pose});
    const int id = gpu.addObject(*renderer);
    ASSERT_EQ(cpu.addObject(*renderer), id);
    for (Likelihood* l : std::initializer_list<Likelihood*>{&gpu, &cpu}) {
      l->setFrame(grey, roi);
      l->setRepresentative(id, representative, shading);
    }
    for (double coarseness : {0.0, 1.0, 0.0}) {
      std::vector<EdgeScore> on_gpu, on_cpu;
      gpu.setCoarseness(coarseness);
      cpu.setCoarseness(coarseness);
      gpu.evaluate(id, poses, on_gpu);
      cpu.evaluate(id, poses, on_cpu);
      ASSERT_EQ(on_gpu.size(), poses.size());
      double largest = 0;
      for (size_t i = 0; i < particles.size(); ++i) {
        ASSERT_GT(on_cpu[i].n, 200) << i;
        EXPECT_NEAR(on_gpu[i].n, on_cpu[i].n, 1e-4 * on_cpu[i].n + 0.01) << i;
        EXPECT_NEAR(on_gpu[i].m, on_cpu[i].m, 1e-4 * on_cpu[i].n) << i;
        largest = std::max<double>(largest, std::abs(on_gpu[i].m - on_cpu[i].m) / on_cpu[i].n);
      }
      std::printf("gl-samples vs cpu at coarseness %.0f: max |dm|/n = %.2e\n", coarseness, largest);
      for (size_t i = particles.size(); i < poses.size(); ++i) {
        EXPECT_EQ(on_gpu[i].n, 0) << i;
        EXPECT_EQ(on_gpu[i].m, 0) << i;
      }
    }
    // The frame's ROI, the view-corrected scores and the alignment are the CPU backend's.
    std::vector<EdgeScore> corrected_gpu, corrected_cpu;
    ASSERT_TRUE(gpu.evaluateViewCorrected(id, particles, corrected_gpu));
    ASSERT_TRUE(cpu.evaluateViewCorrected(id, particles, corrected_cpu));
    EXPECT_EQ(corrected_gpu[0].m, corrected_cpu[0].m);
    std::vector<EdgeScore> none;
    EXPECT_THROW(gpu.evaluate(7, particles, none), std::exception);
  }
}

TEST_F(LikelihoodTest, ViewCorrectedScoresMatchNearTheRepresentativeView) {
  // The surface tangents reproduce the representative view's orientations where that view is
  // (the codes agree, so do the scores), and differ only as a pose turns away from it.
  CpuLikelihood cpu(*camera, config.camera_edges, config.model_edges, 1 << 20);
  const int id = cpu.addObject(*renderer);
  cpu.setFrame(grey, roi);
  cpu.setRepresentative(id, representative, shading);
  std::vector<EdgeScore> plain, corrected;
  cpu.evaluate(id, {representative}, plain);
  ASSERT_TRUE(cpu.evaluateViewCorrected(id, {representative}, corrected));
  EXPECT_EQ(plain[0].n, corrected[0].n);
  EXPECT_NEAR(corrected[0].m, plain[0].m, 1e-3 * plain[0].m);
  cpu.evaluate(id, particles, plain);
  ASSERT_TRUE(cpu.evaluateViewCorrected(id, particles, corrected));
  double largest = 0;
  for (size_t i = 0; i < particles.size(); ++i) {
    EXPECT_EQ(plain[i].n, corrected[i].n) << i;  // the same samples, only their orientations
    largest = std::max(largest, std::abs(edgeConfidence(corrected[i], corrected[i].n) -
                                         edgeConfidence(plain[i], plain[i].n)));
  }
  std::printf("view-corrected vs plain within 3 deg: max |dc| = %.4f\n", largest);
  EXPECT_LT(largest, 0.03);
}

TEST_F(LikelihoodTest, GlViewCorrectedScoresAgreeWithCpu) {
  // The GL particle pass turns each texel's orientation by the screen-space derivatives of
  // the representative-view position, the CPU backend projects each sample's surface tangent:
  // two constructions of the same view-corrected score. They agree as closely as the plain
  // scores of the two backends do, and on poses turned 15 deg away from the representative
  // view, where the correction matters, both move the same way.
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges,
                             fullResolution());
  CpuLikelihood cpu(*camera, config.camera_edges, config.model_edges, 1 << 20);
  std::vector<Isometry3d> poses = particles;
  const Eigen::Vector3d centre = representative * mesh.boundingCenter().cast<double>();
  for (const Eigen::Vector3d axis : {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()})
    for (double sign : {-1.0, 1.0}) {
      Isometry3d turn = Isometry3d::Identity();
      turn.linear() = so3Exp(sign * 15 * M_PI / 180 * axis);
      turn.translation() = centre - turn.linear() * centre;
      poses.push_back(turn * representative);
    }
  std::vector<EdgeScore> gl_plain, gl_corrected, cpu_plain, cpu_corrected;
  for (Likelihood* l : std::initializer_list<Likelihood*>{&gl_likelihood, &cpu}) {
    const int id = l->addObject(*renderer);
    l->setFrame(grey, roi);
    l->setRepresentative(id, representative, shading);
    l->evaluate(id, poses, l == &cpu ? cpu_plain : gl_plain);
    ASSERT_TRUE(l->evaluateViewCorrected(id, poses, l == &cpu ? cpu_corrected : gl_corrected));
  }
  auto c = [](const EdgeScore& s) { return s.n > 0 ? s.m / s.n : 0.0; };
  double plain_difference = 0, corrected_difference = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    plain_difference = std::max(plain_difference, std::abs(c(gl_plain[i]) - c(cpu_plain[i])));
    corrected_difference =
        std::max(corrected_difference, std::abs(c(gl_corrected[i]) - c(cpu_corrected[i])));
  }
  std::printf("gl vs cpu m/n: plain max %.4f, view-corrected max %.4f\n", plain_difference,
              corrected_difference);
  EXPECT_LT(corrected_difference, plain_difference + 0.02);
  for (size_t i = particles.size(); i < poses.size(); ++i) {
    const double gl_gain = c(gl_corrected[i]) - c(gl_plain[i]);
    const double cpu_gain = c(cpu_corrected[i]) - c(cpu_plain[i]);
    std::printf("  turned pose %zu: view correction gl %+.4f cpu %+.4f\n", i, gl_gain, cpu_gain);
    EXPECT_NEAR(gl_gain, cpu_gain, 0.5 * std::abs(cpu_gain) + 0.01) << i;
  }
}

TEST_F(LikelihoodTest, ConfidenceIsHighestNearTruth) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges,
                             fullResolution());
  CpuLikelihood cpu(*camera, config.camera_edges, config.model_edges, 1 << 20);
  const auto reference = makeReference();
  const size_t best = closestToTruth();
  // Top 20% rather than 10%: the few particles within ~4 px of the truth (the camera edges'
  // spreading scale) have c within 0.01 of each other, so their order is not set by distance
  // (closest particle 2.2 px off: rank 5 of 40 with camera edges down to 0.03 grey/px, rank 6
  // at the default 0.015, where faint clutter edges join; spearman 0.93-0.96 either way).
  const int top = kParticles * 20 / 100;
  std::vector<double> closeness;
  for (const Isometry3d& p : particles)
    closeness.push_back(-cornerDistance(*camera, mesh, p, truth));
  for (Likelihood* l : std::initializer_list<Likelihood*>{&gl_likelihood, &cpu, reference.get()}) {
    const std::vector<double> c = confidences(run(*l, particles));
    const int rank = rankFromTop(c, best);
    std::printf("%s: particle closest to truth (%.2f px) has c = %.3f, rank %d of %d\n",
                l->name().c_str(), cornerDistance(*camera, mesh, particles[best], truth), c[best],
                rank, kParticles);
    EXPECT_LT(rank, top) << l->name();
    const double rho = spearman(c, closeness);
    std::printf("%s: spearman(c, closeness to truth) = %.3f\n", l->name().c_str(), rho);
    EXPECT_GT(rho, 0.8) << l->name();
  }
}

TEST(ComplexModelLikelihood, ThinnedGeometryEdgesStillPreferTheTruth) {
  // The 1536-face block scene at 0.45 m: its outline and creases are far longer than
  // max_model_edge_points pixels, so geometry edges are thinned (short edges kept at random with
  // a minimum of samples each). The likelihood must still peak at the truth: c falls with the
  // image displacement from it, and nothing within the spread scores much above the truth.
  auto context = gl::Context::create();
  gl::ScopedCurrent current(*context);
  const Camera camera(640, 480,
                      (Eigen::Matrix3d() << 600, 0, 320, 0, 600, 240, 0, 0, 1).finished());
  const Mesh scene =
      makeBlockScene(16, 0.16f, 5, synth::makeBoxTexture(Eigen::Vector3f(0.03f, 0.03f, 0.03f), 5));
  gl::MeshRenderer renderer(*context, scene);
  const Isometry3d truth = poseFrom({2.1, 0.3, 0.2}, {0.01, -0.01, 0.45});
  gl::ShadingOptions lit;
  lit.light_textured = true;
  const gl::RenderedView view = renderer.render(camera, truth, lit);
  cv::Mat frame(view.colour.size(), CV_8UC3, cv::Scalar::all(128));
  view.colour.copyTo(frame, view.depth > 0);
  const TrackerConfig defaults;
  CpuLikelihood cpu(camera, defaults.camera_edges, defaults.model_edges,
                    defaults.max_model_edge_points);
  const int id = cpu.addObject(renderer);
  cpu.setFrame(toGreyFloat(frame), cv::Rect(0, 0, 640, 480));
  const std::vector<double> cosine = faceCosines(scene, truth);
  gl::ShadingOptions shading;
  for (double c : cosine) shading.use_texture.push_back(c >= std::cos(70 * M_PI / 180));
  cpu.setRepresentative(id, truth, shading);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 1);
  std::vector<Isometry3d> poses{truth};
  for (int i = 0; i < 80; ++i) {
    const double scale = 0.25 + 1.75 * i / 80.0;  // 0.5 .. 3.5 mm, 0.25 .. 1.75 deg sigma
    Isometry3d p = truth;
    p.translation() += 0.002 * scale * Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    p.linear() = so3Exp(scale * M_PI / 180 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng))) *
                 p.linear();
    poses.push_back(p);
  }
  std::vector<EdgeScore> scores;
  cpu.evaluate(id, poses, scores);
  const std::vector<double> c = confidences(scores);
  std::vector<double> closeness;
  for (const Isometry3d& p : poses) closeness.push_back(-cornerDistance(camera, scene, p, truth));
  const int rank = rankFromTop(c, 0);
  const double rho = spearman(c, closeness);
  std::printf("block scene: truth c = %.3f, rank %d of %zu, spearman(c, closeness) = %.3f\n", c[0],
              rank, poses.size(), rho);
  EXPECT_LT(rank, 5);
  EXPECT_GT(rho, 0.7);
}

TEST_F(LikelihoodTest, CpuAlignmentConvergesToTheTruth) {
  const TrackerConfig defaults;  // sub-pixel edges, as the tracker runs
  CpuLikelihood cpu(*camera, defaults.camera_edges, defaults.model_edges,
                    defaults.max_model_edge_points);
  const int id = cpu.addObject(*renderer);
  cpu.setFrame(grey, roi);
  cpu.setRepresentative(id, representative, shading);
  const Eigen::Vector3d centre = mesh.boundingCenter().cast<double>();
  // From the truth (a fixed point), from the representative pose and from one several pixels
  // further off (translation and rotation), inside the first iteration's search reach. The
  // alignment gets image-plane position and rotation right but leaves depth (1-2 cm here, with
  // a coupled tilt) to the particle filter: along the outline, whose contrast to the background
  // is low in this frame, the nearest edge is often a texture line next to it.
  Isometry3d far_off = representative;
  far_off.translation() += Eigen::Vector3d(0.004, -0.003, 0.006);
  far_off.linear() = so3Exp(Eigen::Vector3d(0.02, -0.025, 0.015)) * far_off.linear();
  for (const Isometry3d& start : {truth, representative, far_off}) {
    Isometry3d aligned = start;
    const int matched = cpu.align(id, aligned, centre, defaults.alignment);
    const double before = cornerDistance(*camera, mesh, start, truth);
    const double after = cornerDistance(*camera, mesh, aligned, truth);
    const Eigen::Vector3d dt = 1000 * (aligned.translation() - truth.translation());
    std::printf(
        "align: %d samples matched, corner distance %.2f px -> %.2f px (t error %.2f %.2f %.2f mm, "
        "r %.2f deg)\n",
        matched, before, after, dt.x(), dt.y(), dt.z(),
        rotationDistance(aligned, truth) * 180 / M_PI);
    EXPECT_GT(matched, 100);
    // From the truth itself it moves by a third of a pixel at most (0.31 px with the default
    // camera-edge threshold, whose faint edges add a few wrong matches along the low-contrast
    // outline; 0.25 px at 0.03 grey/px); from further off it must close most of the gap.
    EXPECT_LT(after, std::max(0.35, 0.75 * before));
  }
}

TEST_F(LikelihoodTest, AlignmentWithoutCameraEdgesLeavesThePose) {
  const TrackerConfig defaults;
  CpuLikelihood cpu(*camera, defaults.camera_edges, defaults.model_edges,
                    defaults.max_model_edge_points);
  const int id = cpu.addObject(*renderer);
  cpu.setFrame(cv::Mat(grey.size(), CV_32F, cv::Scalar(0.5)), roi);  // a blank frame
  cpu.setRepresentative(id, representative, shading);
  Isometry3d pose = representative;
  EXPECT_EQ(cpu.align(id, pose, mesh.boundingCenter().cast<double>(), defaults.alignment), 0);
  EXPECT_TRUE(pose.isApprox(representative));
}

TEST_F(LikelihoodTest, SliverOfAnExtraFaceIsNotRewarded) {
  // An untextured box turned about the vertical axis until its +x side is just hidden (view
  // cosine -0.02): the truth. A pose turned on until that side shows as a sliver (cosine +0.05,
  // a few pixels wide) puts the side's far edge next to the outline; it must not score the
  // outline twice and beat the truth.
  const Mesh plain = makeBox(kExtents);
  gl::MeshRenderer plain_renderer(*context, plain);
  auto turned = [](double angle) { return poseFrom({0, angle, 0}, {0.0, 0.0, 0.45}); };
  auto side_cosine = [&](double angle) { return faceCosines(plain, turned(angle))[0]; };
  // Face 0 of makeBox is +x (checked: its normal is +x at identity rotation).
  ASSERT_GT(plain.triangleNormal(0).x(), 0.99f);
  double truth_angle = 0, sliver_angle = 0;
  for (double a = 0; a < 0.8; a += 0.0005) {
    if (truth_angle == 0 && side_cosine(a) > -0.02) truth_angle = a;
    if (sliver_angle == 0 && side_cosine(a) > 0.05) sliver_angle = a;
  }
  ASSERT_GT(sliver_angle, truth_angle);
  gl::ShadingOptions lit;
  lit.light_textured = true;
  const gl::RenderedView view = plain_renderer.render(*camera, turned(truth_angle), lit);
  cv::Mat frame(view.colour.size(), CV_8UC3, cv::Scalar::all(128));
  view.colour.copyTo(frame, view.depth > 0);
  const TrackerConfig defaults;
  CpuLikelihood cpu(*camera, defaults.camera_edges, defaults.model_edges,
                    defaults.max_model_edge_points);
  const int id = cpu.addObject(plain_renderer);
  cpu.setFrame(toGreyFloat(frame), cv::Rect(0, 0, 640, 480));
  gl::ShadingOptions geometry_only;
  geometry_only.use_texture.assign(plain.faceCount(), false);
  cpu.setRepresentative(id, turned(truth_angle), geometry_only);
  std::vector<EdgeScore> scores;
  cpu.evaluate(id, {turned(truth_angle), turned(sliver_angle)}, scores);
  const std::vector<double> c = confidences(scores);
  std::printf(
      "side cosine -0.02 (truth): c %.3f n %.0f; +0.05 (sliver, %.2f deg on): c %.3f n %.0f\n",
      c[0], scores[0].n, (sliver_angle - truth_angle) * 180 / M_PI, c[1], scores[1].n);
  EXPECT_GT(c[0], c[1]);
}

TEST_F(LikelihoodTest, ComputeAndReadbackReductionsAgree) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges,
                             fullResolution(AtlasReduction::Compute));
  ASSERT_EQ(gl_likelihood.reduction(), AtlasReduction::Compute);
  const std::vector<EdgeScore> compute = run(gl_likelihood, particles);
  gl_likelihood.setReduction(AtlasReduction::Readback);
  std::vector<EdgeScore> readback;
  gl_likelihood.evaluate(0, particles, readback);
  double m_difference = 0;
  for (size_t i = 0; i < particles.size(); ++i) {
    EXPECT_EQ(compute[i].n, readback[i].n) << i;
    // Each pixel's m is quantised to 1/255 in the 8-bit atlas: at most half a step per pixel.
    EXPECT_NEAR(compute[i].m, readback[i].m, compute[i].n * 0.5 / 255 + 1e-3) << i;
    m_difference =
        std::max<double>(m_difference, std::abs(compute[i].m - readback[i].m) / compute[i].n);
  }
  std::printf("compute vs readback: n equal, max |dm| / n = %.5f (half a step: %.5f)\n",
              m_difference, 0.5 / 255);
}

TEST_F(LikelihoodTest, BatchedAtlasMatchesOneDraw) {
  GlLikelihood one(*context, *camera, config.camera_edges, config.model_edges, fullResolution());
  GlLikelihoodOptions small = fullResolution();
  small.max_atlas_px = 512;  // 3x3 tiles of this box per draw: 40 particles take 5 batches
  GlLikelihood batched(*context, *camera, config.camera_edges, config.model_edges, small);
  const std::vector<EdgeScore> a = run(one, particles);
  run(batched, {});
  for (AtlasReduction reduction : {AtlasReduction::Readback, AtlasReduction::Compute}) {
    batched.setReduction(reduction);
    std::vector<EdgeScore> b;
    batched.evaluate(0, particles, b);
    // A different atlas layout moves the tiles, which changes float rounding of the vertex
    // positions: a pixel centre exactly on a triangle edge may flip, nothing more.
    for (size_t i = 0; i < particles.size(); ++i) {
      EXPECT_NEAR(a[i].n, b[i].n, 0.003 * a[i].n) << i;
      EXPECT_NEAR(a[i].m, b[i].m, 0.003 * a[i].m + a[i].n * 0.5 / 255) << i;
    }
  }
}

TEST_F(LikelihoodTest, ScaledTilesAgreeWithReferenceAtTheSameScale) {
  GlLikelihoodOptions options;
  options.max_tile_px = 72;  // forces a working scale around one half for this box
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges, options);
  const std::vector<EdgeScore> gl_scores = run(gl_likelihood, particles);
  const double scale = gl_likelihood.workingScale(0);
  ASSERT_LT(scale, 0.75);
  const auto reference = makeReference(scale);
  const std::vector<EdgeScore> ref_scores = run(*reference, particles);
  const std::vector<double> c_gl = confidences(gl_scores), c_ref = confidences(ref_scores);
  std::printf("scale %.4f: max |dc| = %.4f, spearman %.3f\n", scale, maxAbsDifference(c_gl, c_ref),
              spearman(c_gl, c_ref));
  EXPECT_LT(maxAbsDifference(c_gl, c_ref), 0.03);
  for (size_t i = 0; i < particles.size(); ++i)
    EXPECT_NEAR(gl_scores[i].n, ref_scores[i].n, 0.1 * ref_scores[i].n + 2) << i;
}

TEST_F(LikelihoodTest, DegeneratePosesScoreZero) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges);
  Isometry3d behind = representative, outside = representative, nan_pose = representative;
  behind.translation().z() = -0.5;
  outside.translation().x() = 3.0;
  nan_pose.translation().y() = std::nan("");
  const std::vector<Isometry3d> poses = {behind, outside, nan_pose, representative};
  const std::vector<EdgeScore> scores = run(gl_likelihood, poses);
  const std::vector<double> c = confidences(scores);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(scores[i].n, 0) << i;
    EXPECT_EQ(c[i], 0) << i;
  }
  EXPECT_GT(scores[3].n, 200);
  // A representative view out of sight leaves no edge texture: everything scores zero.
  gl_likelihood.setRepresentative(0, outside, shading);
  std::vector<EdgeScore> none;
  gl_likelihood.evaluate(0, particles, none);
  for (const EdgeScore& s : none) EXPECT_EQ(s.n, 0);
  EXPECT_THROW(gl_likelihood.setRepresentative(0, nan_pose, shading), Error);
  EXPECT_THROW(gl_likelihood.evaluate(7, particles, none), Error);
}

TEST_F(LikelihoodTest, RepeatedEvaluationIsDeterministic) {
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges);
  const std::vector<EdgeScore> first = run(gl_likelihood, particles);
  std::vector<EdgeScore> second;
  gl_likelihood.evaluate(0, particles, second);
  for (size_t i = 0; i < particles.size(); ++i) {
    EXPECT_EQ(first[i].m, second[i].m);
    EXPECT_EQ(first[i].n, second[i].n);
  }
}

TEST_F(LikelihoodTest, NewTextureIsPickedUp) {
  gl::MeshRenderer own(*context, mesh);
  GlLikelihood gl_likelihood(*context, *camera, config.camera_edges, config.model_edges,
                             fullResolution());
  const int id = gl_likelihood.addObject(own);
  gl_likelihood.setRepresentative(id, representative, shading);
  auto edge_count = [&] {
    std::vector<cv::Mat> channels;
    cv::split(gl_likelihood.modelEdgeTexture(id), channels);
    return cv::countNonZero(channels[0] >= 0);
  };
  const int textured = edge_count();
  own.setTexture(cv::Mat(mesh.texture.size(), CV_8UC3, cv::Scalar(90, 120, 150)));
  gl_likelihood.setRepresentative(id, representative, shading);
  const int plain = edge_count();
  EXPECT_LT(plain, textured / 2) << "texture edges should vanish with a uniform texture";
  EXPECT_GT(plain, 100) << "silhouette and crease edges remain";
}

/// Timing of evaluate() (printed; llvmpipe numbers depend on the machine).
TEST_F(LikelihoodTest, EvaluateTiming) {
  using Clock = std::chrono::steady_clock;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::vector<Isometry3d> many;
  for (int i = 0; i < 300; ++i) {
    Isometry3d p = representative;
    p.linear() = so3Exp(Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 0.05) * p.linear();
    p.translation() += 0.006 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
    many.push_back(p);
  }
  // Process CPU time (all threads, llvmpipe's included): the work done, which unlike wall
  // time hardly depends on what else runs on a shared machine.
  auto cpu_ms = [] {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return 1e3 * (usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
           1e-3 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  };
  struct Timing {
    double wall_ms, cpu_ms;
  };
  auto time_ms = [&](Likelihood& l, int count) {
    const std::vector<Isometry3d> poses(many.begin(), many.begin() + count);
    std::vector<EdgeScore> scores;
    l.evaluate(0, poses, scores);  // warm-up: buffers and atlas grow here
    // Minima over several runs: robust against other processes on a shared machine.
    Timing best{INFINITY, INFINITY};
    for (int r = 0; r < 9; ++r) {
      const double cpu_start = cpu_ms();
      const auto start = Clock::now();
      l.evaluate(0, poses, scores);
      best.wall_ms = std::min(
          best.wall_ms, std::chrono::duration<double, std::milli>(Clock::now() - start).count());
      best.cpu_ms = std::min(best.cpu_ms, cpu_ms() - cpu_start);
    }
    return best;
  };
  const cv::Rect bounds = gl::MeshRenderer::projectedBounds(mesh, *camera, representative, 0);
  std::printf("box ROI %dx%d at 0.5 m on %s\n", bounds.width, bounds.height,
              context->renderer().c_str());
  struct Setting {
    const char* label;
    AtlasReduction reduction;
    double scale;
  };
  for (const Setting& s : {Setting{"readback, full res", AtlasReduction::Readback, 1.0},
                           Setting{"compute,  full res", AtlasReduction::Compute, 1.0},
                           Setting{"readback, half res", AtlasReduction::Readback, 0.5},
                           Setting{"compute,  half res", AtlasReduction::Compute, 0.5},
                           Setting{"auto (default options)", AtlasReduction::Auto, 0.0}}) {
    GlLikelihoodOptions options;
    options.reduction = s.reduction;
    options.scale = s.scale;
    GlLikelihood l(*context, *camera, config.camera_edges, config.model_edges, options);
    run(l, {});
    const Timing t100 = time_ms(l, 100), t300 = time_ms(l, 300);
    std::printf(
        "gl %-24s scale %.3f: 100 particles %6.1f ms (cpu %6.1f), 300 particles %6.1f ms (cpu "
        "%6.1f)\n",
        s.label, l.workingScale(0), t100.wall_ms, t100.cpu_ms, t300.wall_ms, t300.cpu_ms);
    EXPECT_LT(t300.wall_ms, 2000);
  }
  {
    // Per-frame stages of the default configuration.
    GlLikelihood l(*context, *camera, config.camera_edges, config.model_edges);
    run(l, {});
    double frame_ms = INFINITY, representative_ms = INFINITY;
    std::vector<EdgeScore> scores;
    for (int r = 0; r < 9; ++r) {
      auto start = Clock::now();
      l.setFrame(grey, roi);
      l.evaluate(0, {representative}, scores);  // includes the coarseness pass, forces completion
      frame_ms = std::min(frame_ms,
                          std::chrono::duration<double, std::milli>(Clock::now() - start).count());
      start = Clock::now();
      l.setRepresentative(0, representative, shading);
      l.evaluate(0, {representative}, scores);
      representative_ms =
          std::min(representative_ms,
                   std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    }
    std::printf(
        "gl setFrame (ROI %dx%d) %.1f ms, setRepresentative %.1f ms (each + 1-particle evaluate)\n",
        roi.width, roi.height, frame_ms, representative_ms);
  }
  CpuLikelihood cpu(*camera, config.camera_edges, config.model_edges, config.max_model_edge_points);
  run(cpu, {});
  const Timing c100 = time_ms(cpu, 100), c300 = time_ms(cpu, 300);
  std::printf(
      "cpu backend: 100 particles %6.1f ms (cpu %6.1f), 300 particles %6.1f ms (cpu %6.1f)\n",
      c100.wall_ms, c100.cpu_ms, c300.wall_ms, c300.cpu_ms);
}

}  // namespace
}  // namespace blort
