// Acceptance on real data: ViSP's textured cube sequence (Debian visp-images-data), tracked
// from mbt/cube.0.pos with texture captured at frame 0, compared with the trajectory of ViSP's
// vpMbGenericTracker (EDGE+KLT) computed in the same run by blort_visp_peer.
#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/imgcodecs.hpp>

#include "blort/core/camera.h"
#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/tracker/tracker.h"
#include "support/test_util.h"

using namespace blort;

namespace {

[[maybe_unused]] double meanCornerDistancePx(const Camera& camera, const Mesh& mesh,
                                             const Isometry3d& a, const Isometry3d& b) {
  double sum = 0;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = v.cast<double>();
    sum += (camera.project(a * p) - camera.project(b * p)).norm();
  }
  return sum / mesh.vertices.size();
}

}  // namespace

TEST(VispCube, TrackedWithoutLossAndWithinThreePixelsOfVisp) {
  const auto visp = test::vispImagesDir();
  if (visp.empty()) {
    GTEST_SKIP() << "visp-images-data is not installed";
  }
  const auto mbt = visp / "mbt";
  const Camera camera = Camera::fromVispXml((mbt / "cube.xml").string(), 640, 480);
  const Mesh cube = loadCao((mbt / "cube.cao").string());
  const Isometry3d initial = readVispPos((mbt / "cube.0.pos").string());

  Tracker tracker(camera);
  const int id = tracker.addModel(cube);
  tracker.setPose(id, initial);
  std::vector<Isometry3d> ours;
  int lost = 0;
  for (int i = 0; i < 218; ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "image%04d.pgm", i);
    const cv::Mat frame = cv::imread((mbt / "cube" / name).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(frame.empty()) << name;
    const ObjectEstimate e = tracker.track(frame).at(id);
    if (i == 0) {
      EXPECT_GT(tracker.captureTexture(id), 0);
    }
    ours.push_back(e.camera_T_object);
    lost += e.state == TrackState::Lost;
  }
  EXPECT_EQ(lost, 0);

#ifdef BLORT_VISP_PEER
  const auto dir = test::freshTempDir("visp_cube");
  const std::string out = (dir / "visp_edge_klt.csv").string();
  const std::string command = std::string(BLORT_VISP_PEER) + " --mode edge+klt --images '" +
                              (mbt / "cube" / "image%04d.pgm").string() + "' --model '" +
                              (mbt / "cube.cao").string() + "' --config '" +
                              (mbt / "cube.xml").string() + "' --init-pos '" +
                              (mbt / "cube.0.pos").string() + "' --out '" + out + "' > /dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  const auto reference = readPoseCsv(out);
  ASSERT_EQ(reference.size(), ours.size());
  double sum = 0, worst = 0;
  for (size_t i = 0; i < ours.size(); ++i) {
    const double d = meanCornerDistancePx(camera, cube, ours[i], reference[i].camera_T_object);
    sum += d;
    worst = std::max(worst, d);
  }
  const double mean = sum / ours.size();
  std::printf("cube: mean corner distance to ViSP EDGE+KLT %.2f px (worst frame %.2f px)\n", mean,
              worst);
  EXPECT_LT(mean, 3.0);
#else
  std::printf("blort_visp_peer not built (no ViSP): only the no-loss criterion was checked\n");
#endif
}
