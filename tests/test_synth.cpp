// Synthetic sequence generator: trajectory bounds, renders against ground truth (real GL),
// photometric variants and the on-disk format the CLI reads.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "blort/core/error.h"
#include "blort/core/pose_io.h"
#include "blort/gl/renderer.h"
#include "blort/synth/sequence.h"

namespace fs = std::filesystem;
using namespace blort;
using namespace blort::synth;

namespace {

constexpr double kDeg = M_PI / 180;
const Eigen::Vector3f kBoxExtents(0.09f, 0.06f, 0.04f);

Mesh texturedBox() { return makeBox(kBoxExtents, makeBoxTexture(kBoxExtents, 7)); }

/// Small frames keep the full-sequence tests fast on llvmpipe; the generator is size-agnostic.
SequenceSpec smallSpec(Variant variant, unsigned seed = 3) {
  SequenceSpec s;
  s.width = 320;
  s.height = 240;
  s.fx = s.fy = 300;
  s.variant = variant;
  s.seed = seed;
  return s;
}

class SynthTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { context_ = gl::Context::create(); }
  static void TearDownTestSuite() { context_.reset(); }
  static std::unique_ptr<gl::Context> context_;
};
std::unique_ptr<gl::Context> SynthTest::context_;

/// Temporary directory removed at scope end.
struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("blort_test_synth_" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

double meanGrey(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return cv::mean(g)[0];
}

double laplacianEnergy(const cv::Mat& bgr) {
  cv::Mat g, lap;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  cv::Laplacian(g, lap, CV_32F);
  return cv::mean(lap.mul(lap))[0];
}

}  // namespace

TEST(SynthVariant, ParsesAndPrintsNames) {
  for (Variant v : {Variant::Regular, Variant::Light, Variant::Noise, Variant::Occlusion})
    EXPECT_EQ(parseVariant(toString(v)), v);
  EXPECT_THROW(parseVariant("fog"), Error);
}

TEST(SynthTrajectory, StaysInViewWithinSpeedBoundsAndRotatesALot) {
  const Mesh mesh = texturedBox();
  for (unsigned seed : {1u, 2u, 3u, 4u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    SequenceSpec spec;
    spec.seed = seed;
    const Sequence seq = makeTrajectory(spec, mesh);
    ASSERT_EQ(seq.camera_T_object.size(), size_t(spec.frames));
    const double max_rot = spec.max_rot_deg_per_frame * kDeg, max_t = spec.max_trans_m_per_frame;
    double summed = 0, max_from_start = 0, fastest_t = 0;
    int fast_frames = 0;
    for (size_t i = 0; i < seq.camera_T_object.size(); ++i) {
      const Isometry3d& T = seq.camera_T_object[i];
      ASSERT_TRUE(isValidTransform(T));
      // Every model vertex projects inside the image.
      for (const auto& v : mesh.vertices) {
        const Eigen::Vector3d p = T * v.cast<double>();
        ASSERT_GT(p.z(), 0.1);
        const Eigen::Vector2d uv = seq.camera.project(p);
        EXPECT_GE(uv.x(), 0) << "frame " << i;
        EXPECT_GE(uv.y(), 0) << "frame " << i;
        EXPECT_LE(uv.x(), spec.width - 1) << "frame " << i;
        EXPECT_LE(uv.y(), spec.height - 1) << "frame " << i;
      }
      max_from_start = std::max(max_from_start, rotationDistance(seq.camera_T_object[0], T));
      if (i == 0) continue;
      const Isometry3d& P = seq.camera_T_object[i - 1];
      const double rot = rotationDistance(P, T);
      // The box's origin is its bounding-sphere centre, the point whose speed is bounded.
      const double trans = (T.translation() - P.translation()).norm();
      EXPECT_LE(rot, spec.burst_factor * max_rot + 1e-9) << "frame " << i;
      EXPECT_LE(trans, spec.burst_factor * max_t + 1e-12) << "frame " << i;
      if (rot > 1.05 * max_rot || trans > 1.05 * max_t) ++fast_frames;
      summed += rot;
      fastest_t = std::max(fastest_t, trans);
    }
    EXPECT_GT(summed, 180 * kDeg);         // large cumulative rotation ...
    EXPECT_GT(max_from_start, 60 * kDeg);  // ... that really turns the object
    EXPECT_GT(fast_frames, 0);             // there is at least one burst
    EXPECT_LT(fast_frames, spec.frames / 5);
    EXPECT_GT(fastest_t, 0.9 * max_t);
  }
}

TEST(SynthTrajectory, DeterministicGivenSeed) {
  const Mesh mesh = texturedBox();
  SequenceSpec spec;
  const Sequence a = makeTrajectory(spec, mesh), b = makeTrajectory(spec, mesh);
  spec.seed = 99;
  const Sequence c = makeTrajectory(spec, mesh);
  for (size_t i = 0; i < a.camera_T_object.size(); ++i)
    ASSERT_TRUE(a.camera_T_object[i].isApprox(b.camera_T_object[i], 0)) << i;
  EXPECT_FALSE(a.camera_T_object.back().isApprox(c.camera_T_object.back(), 1e-3));
}

TEST(SynthTrajectory, RejectsBadSpecsAndObjectsThatDoNotFit) {
  const Mesh mesh = texturedBox();
  SequenceSpec spec;
  spec.frames = 0;
  EXPECT_THROW(makeTrajectory(spec, mesh), Error);
  spec = SequenceSpec();
  spec.distance_m = 0.05;  // the box would fill more than the view
  EXPECT_THROW(makeTrajectory(spec, mesh), Error);
  spec = SequenceSpec();
  spec.burst_factor = 0.5;
  EXPECT_THROW(spec.validate(), Error);
}

TEST(SynthClutter, TexturedWithEdgesAtAllOrientationsAndDeterministic) {
  for (const std::string& photos : {std::string(), SequenceSpec().photo_dir}) {
    SCOPED_TRACE("photo_dir '" + photos + "'");
    const cv::Mat a = makeClutter(640, 480, 5, photos), b = makeClutter(640, 480, 5, photos);
    ASSERT_EQ(a.type(), CV_8UC3);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
    EXPECT_GT(cv::norm(a, makeClutter(640, 480, 6, photos), cv::NORM_L1), 0);
    // Strong gradients in all 8 orientation bins (no bin below 4% of them).
    cv::Mat g, gx, gy, mag, ang;
    cv::cvtColor(a, g, cv::COLOR_BGR2GRAY);
    cv::Sobel(g, gx, CV_32F, 1, 0);
    cv::Sobel(g, gy, CV_32F, 0, 1);
    cv::cartToPolar(gx, gy, mag, ang);
    std::vector<int> bins(8, 0);
    int strong = 0;
    for (int y = 0; y < g.rows; ++y)
      for (int x = 0; x < g.cols; ++x)
        if (mag.at<float>(y, x) > 100) {
          const double a_mod = std::fmod(ang.at<float>(y, x), float(M_PI));
          ++bins[std::min(7, int(a_mod / M_PI * 8))];
          ++strong;
        }
    EXPECT_GT(strong, 640 * 480 / 50);  // cluttered: many edge pixels
    for (int b_i = 0; b_i < 8; ++b_i) EXPECT_GT(bins[b_i], strong * 0.04) << "bin " << b_i;
  }
}

TEST_F(SynthTest, FrameShowsObjectWhereGroundTruthSays) {
  const Mesh mesh = texturedBox();
  SequenceSpec spec;  // full size, the default users get
  spec.frames = 60;
  const Sequence seq = makeTrajectory(spec, mesh);
  SequenceRenderer renderer(*context_, mesh, spec);
  gl::ScopedCurrent bind(*context_);  // renderer must also work when the caller holds the context
  gl::MeshRenderer reference(*context_, mesh);
  for (int i : {0, 25, 59}) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const cv::Mat frame = renderer.renderFrame(i, seq.camera_T_object[i]);
    ASSERT_EQ(frame.type(), CV_8UC3);
    ASSERT_EQ(frame.size(), cv::Size(spec.width, spec.height));
    const FrameInfo& info = renderer.lastFrameInfo();
    // Coverage agrees with an independent 1x render of the ground-truth pose.
    const gl::RenderedView ref = reference.render(seq.camera, seq.camera_T_object[i]);
    const cv::Mat ref_mask = ref.face_id >= 0, mask = info.object_alpha > 0.5;
    const double inter = cv::countNonZero(ref_mask & mask), uni = cv::countNonZero(ref_mask | mask);
    ASSERT_GT(uni, 500);
    EXPECT_GT(inter / uni, 0.95);
    // The mask's centroid is near the projected box centre (a box's silhouette centroid is not
    // exactly the centre's projection, hence the tolerance of a few pixels).
    const cv::Moments m = cv::moments(info.object_alpha);
    const Eigen::Vector2d c = seq.camera.project(seq.camera_T_object[i].translation());
    EXPECT_NEAR(m.m10 / m.m00, c.x(), 8);
    EXPECT_NEAR(m.m01 / m.m00, c.y(), 8);
    cv::Mat grey;
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    cv::Scalar mean_in, std_in;
    cv::meanStdDev(grey, mean_in, std_in, mask);
    EXPECT_GT(std_in[0], 5);  // textured and lit, not a flat blob
  }
}

TEST_F(SynthTest, FramesAreDeterministic) {
  const Mesh mesh = texturedBox();
  const SequenceSpec spec = smallSpec(Variant::Noise);
  const Sequence seq = makeTrajectory(spec, mesh);
  SequenceRenderer a(*context_, mesh, spec), b(*context_, mesh, spec);
  const cv::Mat fa = a.renderFrame(12, seq.camera_T_object[12]);
  b.renderFrame(3, seq.camera_T_object[3]);  // order of calls must not matter
  const cv::Mat fb = b.renderFrame(12, seq.camera_T_object[12]);
  EXPECT_EQ(cv::norm(fa, fb, cv::NORM_INF), 0);
}

TEST_F(SynthTest, LightVariantChangesGainSlowlyAndOnceAbruptly) {
  const Mesh mesh = texturedBox();
  const SequenceSpec lspec = smallSpec(Variant::Light), rspec = smallSpec(Variant::Regular);
  const Sequence seq = makeTrajectory(lspec, mesh);
  SequenceRenderer light(*context_, mesh, lspec), regular(*context_, mesh, rspec);
  double g_min = 10, g_max = 0, prev = -1, biggest_jump = 0;
  int jumps = 0;
  Eigen::Vector3f first_light = Eigen::Vector3f::Zero();
  double light_turn = 0;
  for (int i = 0; i < lspec.frames; ++i) {
    const cv::Mat fl = light.renderFrame(i, seq.camera_T_object[i]);
    const FrameInfo& info = light.lastFrameInfo();
    const double g = info.gain;
    if (i == 0) first_light = info.light_direction;
    light_turn =
        std::max(light_turn,
                 double(std::acos(std::clamp(first_light.dot(info.light_direction), -1.f, 1.f))));
    g_min = std::min(g_min, g);
    g_max = std::max(g_max, g);
    if (prev >= 0) {
      const double jump = std::fabs(g - prev);
      biggest_jump = std::max(biggest_jump, jump);
      if (jump > 0.15) ++jumps;
    }
    prev = g;
    if (i % 30 == 15) {  // mean intensity follows the gain (clipping makes bright frames lower)
      const cv::Mat fr = regular.renderFrame(i, seq.camera_T_object[i]);
      const double ratio = meanGrey(fl) / meanGrey(fr);
      EXPECT_NEAR(ratio, g, 0.15 * g) << "frame " << i;
    }
  }
  EXPECT_LE(g_min, 0.65);
  EXPECT_GE(g_max, 1.25);
  EXPECT_GE(g_min, 0.5 - 1e-9);
  EXPECT_LE(g_max, 1.4 + 1e-9);
  EXPECT_EQ(jumps, 1);  // exactly one abrupt change; the rest is slow
  EXPECT_GT(biggest_jump, 0.25);
  EXPECT_GT(light_turn, 60 * kDeg);  // the light direction moves
}

TEST_F(SynthTest, NoiseVariantAddsHighFrequencyEnergy) {
  const Mesh mesh = texturedBox();
  const SequenceSpec nspec = smallSpec(Variant::Noise), rspec = smallSpec(Variant::Regular);
  const Sequence seq = makeTrajectory(nspec, mesh);
  SequenceRenderer noisy(*context_, mesh, nspec), regular(*context_, mesh, rspec);
  for (int i : {0, 70}) {
    const cv::Mat fn = noisy.renderFrame(i, seq.camera_T_object[i]);
    const cv::Mat fr = regular.renderFrame(i, seq.camera_T_object[i]);
    EXPECT_GT(laplacianEnergy(fn), 1.5 * laplacianEnergy(fr)) << "frame " << i;
    // The added noise has roughly the specified sigma (8 of 255, per channel).
    cv::Mat diff;
    cv::subtract(fn, fr, diff, cv::noArray(), CV_32F);
    cv::Scalar mean, sd;
    cv::meanStdDev(diff.reshape(1), mean, sd);
    EXPECT_NEAR(mean[0], 0, 1.5);
    EXPECT_GT(sd[0], 6);
    EXPECT_LT(sd[0], 16);  // noise plus the difference the extra defocus blur makes
  }
}

TEST_F(SynthTest, OcclusionVariantCoversUpToAboutAThirdOfTheObject) {
  const Mesh mesh = texturedBox();
  for (unsigned seed : {3u, 4u}) {  // different occluders / entry sides
    SCOPED_TRACE("seed " + std::to_string(seed));
    const SequenceSpec ospec = smallSpec(Variant::Occlusion, seed);
    const SequenceSpec rspec = smallSpec(Variant::Regular, seed);
    const Sequence seq = makeTrajectory(ospec, mesh);
    SequenceRenderer occluded(*context_, mesh, ospec), regular(*context_, mesh, rspec);
    double max_fraction = 0;
    int occluded_frames = 0, peak_frame = -1;
    for (int i = 0; i < ospec.frames; ++i) {
      occluded.renderFrame(i, seq.camera_T_object[i]);
      const FrameInfo& info = occluded.lastFrameInfo();
      // The reported fraction is what the masks say.
      const double own = info.object_alpha.dot(info.occluder_alpha) /
                         std::max(1e-9, cv::sum(info.object_alpha)[0]);
      EXPECT_NEAR(info.occluded_fraction, own, 1e-6) << "frame " << i;
      if (info.occluded_fraction > max_fraction)
        max_fraction = info.occluded_fraction, peak_frame = i;
      if (info.occluded_fraction > 0.05) ++occluded_frames;
      if (i < ospec.frames / 5 || i > ospec.frames * 9 / 10) {
        EXPECT_EQ(info.occluded_fraction, 0) << "frame " << i;
      }
    }
    EXPECT_GT(max_fraction, 0.3);
    EXPECT_LT(max_fraction, 0.42);
    EXPECT_GT(occluded_frames, ospec.frames / 5);
    // At the peak, the occluder really replaces object pixels.
    const cv::Mat fo = occluded.renderFrame(peak_frame, seq.camera_T_object[peak_frame]);
    const cv::Mat hidden = (occluded.lastFrameInfo().object_alpha > 0.9) &
                           (occluded.lastFrameInfo().occluder_alpha > 0.9);
    const cv::Mat fr = regular.renderFrame(peak_frame, seq.camera_T_object[peak_frame]);
    cv::Mat diff;
    cv::absdiff(fo, fr, diff);
    cv::cvtColor(diff, diff, cv::COLOR_BGR2GRAY);
    ASSERT_GT(cv::countNonZero(hidden), 50);
    EXPECT_GT(cv::mean(diff, hidden)[0], 15);
  }
}

TEST_F(SynthTest, WriteSequenceProducesFilesTheCliReads) {
  TempDir tmp;
  const Mesh mesh = texturedBox();
  SequenceSpec spec = smallSpec(Variant::Occlusion);
  spec.frames = 6;
  const fs::path dir = tmp.path / "seq";
  const Sequence seq = generateSequence(dir.string(), *context_, mesh, spec);
  ASSERT_EQ(seq.camera_T_object.size(), 6u);

  const Camera cam = Camera::fromFile((dir / "camera.yaml").string());
  EXPECT_EQ(cam.width(), spec.width);
  EXPECT_EQ(cam.height(), spec.height);
  EXPECT_TRUE(cam.K().isApprox(seq.camera.K()));

  const auto rows = readPoseCsv((dir / "groundtruth.csv").string());
  ASSERT_EQ(rows.size(), 6u);
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].frame, long(i));
    EXPECT_TRUE(rows[i].camera_T_object.isApprox(seq.camera_T_object[i], 1e-8)) << i;
  }

  const Mesh loaded = loadMesh((dir / "model.obj").string());
  EXPECT_FALSE(loaded.texture.empty());
  EXPECT_EQ(loaded.faceCount(), mesh.faceCount());
  EXPECT_NEAR(loaded.boundingRadius(), mesh.boundingRadius(), 1e-5);

  EXPECT_TRUE(fs::exists(dir / "frames.csv"));
  EXPECT_TRUE(fs::exists(dir / "spec.yaml"));
  // The CLI opens the frames as an image sequence through cv::VideoCapture.
  cv::VideoCapture cap((dir / "frames" / "%04d.png").string(), cv::CAP_IMAGES);
  ASSERT_TRUE(cap.isOpened());
  int n = 0;
  for (cv::Mat f; cap.read(f); ++n) EXPECT_EQ(f.size(), cv::Size(spec.width, spec.height));
  EXPECT_EQ(n, 6);
  // Same frames as a fresh render (files are not re-encoded lossily).
  SequenceRenderer renderer(*context_, mesh, spec);
  const cv::Mat f3 = renderer.renderFrame(3, seq.camera_T_object[3]);
  EXPECT_EQ(cv::norm(f3, cv::imread((dir / "frames" / "0003.png").string()), cv::NORM_INF), 0);
}

TEST(Synth, TableSceneHasThePapersFaceCountAndTexturedParts) {
  const Mesh scene = makeTableScene(1);
  EXPECT_NO_THROW(scene.validate());
  EXPECT_EQ(scene.faceCount(), 1536u);
  EXPECT_TRUE(std::all_of(scene.face_textured.begin(), scene.face_textured.end(),
                          [](bool textured) { return textured; }));
  // Origin at the bounding-box centre; a table top about 13 x 9 x 8 cm.
  EXPECT_LE(scene.boundingCenter().norm(), 1e-6f);
  Eigen::Vector3f lo = scene.vertices[0], hi = scene.vertices[0];
  for (const Eigen::Vector3f& v : scene.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  EXPECT_NEAR(hi.x() - lo.x(), 0.13f, 1e-4f);
  EXPECT_NEAR(hi.y() - lo.y(), 0.09f, 1e-4f);
  EXPECT_NEAR(hi.z() - lo.z(), 0.078f, 1e-4f);
  // Deterministic per seed; another seed prints other labels on the same geometry.
  EXPECT_EQ(cv::norm(makeTableScene(1).texture, scene.texture, cv::NORM_INF), 0.0);
  const Mesh other = makeTableScene(2);
  EXPECT_EQ(other.vertices, scene.vertices);
  ASSERT_EQ(other.texture.size(), scene.texture.size());
  EXPECT_GT(cv::norm(other.texture, scene.texture, cv::NORM_L1), 0.0);
}
