// Learning and recognition (BLORT §V): mean-shift codebook on synthetic descriptor clusters,
// object-file round trip and corruption, learning a rendered textured box (from ground-truth
// poses and from a tracked turntable video) and recognising held-out views within 1 cm / 5 deg,
// and recovery of a lost track after a cut.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "blort/core/error.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/recognizer/codebook.h"
#include "blort/recognizer/features.h"
#include "blort/recognizer/learner.h"
#include "blort/recognizer/object_model.h"
#include "blort/recognizer/recognizer.h"
#include "blort/recognizer/recovering_tracker.h"
#include "blort/synth/sequence.h"
#include "support/test_util.h"

namespace fs = std::filesystem;
using namespace blort;

namespace {

constexpr double kDeg = M_PI / 180;
const Eigen::Vector3f kExtents(0.12f, 0.08f, 0.06f);

/// Unit-norm random descriptor-like vectors (non-negative, as SIFT).
cv::Mat randomCentres(int n, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  cv::Mat c(n, 128, CV_32F);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 128; ++j) c.at<float>(i, j) = u(rng) < 0.3f ? u(rng) : 0.f;
    c.row(i) /= cv::norm(c.row(i));
  }
  return c;
}

/// Samples around a centre with per-dimension Gaussian noise, renormalised.
cv::Mat noisy(const cv::Mat& centre, float sigma, std::mt19937& rng) {
  std::normal_distribution<float> g(0.f, sigma);
  cv::Mat x = centre.clone();
  for (int j = 0; j < 128; ++j) x.at<float>(0, j) = std::max(0.f, x.at<float>(0, j) + g(rng));
  return x / cv::norm(x);
}

/// Expects call() to throw blort::Error whose message contains every one of words.
template <typename Call>
void expectErrorMentions(Call call, const std::vector<std::string>& words) {
  try {
    call();
    ADD_FAILURE() << "no error thrown";
  } catch (const Error& e) {
    for (const std::string& w : words)
      EXPECT_NE(std::string(e.what()).find(w), std::string::npos)
          << "'" << e.what() << "' does not mention '" << w << "'";
  }
}

double translationError(const Isometry3d& a, const Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

synth::SequenceSpec renderSpec(unsigned seed) {
  synth::SequenceSpec spec;
  spec.seed = seed;
  spec.frames = 200;
  spec.background_pan_px_per_frame = 0;
  return spec;
}

/// The textured box learned from ground-truth turntable views (8 around at +-25 deg elevation
/// plus top and bottom) rendered over clutter: shared by the recognition tests.
class LearnedBox : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    context_ = gl::Context::create();
    mesh_ = makeBox(kExtents, synth::makeBoxTexture(kExtents, 11));
    const synth::SequenceSpec spec = renderSpec(5);
    renderer_ = std::make_unique<synth::SequenceRenderer>(*context_, mesh_, spec);
    ObjectLearner learner(spec.camera(), mesh_);
    int index = 0;
    for (const Isometry3d& pose : turntablePoses(mesh_, 0.45, 8, {25.0, -25.0}, true))
      learner.addView(renderer_->renderFrame(index, pose), pose, index), ++index;
    object_ = std::make_unique<ObjectModel>(learner.finish("box", mesh_, "turntable"));
  }
  static void TearDownTestSuite() {
    renderer_.reset();
    object_.reset();
    context_.reset();
  }
  static std::unique_ptr<gl::Context> context_;
  static Mesh mesh_;
  static std::unique_ptr<synth::SequenceRenderer> renderer_;
  static std::unique_ptr<ObjectModel> object_;
};
std::unique_ptr<gl::Context> LearnedBox::context_;
Mesh LearnedBox::mesh_;
std::unique_ptr<synth::SequenceRenderer> LearnedBox::renderer_;
std::unique_ptr<ObjectModel> LearnedBox::object_;

}  // namespace

TEST(Codebook, MeanShiftRecoversSyntheticClusters) {
  std::mt19937 rng(3);
  const int clusters = 25, per_cluster = 12;
  const cv::Mat centres = randomCentres(clusters, rng);
  CodebookConfig config;
  config.bandwidth = 0.25;
  Codebook book(config);
  // Four batches ("keyframes"), each with 3 samples of every cluster; the first sample of a
  // cluster is deliberately the worst one, so a greedy first-match codebook would keep it.
  std::vector<std::vector<int>> truth_of_sample;
  std::vector<int> truth;
  for (int batch = 0; batch < 4; ++batch) {
    cv::Mat d(0, 128, CV_32F);
    std::vector<CodebookSample> samples;
    for (int c = 0; c < clusters; ++c)
      for (int k = 0; k < per_cluster / 4; ++k) {
        const float sigma = batch == 0 && k == 0 ? 0.012f : 0.006f;
        d.push_back(noisy(centres.row(c), sigma, rng));
        samples.push_back(CodebookSample{Eigen::Vector3f(0.01f * c, 0, 0), batch});
        truth.push_back(c);
      }
    book.add(d, samples);
  }
  ASSERT_EQ(book.sampleCount(), static_cast<size_t>(clusters * per_cluster));
  EXPECT_EQ(book.entryCount(), static_cast<size_t>(clusters));
  EXPECT_NEAR(book.compression(), per_cluster, 1e-9);
  // Every cluster's samples share one entry, no entry mixes clusters.
  std::vector<int> entry_of_cluster(clusters, -1);
  for (size_t s = 0; s < book.sampleCount(); ++s) {
    const int e = book.assignment()[s];
    if (entry_of_cluster[truth[s]] < 0) entry_of_cluster[truth[s]] = e;
    EXPECT_EQ(entry_of_cluster[truth[s]], e) << "sample " << s;
  }
  // Means converged to the cluster means (closer than any single sample's noise) and each entry
  // keeps the cluster's one 3D location.
  for (int c = 0; c < clusters; ++c) {
    const int e = entry_of_cluster[c];
    ASSERT_GE(e, 0);
    cv::Mat mean = cv::Mat::zeros(1, 128, CV_32F);
    int n = 0;
    for (size_t s = 0; s < book.sampleCount(); ++s)
      if (truth[s] == c) mean += book.sampleDescriptors().row(static_cast<int>(s)), ++n;
    mean /= n;
    EXPECT_LT(cv::norm(book.means().row(e) - mean), 1e-4) << "cluster " << c;
    ASSERT_EQ(book.locations(e).size(), 1u);
    EXPECT_NEAR(book.locations(e)[0].x(), 0.01f * c, 1e-6);
  }
}

TEST(Codebook, SeparatesClustersCloserThanTheWindowOnlyWhenModesDiffer) {
  // Two clusters 0.6 bandwidths apart at their centres are two modes; samples straddling them
  // must not chain them into one entry (greedy leader clustering chains them).
  std::mt19937 rng(5);
  const cv::Mat a = randomCentres(1, rng);
  cv::Mat b = randomCentres(1, rng);
  // Move b towards a until |a - b| = 0.3 (> merge distance 0.125, ~1.2 h).
  cv::Mat dir = b - a;
  dir /= cv::norm(dir);
  b = a + 0.3 * dir;
  Codebook book;
  cv::Mat d(0, 128, CV_32F);
  std::vector<CodebookSample> samples;
  std::vector<int> truth;
  for (int k = 0; k < 20; ++k) {
    std::normal_distribution<float> g(0.f, 0.004f);
    for (int which = 0; which < 2; ++which) {
      cv::Mat x = (which ? b : a).clone();
      for (int j = 0; j < 128; ++j) x.at<float>(0, j) += g(rng);
      d.push_back(x);
      samples.push_back(CodebookSample{Eigen::Vector3f::Zero(), 0});
      truth.push_back(which);
    }
  }
  book.add(d, samples);
  EXPECT_EQ(book.entryCount(), 2u);
  for (size_t s = 2; s < truth.size(); ++s)
    EXPECT_EQ(book.assignment()[s] == book.assignment()[truth[s]], true);
}

TEST(Codebook, RejectsBadInput) {
  Codebook book;
  EXPECT_THROW(book.add(cv::Mat::zeros(3, 64, CV_32F), std::vector<CodebookSample>(3)), Error);
  EXPECT_THROW(book.add(cv::Mat::zeros(3, 128, CV_32F), std::vector<CodebookSample>(2)), Error);
  cv::Mat nan = cv::Mat::zeros(1, 128, CV_32F);
  nan.at<float>(0, 5) = std::nanf("");
  EXPECT_THROW(book.add(nan, std::vector<CodebookSample>(1)), Error);
  CodebookConfig bad;
  bad.bandwidth = 0;
  EXPECT_THROW(Codebook{bad}, Error);
}

TEST(RecognitionConfigs, RoundTripThroughYamlAndNameTheFileAndKeyOfBadValues) {
  const fs::path dir = test::freshTempDir("recognition_configs");
  RecognizerConfig recognizer;
  recognizer.ratio = 0.75;
  recognizer.matcher = "brute";
  recognizer.root_sift = false;
  recognizer.features.contrast_threshold = 0.021;
  recognizer.ransac.eta0 = 0.005;
  recognizer.seed = 9;
  recognizer.save((dir / "recognizer.yaml").string());
  const RecognizerConfig r = RecognizerConfig::load((dir / "recognizer.yaml").string());
  EXPECT_DOUBLE_EQ(r.ratio, 0.75);
  EXPECT_EQ(r.matcher, "brute");
  EXPECT_FALSE(r.root_sift);
  EXPECT_DOUBLE_EQ(r.features.contrast_threshold, 0.021);
  EXPECT_DOUBLE_EQ(r.ransac.eta0, 0.005);
  EXPECT_EQ(r.seed, 9u);
  EXPECT_DOUBLE_EQ(r.min_confidence, RecognizerConfig{}.min_confidence);

  LearnConfig learn;
  learn.codebook.bandwidth = 0.3;
  learn.keyframe_min_angle_deg = 30;
  learn.refine_keyframe_pose = false;
  learn.save((dir / "learn.yaml").string());
  const LearnConfig l = LearnConfig::load((dir / "learn.yaml").string());
  EXPECT_DOUBLE_EQ(l.codebook.bandwidth, 0.3);
  EXPECT_DOUBLE_EQ(l.keyframe_min_angle_deg, 30);
  EXPECT_FALSE(l.refine_keyframe_pose);

  // A subset of keys keeps the other defaults; bad values name the file and the key.
  auto write = [&](const std::string& name, const std::string& body) {
    std::ofstream((dir / name).string()) << "%YAML:1.0\n---\n" << body;
    return (dir / name).string();
  };
  EXPECT_DOUBLE_EQ(RecognizerConfig::load(write("subset.yaml", "ratio: 0.7\n")).ratio, 0.7);
  // Plain YAML as people write it by hand, without OpenCV's "%YAML:1.0" line, reads the same.
  std::ofstream((dir / "plain.yaml").string()) << "# hand-written\nratio: 0.65\nseed: 3\n";
  const RecognizerConfig plain = RecognizerConfig::load((dir / "plain.yaml").string());
  EXPECT_DOUBLE_EQ(plain.ratio, 0.65);
  EXPECT_EQ(plain.seed, 3u);
  expectErrorMentions([&] { RecognizerConfig::load(write("type.yaml", "ratio: high\n")); },
                      {"type.yaml", "ratio"});
  expectErrorMentions([&] { RecognizerConfig::load(write("range.yaml", "ratio: 1.5\n")); },
                      {"range.yaml", "ratio"});
  expectErrorMentions([&] { RecognizerConfig::load(write("matcher.yaml", "matcher: lsh\n")); },
                      {"matcher.yaml", "matcher"});
  expectErrorMentions([&] { LearnConfig::load(write("bw.yaml", "codebook_bandwidth: -1\n")); },
                      {"bw.yaml", "invalid learn config: codebook_bandwidth must be in (0, 2)"});
  // Range errors name the key as the file spells it, also for the nested groups' keys.
  expectErrorMentions(
      [&] { RecognizerConfig::load(write("inlier.yaml", "ransac_inlier_px: -1\n")); },
      {"inlier.yaml", "invalid recognizer config: ransac_inlier_px must be > 0"});
  expectErrorMentions(
      [&] { RecognizerConfig::load(write("spacing.yaml", "outline_sample_spacing_px: 0.1\n")); },
      {"spacing.yaml", "outline_sample_spacing_px must be >= 0.5"});
  expectErrorMentions(
      [&] { RecognizerConfig::load(write("layers.yaml", "features_octave_layers: 20\n")); },
      {"layers.yaml", "features_octave_layers must be in 1..8"});
  expectErrorMentions([&] { LearnConfig::load(write("zoom.yaml", "zoom_out_views: 9\n")); },
                      {"zoom.yaml", "zoom_out_views must be in 0..4"});
  expectErrorMentions([&] { RecognizerConfig::load((dir / "missing.yaml").string()); },
                      {"missing.yaml", "cannot open"});
  expectErrorMentions([&] { RecognizerConfig::load(dir.string()); }, {"cannot open"});
  expectErrorMentions([&] { LearnConfig::load(write("garbage.yaml", "{{{ not yaml")); },
                      {"garbage.yaml"});
}

TEST_F(LearnedBox, LearnsEveryViewAndCompressesTheCodebook) {
  EXPECT_EQ(object_->info.keyframes.size(), 18u);
  for (const Keyframe& k : object_->info.keyframes)
    EXPECT_GT(k.features, 30) << "frame " << k.frame;
  const Codebook& book = object_->codebook;
  EXPECT_GT(book.sampleCount(), 2000u);
  EXPECT_GT(book.compression(), 1.1);
  std::printf("box: %zu views, %zu features -> %zu codebook entries (%.2fx)\n",
              object_->info.keyframes.size(), book.sampleCount(), book.entryCount(),
              book.compression());
  // Every learned 3D point lies on the box surface.
  for (const auto& s : book.samples()) {
    const Eigen::Vector3f q = s.location.cwiseAbs() - 0.5f * kExtents;
    EXPECT_LT(q.maxCoeff(), 1e-4);
    EXPECT_GT(q.maxCoeff(), -1e-4);  // on a face: one coordinate at the half extent
  }
}

TEST_F(LearnedBox, RecognisesHeldOutViewsWithinOneCentimetreFiveDegrees) {
  RecognizerConfig config;
  Recognizer recognizer(renderSpec(5).camera(), config);
  recognizer.addObject(*object_);
  // Held-out views: azimuths between the learned ones, other elevations, rolls, distances,
  // image positions and backgrounds.
  const synth::SequenceSpec spec = renderSpec(77);
  synth::SequenceRenderer other(*context_, mesh_, spec);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> az(0, 360), el(-50, 50), roll(-180, 180), dist(0.4, 0.6),
      off(-0.06, 0.06);
  int good = 0;
  const int trials = 20;
  for (int i = 0; i < trials; ++i) {
    const Isometry3d truth = viewPose(mesh_, az(rng), el(rng), roll(rng), dist(rng),
                                      Eigen::Vector2d(off(rng), 0.7 * off(rng)));
    const std::vector<Detection> found = recognizer.recognize(other.renderFrame(20 * i, truth));
    if (found.empty()) continue;
    const Detection& d = found.front();
    const double te = translationError(d.camera_T_object, truth);
    const double re = rotationDistance(d.camera_T_object, truth) / kDeg;
    std::printf(
        "  view %d: %d inliers / %d detected (c=%.2f), %d iterations, err %.1f mm %.2f deg\n", i,
        d.inliers, d.detected, d.confidence, d.iterations, te * 1e3, re);
    EXPECT_GT(d.confidence, 0.1);
    good += te < 0.01 && re < 5.0;
  }
  // 18/20 measured before keyframe corrections needed a clear gain (LearnConfig::
  // verify_min_gain), 17/20 after (the misses: one face seen almost alone, its planar twin); the
  // Table I benchmark moved by one image of 320 with it.
  EXPECT_GE(good, 17);
}

// Keyframes learned zoomed out as well (LearnConfig::zoom_out_views) are what finds the box
// twice as far away as it was shown: its fine print is then below SIFT's finest scale, and
// the features seen at 0.95 m are not those a 0.45 m view gave.
TEST_F(LearnedBox, ZoomedOutKeyframesRecogniseTheBoxTwiceAsFarAway) {
  LearnConfig plain_config;
  plain_config.zoom_out_views = 0;
  ObjectLearner plain_learner(renderSpec(5).camera(), mesh_, plain_config);
  int index = 0;
  for (const Isometry3d& pose : turntablePoses(mesh_, 0.45, 8, {25.0, -25.0}, true))
    plain_learner.addView(renderer_->renderFrame(index, pose), pose, index), ++index;
  const ObjectModel plain = plain_learner.finish("box", mesh_, "turntable");
  EXPECT_GT(object_->codebook.sampleCount(), plain.codebook.sampleCount());

  Recognizer zoomed_recognizer(renderSpec(5).camera(), RecognizerConfig{});
  zoomed_recognizer.addObject(*object_);
  Recognizer plain_recognizer(renderSpec(5).camera(), RecognizerConfig{});
  plain_recognizer.addObject(plain);
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(91));
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> az(0, 360), el(-40, 40), roll(-180, 180), dist(0.9, 1.0),
      off(-0.1, 0.1);
  auto correct = [&](Recognizer& recognizer, const cv::Mat& frame, const Isometry3d& truth) {
    const std::vector<Detection> found = recognizer.recognize(frame);
    // At 1 m a centimetre is 1% of the depth, the few features' noise: 2 cm / 5 deg.
    return !found.empty() && translationError(found.front().camera_T_object, truth) < 0.02 &&
           rotationDistance(found.front().camera_T_object, truth) / kDeg < 5.0;
  };
  int zoomed_good = 0, plain_good = 0;
  const int trials = 30;
  for (int i = 0; i < trials; ++i) {
    const Isometry3d truth = viewPose(mesh_, az(rng), el(rng), roll(rng), dist(rng),
                                      Eigen::Vector2d(off(rng), 0.7 * off(rng)));
    const cv::Mat frame = other.renderFrame(10 * i, truth);
    zoomed_good += correct(zoomed_recognizer, frame, truth);
    plain_good += correct(plain_recognizer, frame, truth);
  }
  std::printf("box at 0.9-1.0 m: %d / %d recognised with zoomed-out keyframes, %d without\n",
              zoomed_good, trials, plain_good);
  // Measured 14 / 30 against 9 / 30 (at 0.5 m the same box is found in 17-18 of 20 views).
  EXPECT_GE(zoomed_good, 12);
  EXPECT_GE(zoomed_good, plain_good + 3);
}

// Two database objects explaining the same image region: only the stronger detection stays
// (here two copies of the box, so the tie keeps the first); with max_overlap = 1 both remain.
TEST_F(LearnedBox, OverlappingDetectionsOfDifferentObjectsKeepTheStronger) {
  ObjectModel twin = *object_;
  twin.name = "box-twin";
  const Isometry3d truth = viewPose(mesh_, 30, 20, 10, 0.5, Eigen::Vector2d(0.01, 0.0));
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(41));
  const cv::Mat frame = other.renderFrame(3, truth);
  for (double max_overlap : {0.5, 1.0}) {
    RecognizerConfig config;
    config.max_overlap = max_overlap;
    config.max_instances = 1;
    Recognizer recognizer(renderSpec(5).camera(), config);
    recognizer.addObject(*object_);
    recognizer.addObject(twin);
    const std::vector<Detection> found = recognizer.recognize(frame);
    ASSERT_FALSE(found.empty());
    for (const Detection& d : found) {
      EXPECT_LT(translationError(d.camera_T_object, truth), 0.01) << d.name;
      EXPECT_LT(rotationDistance(d.camera_T_object, truth) / kDeg, 5.0) << d.name;
    }
    EXPECT_EQ(found.size(), max_overlap < 1 ? 1u : 2u) << "max_overlap " << max_overlap;
  }
}

// The ratio test against another surface point keeps features whose second-nearest entry is
// the same point learned from another keyframe, so it passes more matches.
TEST_F(LearnedBox, RatioToAnotherPointPassesMoreMatches) {
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(53));
  int plain_matches = 0, point_matches = 0;
  for (int i = 0; i < 3; ++i) {
    const Isometry3d truth = viewPose(mesh_, 20 + 110 * i, 15 - 10 * i, 30 * i, 0.5);
    const cv::Mat frame = other.renderFrame(5 * i, truth);
    for (bool to_other_point : {false, true}) {
      RecognizerConfig config;
      config.ratio_to_other_point = to_other_point;
      Recognizer recognizer(renderSpec(5).camera(), config);
      recognizer.addObject(*object_);
      const std::vector<Detection> found = recognizer.recognize(frame);
      ASSERT_FALSE(found.empty()) << "view " << i << (to_other_point ? " (other point)" : "");
      // Not garbage (the 1 cm / 5 deg rate is what the Table I bench measures).
      EXPECT_LT(translationError(found.front().camera_T_object, truth), 0.02) << i;
      EXPECT_LT(rotationDistance(found.front().camera_T_object, truth) / kDeg, 5.0) << i;
      (to_other_point ? point_matches : plain_matches) += found.front().matches;
    }
  }
  std::printf("matches over 3 views: plain ratio test %d, to another point %d\n", plain_matches,
              point_matches);
  EXPECT_GT(point_matches, plain_matches * 1.05);
}

TEST_F(LearnedBox, RootSiftMatchingFindsMoreInliers) {
  // The Hellinger comparison (RootSIFT) separates correct from wrong nearest entries better, so
  // more matches pass the ratio test that are consistent with the true pose.
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(57));
  int plain_inliers = 0, root_inliers = 0;
  for (int i = 0; i < 4; ++i) {
    const Isometry3d truth = viewPose(mesh_, 60 + 85 * i, 20 - 12 * i, 25 * i, 0.5);
    const cv::Mat frame = other.renderFrame(3 * i, truth);
    for (bool root : {false, true}) {
      RecognizerConfig config;
      config.root_sift = root;
      config.rematch_ratio = 0;  // inliers among the ratio-test matches, where RootSIFT acts
      Recognizer recognizer(renderSpec(5).camera(), config);
      recognizer.addObject(*object_);
      const std::vector<Detection> found = recognizer.recognize(frame);
      ASSERT_FALSE(found.empty()) << "view " << i << (root ? " (RootSIFT)" : "");
      EXPECT_LT(translationError(found.front().camera_T_object, truth), 0.02) << i;
      (root ? root_inliers : plain_inliers) += found.front().inliers;
    }
  }
  std::printf("inliers over 4 views: SIFT %d, RootSIFT %d\n", plain_inliers, root_inliers);
  EXPECT_GT(root_inliers, plain_inliers);
}

/// A darker room: gain 0.35 and sensor noise of 3 grey levels (as blort_recognition_bench).
cv::Mat dimmed(const cv::Mat& frame, unsigned seed) {
  cv::Mat out, noise(frame.size(), CV_32FC3);
  frame.convertTo(out, CV_32FC3, 0.35);
  cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0, 3);
  out += noise;
  out.convertTo(out, CV_8UC3);
  return out;
}

TEST_F(LearnedBox, PoseGuidedRematchingRecoversTheMatchesDimViewsLoseToTheRatioTest) {
  // In a dim, noisy view most correct matches fail the ratio test; matched again at the RANSAC
  // pose (nearest entries whose candidates project onto the feature) they come back, so the
  // pose is chosen and the confidence measured on several times more inliers.
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(61));
  int inliers[2] = {0, 0}, good[2] = {0, 0};
  for (int i = 0; i < 5; ++i) {
    const Isometry3d truth = viewPose(mesh_, 35 + 70 * i, 30 - 15 * i, 40 * i, 0.5);
    const cv::Mat frame = dimmed(other.renderFrame(4 * i, truth), 1 + i);
    for (int rematch : {0, 1}) {
      RecognizerConfig config;
      config.rematch_ratio = rematch ? 0.7 : 0.0;
      config.min_confidence = 0.1;  // the ratio-test inliers alone are a smaller share
      config.matcher = "brute";     // exact neighbours: the comparison does not hinge on FLANN
      Recognizer recognizer(renderSpec(5).camera(), config);
      recognizer.addObject(*object_);
      const std::vector<Detection> found = recognizer.recognize(frame);
      if (found.empty()) continue;
      const Detection& d = found.front();
      std::printf("  view %d rematch %d: %d inliers / %d detected, err %.1f mm %.2f deg\n", i,
                  rematch, d.inliers, d.detected, translationError(d.camera_T_object, truth) * 1e3,
                  rotationDistance(d.camera_T_object, truth) / kDeg);
      inliers[rematch] += d.inliers;
      good[rematch] += translationError(d.camera_T_object, truth) < 0.01 &&
                       rotationDistance(d.camera_T_object, truth) < 5 * kDeg;
    }
  }
  std::printf("dim views: inliers %d -> %d, within 1 cm / 5 deg %d -> %d of 5\n", inliers[0],
              inliers[1], good[0], good[1]);
  EXPECT_GT(inliers[1], 1.3 * inliers[0]);
  EXPECT_GE(good[1], good[0]);
  EXPECT_GE(good[1], 4);
}

TEST_F(LearnedBox, ResultsDoNotDependOnWhatRanBefore) {
  // cv::flann builds its kd-trees from cv::theRNG(); the recogniser seeds it for the build, so
  // a recogniser built after other code consumed random numbers gives the same answer, and
  // the caller's generator continues where it was.
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(67));
  const cv::Mat frame = other.renderFrame(2, viewPose(mesh_, 75, 20, 35, 0.5));
  std::vector<Detection> runs[2];
  for (int run = 0; run < 2; ++run) {
    for (int k = 0; k < 100 + 777 * run; ++k) (void)cv::theRNG().next(), (void)std::rand();
    cv::RNG expected = cv::theRNG();
    Recognizer recognizer(renderSpec(5).camera());
    recognizer.addObject(*object_);
    EXPECT_EQ(cv::theRNG().next(), expected.next());
    runs[run] = recognizer.recognize(frame);
  }
  ASSERT_FALSE(runs[0].empty());
  ASSERT_EQ(runs[0].size(), runs[1].size());
  for (size_t i = 0; i < runs[0].size(); ++i) {
    EXPECT_EQ(runs[0][i].inliers, runs[1][i].inliers);
    EXPECT_EQ(runs[0][i].matches, runs[1][i].matches);
    EXPECT_TRUE(runs[0][i].camera_T_object.isApprox(runs[1][i].camera_T_object, 1e-12));
  }
}

TEST_F(LearnedBox, FindsNothingInAnEmptyScene) {
  Recognizer recognizer(renderSpec(5).camera());
  recognizer.addObject(*object_);
  synth::SequenceRenderer other(*context_, mesh_, renderSpec(31));
  // The box far outside the view: only clutter is visible.
  Isometry3d away = Isometry3d::Identity();
  away.translation() = Eigen::Vector3d(50, 0, 1);
  for (int i = 0; i < 3; ++i)
    EXPECT_TRUE(recognizer.recognize(other.renderFrame(40 * i, away)).empty());
}

TEST_F(LearnedBox, ObjectFileRoundTripsAndRejectsCorruption) {
  const fs::path dir = test::freshTempDir("recognizer_object") / "box.blort";
  saveObjectModel(*object_, dir.string());
  const ObjectModel loaded = loadObjectModel(dir.string());
  EXPECT_EQ(loaded.name, "box");
  EXPECT_EQ(loaded.mesh.vertices.size(), object_->mesh.vertices.size());
  EXPECT_EQ(loaded.codebook.entryCount(), object_->codebook.entryCount());
  EXPECT_EQ(loaded.codebook.sampleCount(), object_->codebook.sampleCount());
  EXPECT_EQ(cv::norm(loaded.codebook.means() - object_->codebook.means()), 0.0);
  EXPECT_EQ(loaded.codebook.assignment(), object_->codebook.assignment());
  ASSERT_EQ(loaded.info.keyframes.size(), object_->info.keyframes.size());
  EXPECT_LT(translationError(loaded.info.keyframes[3].camera_T_object,
                             object_->info.keyframes[3].camera_T_object),
            1e-9);
  EXPECT_FALSE(loaded.mesh.texture.empty());

  auto expectRejected = [&](const fs::path& path, const std::string& words) {
    try {
      loadObjectModel(path.string());
      ADD_FAILURE() << "accepted " << path;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  expectRejected(dir.parent_path() / "missing.blort", "not found");
  // Flip one byte in the middle of the codebook.
  const fs::path corrupt = dir.parent_path() / "corrupt.blort";
  fs::copy(dir, corrupt, fs::copy_options::recursive);
  {
    std::fstream f(corrupt / "codebook.bin", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(corrupt / "codebook.bin") / 2));
    f.put('\x5a');
  }
  expectRejected(corrupt, "checksum");
  // Truncated codebook.
  const fs::path truncated = dir.parent_path() / "truncated.blort";
  fs::copy(dir, truncated, fs::copy_options::recursive);
  fs::resize_file(truncated / "codebook.bin", 100);
  expectRejected(truncated, "codebook");
  // Future version.
  const fs::path future = dir.parent_path() / "future.blort";
  fs::copy(dir, future, fs::copy_options::recursive);
  {
    std::ifstream in(future / "object.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    text.replace(text.find("version: 1"), 10, "version: 7");
    std::ofstream(future / "object.yaml") << text;
  }
  expectRejected(future, "version 7");
  // A codebook of another object (mismatched sizes).
  const fs::path mismatched = dir.parent_path() / "mismatched.blort";
  fs::copy(dir, mismatched, fs::copy_options::recursive);
  const Mesh other = makeCylinder(0.03f, 0.1f, 16);
  saveMeshObj(other, (mismatched / "mesh.obj").string());
  expectRejected(mismatched, "does not match");
}

TEST_F(LearnedBox, RejectsBadFrames) {
  Recognizer recognizer(renderSpec(5).camera());
  recognizer.addObject(*object_);
  EXPECT_THROW(recognizer.recognize(cv::Mat()), Error);
  EXPECT_THROW(recognizer.recognize(cv::Mat::zeros(100, 100, CV_8UC3)), Error);
  ObjectLearner learner(renderSpec(5).camera(), mesh_);
  Isometry3d nan = Isometry3d::Identity();
  nan.translation().x() = std::nan("");
  EXPECT_THROW(learner.addView(cv::Mat::zeros(480, 640, CV_8UC3), nan, 0), Error);
  EXPECT_THROW(learner.addView(cv::Mat(), Isometry3d::Identity(), 0), Error);
  RecognizerConfig bad;
  bad.ransac.eta0 = 0;
  EXPECT_THROW(Recognizer(renderSpec(5).camera(), bad), Error);
}

namespace {

/// Held-out views (azimuth, elevation, roll, distance, image offset all random) rendered over
/// another background; returns how many the recogniser got within 1 cm / 5 deg.
int recogniseHeldOut(gl::Context& context, const Mesh& mesh, const ObjectModel& object, int trials,
                     unsigned seed, double max_translation_m, double min_elevation_deg = -50,
                     double max_elevation_deg = 50) {
  Recognizer recognizer(renderSpec(5).camera());
  recognizer.addObject(object);
  synth::SequenceRenderer other(context, mesh, renderSpec(seed));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> az(0, 360), el(min_elevation_deg, max_elevation_deg),
      roll(-180, 180), dist(0.4, 0.6), off(-0.06, 0.06);
  int good = 0;
  for (int i = 0; i < trials; ++i) {
    const Isometry3d truth = viewPose(mesh, az(rng), el(rng), roll(rng), dist(rng),
                                      Eigen::Vector2d(off(rng), 0.7 * off(rng)));
    const std::vector<Detection> found = recognizer.recognize(other.renderFrame(20 * i, truth));
    if (found.empty()) continue;
    const double te = translationError(found.front().camera_T_object, truth);
    const double re = rotationDistance(found.front().camera_T_object, truth) / kDeg;
    std::printf("  held-out view %d: c=%.2f err %.1f mm %.2f deg\n", i, found.front().confidence,
                te * 1e3, re);
    good += te < max_translation_m && re < 5.0;
  }
  return good;
}

}  // namespace

TEST_F(LearnedBox, LearnsFromATrackedTurntableVideoWithAutoKeyframes) {
  // The box turns once around its vertical axis (4 deg/frame, seen from 20 deg above), then
  // tilts up to show its top and back (elevation 20 + 65 sin, at most 5.1 deg/frame); the
  // tracker follows it from the first pose and keyframes are chosen automatically.
  std::vector<Isometry3d> truth;
  for (int k = 0; k < 90; ++k) truth.push_back(viewPose(mesh_, 4.0 * k, 20, 0, 0.45));
  for (int k = 1; k <= 40; ++k)
    truth.push_back(viewPose(mesh_, 0, 20 + 65 * std::sin(M_PI * k / 40), 0, 0.45));
  const synth::SequenceSpec spec = renderSpec(21);
  synth::SequenceRenderer video(*context_, mesh_, spec);
  const TrackerConfig tracker_config;
  const LearnConfig learn_config;
  VideoLearner learner(spec.camera(), mesh_, truth.front(), tracker_config, learn_config);
  double worst_t = 0, worst_r = 0;
  std::vector<int> keyframes;
  for (size_t i = 0; i < truth.size(); ++i) {
    const LearnFrameStatus s = learner.process(video.renderFrame(static_cast<int>(i), truth[i]));
    worst_t = std::max(worst_t, translationError(s.estimate.camera_T_object, truth[i]));
    worst_r = std::max(worst_r, rotationDistance(s.estimate.camera_T_object, truth[i]) / kDeg);
    if (s.keyframe) keyframes.push_back(s.frame);
  }
  std::printf("tracked learning video: worst error %.1f mm %.1f deg; keyframes:", worst_t * 1e3,
              worst_r);
  for (int k : keyframes) std::printf(" %d", k);
  const ObjectModel object = learner.finish("box-video", "rendered turntable");
  std::printf("\n  %zu features -> %zu entries\n", object.codebook.sampleCount(),
              object.codebook.entryCount());
  for (const Keyframe& k : object.info.keyframes)
    std::printf("  keyframe %d: %d features, learned pose err %.1f mm %.2f deg\n", k.frame,
                k.features, translationError(k.camera_T_object, truth[k.frame]) * 1e3,
                rotationDistance(k.camera_T_object, truth[k.frame]) / kDeg);
  // 360 deg around in >25 deg steps plus the top: at least 10 views. The 25 deg rule holds for
  // the tracked poses at selection; the stored keyframe poses are corrected afterwards, each by
  // up to the tracker's error (worst 5.7 deg here), so two may end up closer than 25 deg: more
  // than 15 deg apart is what the rule guarantees after correction.
  EXPECT_GE(keyframes.size(), 10u);
  for (size_t a = 0; a < object.info.keyframes.size(); ++a)
    for (size_t b = 0; b < a; ++b) {
      const auto dir = [&](const Isometry3d& p) {
        return (p.inverse().translation() - mesh_.boundingCenter().cast<double>()).normalized();
      };
      EXPECT_GT(std::acos(std::clamp(dir(object.info.keyframes[a].camera_T_object)
                                         .dot(dir(object.info.keyframes[b].camera_T_object)),
                                     -1.0, 1.0)) /
                    kDeg,
                15.0);
    }
  EXPECT_FALSE(object.mesh.texture.empty());  // the object file carries the tracker's texture
  // Keyframe poses come from the tracker (corrected on shared features): most within 1.5 cm.
  int accurate = 0;
  for (const Keyframe& k : object.info.keyframes)
    accurate += translationError(k.camera_T_object, truth[k.frame]) < 0.015 &&
                rotationDistance(k.camera_T_object, truth[k.frame]) < 6 * kDeg;
  EXPECT_GE(accurate, static_cast<int>(0.8 * object.info.keyframes.size()));
  // Held-out views from the part of the view sphere the video showed (above the box). The
  // tracker's keyframe errors (up to 8 mm here) are the limit: measured 10/10 found, 8 within
  // 1 cm, 9 within 2 cm (with 25 deg keyframe steps and unconditional keyframe corrections:
  // 8 found, 6 and 7).
  EXPECT_GE(recogniseHeldOut(*context_, mesh_, object, 10, 63, 0.02, 5, 60), 7);
}

TEST_F(LearnedBox, RecoversALostTrackAfterACut) {
  // 20 frames of slow motion, a cut to 12 frames without the object, then the object again
  // somewhere else: recognition initialises the track at the start, the track is LOST during
  // the gap, and recognition re-initialises it within a few frames of the object's return.
  std::vector<Isometry3d> truth;
  std::vector<bool> visible;
  for (int k = 0; k < 20; ++k)
    truth.push_back(viewPose(mesh_, 30 + 1.0 * k, 25, 10, 0.5)), visible.push_back(true);
  Isometry3d away = Isometry3d::Identity();
  away.translation() = Eigen::Vector3d(50, 0, 1);
  for (int k = 0; k < 12; ++k) truth.push_back(away), visible.push_back(false);
  for (int k = 0; k < 20; ++k)
    truth.push_back(viewPose(mesh_, 200 - 1.0 * k, -15, -40, 0.55, Eigen::Vector2d(0.04, -0.02))),
        visible.push_back(true);
  const synth::SequenceSpec spec = renderSpec(41);
  synth::SequenceRenderer video(*context_, mesh_, spec);
  RecoveryConfig config;
  config.asynchronous = false;  // deterministic
  const TrackerConfig tracker_config;
  RecoveringTracker tracker(spec.camera(), tracker_config, config);
  tracker.addObject(*object_);
  int first_found = -1, lost_in_gap = 0, flagged_in_gap = 0, recovered_at = -1, hallucinated = 0;
  double worst_t = 0, worst_r = 0;
  int worst_frame = -1;
  for (size_t i = 0; i < truth.size(); ++i) {
    const RecoveredEstimate r =
        tracker.process(video.renderFrame(static_cast<int>(i), truth[i])).at(0);
    if (r.first_found && first_found < 0) first_found = static_cast<int>(i);
    if (!visible[i]) {
      lost_in_gap += r.estimate.state == TrackState::Lost;
      // Recognition runs for LOST tracks and for BAD ones (RecoveryConfig::recognise_when_bad).
      flagged_in_gap += r.estimate.state == TrackState::Lost || r.estimate.quality == Quality::Bad;
      hallucinated += r.recovered;
    } else if (i >= 32 && r.recovered && recovered_at < 0) {
      recovered_at = static_cast<int>(i);
    }
    // The recovered pose: the frame of re-initialisation and the four after it.
    if (visible[i] && r.found &&
        (i < 20 || (recovered_at >= 0 && static_cast<int>(i) <= recovered_at + 4))) {
      const double t = translationError(r.estimate.camera_T_object, truth[i]);
      const double rot = rotationDistance(r.estimate.camera_T_object, truth[i]) / kDeg;
      if (t > worst_t || rot > worst_r) worst_frame = static_cast<int>(i);
      worst_t = std::max(worst_t, t);
      worst_r = std::max(worst_r, rot);
    }
  }
  std::printf(
      "recovery: found at %d, LOST in %d gap frames (LOST or BAD in %d), recovered at %d, worst "
      "%.1f mm %.2f deg (last worsened at frame %d), %d recognitions (%.0f ms each)\n",
      first_found, lost_in_gap, flagged_in_gap, recovered_at, worst_t * 1e3, worst_r, worst_frame,
      tracker.recognitionsRun(), tracker.meanRecognitionMs());
  EXPECT_EQ(first_found, 0);
  EXPECT_GE(flagged_in_gap, 6);  // LOST or BAD: recognition is running
  EXPECT_GE(lost_in_gap, 3);  // 8 frames under 0.4x the GOOD level: LOST before the object returns
  EXPECT_EQ(hallucinated, 0);
  EXPECT_GE(recovered_at, 32);
  EXPECT_LE(recovered_at, 35);
  EXPECT_LT(worst_t, 0.05);
  EXPECT_LT(worst_r, 5.0);
}

TEST(VispCubeLearning, LearnedFromTheFirstHundredFramesRecognisedLaterWhereTheTrackerIs) {
  // BLORT's learning-by-showing on real frames: the tracker follows the cube through frames
  // 0-99 (views spanning 22 deg) and keyframes are automatic; recognition then runs on later
  // frames, whose views turn up to 56 deg further. Measured: keyframes 0 and 61, 85 of frames
  // 100-217 recognised, 84 within 1 cm / 5 deg of the tracker (with 25 deg keyframe steps or
  // an unconditional keyframe correction: 29 and 25).
  const fs::path visp = test::vispImagesDir();
  const fs::path mbt = visp / "mbt";
  if (visp.empty() || !fs::exists(mbt / "cube.cao"))
    GTEST_SKIP() << "visp-images-data is not installed";
  const Camera camera = Camera::fromVispXml((mbt / "cube.xml").string(), 640, 480);
  const Mesh cube = loadCao((mbt / "cube.cao").string());
  auto frame = [&](int i) {
    char name[32];
    std::snprintf(name, sizeof(name), "image%04d.pgm", i);
    const cv::Mat img = cv::imread((mbt / "cube" / name).string(), cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(img.empty()) << name;
    return img;
  };
  const TrackerConfig tracker_config;  // named: GCC 12 -O3 warns on a temporary's string
  const LearnConfig learn_config;
  VideoLearner learner(camera, cube, readVispPos((mbt / "cube.0.pos").string()), tracker_config,
                       learn_config);
  for (int i = 0; i < 100; ++i) learner.process(frame(i));
  const ObjectModel object = learner.finish("cube", "ViSP mbt/cube frames 0-99");
  EXPECT_GE(object.info.keyframes.size(), 2u);
  Recognizer recognizer(camera);
  recognizer.addObject(object);
  int tried = 0, found = 0, agree = 0;
  // Frames 100-199 (beyond, views turn more than 50 deg from the learned ones); recognition on
  // every 6th frame bounds the test's time.
  for (int i = 100; i < 200; ++i) {
    const cv::Mat img = frame(i);
    const ObjectEstimate tracked = learner.tracker().track(img).at(0);
    if (i % 6 != 0) continue;
    ++tried;
    const std::vector<Detection> d = recognizer.recognize(img);
    if (d.empty()) continue;
    ++found;
    agree += translationError(d[0].camera_T_object, tracked.camera_T_object) < 0.01 &&
             rotationDistance(d[0].camera_T_object, tracked.camera_T_object) < 5 * kDeg;
  }
  std::printf("ViSP cube: %zu keyframes; recognised %d of %d frames, %d within 1 cm / 5 deg\n",
              object.info.keyframes.size(), found, tried, agree);
  EXPECT_GE(found, tried / 2);
  EXPECT_GE(agree, found * 9 / 10);
}

namespace {

/// The `blort` executable of this build tree (tests/<test> -> blort/cli/blort), or empty.
fs::path cliPath() {
  std::error_code ec;
  const fs::path exe = fs::canonical("/proc/self/exe", ec);
  const fs::path cli = exe.parent_path().parent_path() / "blort" / "cli" / "blort";
  return !ec && fs::exists(cli) ? cli : fs::path();
}

/// Runs a shell command, returns its exit status and puts stdout+stderr into `output`.
int run(const std::string& command, std::string& output) {
  output.clear();
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  char buffer[4096];
  while (fgets(buffer, sizeof(buffer), pipe)) output += buffer;
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST(RecognizerCli, LearnRecognizeAndTrackObjects) {
  const fs::path cli = cliPath();
  if (cli.empty()) GTEST_SKIP() << "blort executable not built";
  const fs::path dir = test::freshTempDir("recognizer_cli");
  const std::string b = "'" + cli.string() + "' ";
  const std::string d = "'" + dir.string() + "/";
  std::string out;
  ASSERT_EQ(run(b + "generate --out " + d + "seq' --frames 30 --distance 0.4", out), 0) << out;
  ASSERT_EQ(run(b + "learn --model " + d + "seq/model.obj' --camera " + d +
                    "seq/camera.yaml' --video " + d + "seq/frames/%04d.png' --init " + d +
                    "seq/groundtruth.csv' --keyframes 0,10,20,29 --out " + d + "box.blort'",
                out),
            0)
      << out;
  EXPECT_NE(out.find("4 views"), std::string::npos) << out;
  const ObjectModel object = loadObjectModel((dir / "box.blort").string());
  EXPECT_EQ(object.info.keyframes.size(), 4u);

  // One image, CSV and JSON.
  const std::string common = "--objects " + d + "box.blort' --camera " + d + "seq/camera.yaml' ";
  ASSERT_EQ(
      run(b + "recognize " + common + "--image " + d + "seq/frames/0025.png' --out " + d + "r.csv'",
          out),
      0)
      << out;
  const std::vector<PoseRow> truth = readPoseCsv((dir / "seq" / "groundtruth.csv").string());
  {
    std::ifstream in(dir / "r.csv");
    std::string header, row;
    std::getline(in, header);
    EXPECT_EQ(header, "frame,object,tx,ty,tz,qx,qy,qz,qw,confidence");
    ASSERT_TRUE(static_cast<bool>(std::getline(in, row))) << "no detection";
    EXPECT_EQ(row.rfind("0,box,", 0), 0u) << row;
    const std::string pose = row.substr(6, row.rfind(',') - 6);
    const Isometry3d found = parsePoseString(pose);
    EXPECT_LT(translationError(found, truth[25].camera_T_object), 0.01);
    EXPECT_LT(rotationDistance(found, truth[25].camera_T_object), 5 * kDeg);
  }
  ASSERT_EQ(run(b + "recognize " + common + "--image " + d + "seq/frames/0025.png' --out " + d +
                    "r.json'",
                out),
            0)
      << out;
  std::ifstream json(dir / "r.json");
  const std::string text((std::istreambuf_iterator<char>(json)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"object\": \"box\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"confidence\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"outline_support\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"alternatives\": ["), std::string::npos) << text;

  // Tracking without an initial pose: rows start once recognition has found the box.
  ASSERT_EQ(run(b + "track " + common + "--video " + d +
                    "seq/frames/%04d.png' --sync-recognition --out " + d + "t.csv'",
                out),
            0)
      << out;
  {
    std::ifstream in(dir / "t.csv");
    std::string header, row;
    std::getline(in, header);
    EXPECT_EQ(header, "frame,object,tx,ty,tz,qx,qy,qz,qw,confidence,state,recovered");
    ASSERT_TRUE(static_cast<bool>(std::getline(in, row)));
    EXPECT_EQ(row.rfind("0,box,", 0), 0u) << row;
    EXPECT_EQ(row.substr(row.size() - 2), ",1") << row;
  }

  // Bad input: one-line errors, non-zero exit.
  EXPECT_NE(run(b + "recognize --objects " + d + "missing.blort' --camera " + d +
                    "seq/camera.yaml' --image " + d + "seq/frames/0025.png' --out " + d + "x.csv'",
                out),
            0);
  EXPECT_NE(out.find("blort recognize: error: "), std::string::npos) << out;
  EXPECT_NE(out.find("missing.blort"), std::string::npos) << out;
  fs::create_directories(dir / "empty.blort");
  EXPECT_NE(run(b + "track --objects " + d + "empty.blort' --camera " + d +
                    "seq/camera.yaml' --video " + d + "seq/frames/%04d.png' --out " + d + "x.csv'",
                out),
            0);
  EXPECT_NE(out.find("object.yaml"), std::string::npos) << out;
  EXPECT_NE(run(b + "learn --model " + d + "seq/model.obj' --camera " + d +
                    "seq/camera.yaml' --video " + d + "seq/frames/%04d.png' --init " + d +
                    "seq/groundtruth.csv' --keyframes 0,x --out " + d + "y'",
                out),
            0);
  EXPECT_NE(out.find("--keyframes"), std::string::npos) << out;

  // Recognizer configuration: --write-config writes every key, --config reads a subset back
  // (here one that demands more inliers than any detection has, so nothing is found).
  ASSERT_EQ(run(b + "recognize --write-config " + d + "rc.yaml' --matcher brute", out), 0) << out;
  EXPECT_EQ(RecognizerConfig::load((dir / "rc.yaml").string()).matcher, "brute");
  std::ofstream((dir / "strict.yaml").string()) << "%YAML:1.0\n---\nmin_inliers: 100000\n";
  ASSERT_EQ(run(b + "recognize " + common + "--config " + d + "strict.yaml' --image " + d +
                    "seq/frames/0025.png' --out " + d + "strict.csv'",
                out),
            0)
      << out;
  {
    std::ifstream in(dir / "strict.csv");
    std::string header, row;
    std::getline(in, header);
    EXPECT_FALSE(static_cast<bool>(std::getline(in, row))) << row;
  }
  std::ofstream((dir / "bad.yaml").string()) << "%YAML:1.0\n---\nratio: 7\n";
  EXPECT_NE(run(b + "recognize " + common + "--config " + d + "bad.yaml' --image " + d +
                    "seq/frames/0025.png' --out " + d + "x.csv'",
                out),
            0);
  EXPECT_NE(out.find("bad.yaml"), std::string::npos) << out;
  EXPECT_NE(out.find("ratio"), std::string::npos) << out;
}
