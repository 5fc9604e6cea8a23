// MeshRenderer against CPU geometry: silhouette, metric depth, face ids, ROI consistency,
// texture placement, culling and error handling, on a real off-screen GL context.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "blort/core/error.h"
#include "blort/gl/renderer.h"

namespace blort::gl {
namespace {

constexpr float kHalf = 0.04f;  // 8 cm cube
constexpr int kCells = 8;       // checker cells per texture side

/// Cube centred at the origin, one polygon (face id 0..5) per side, every side mapping the
/// whole texture with uv (0,0) at its first corner. Face 0 is the -z side.
Mesh makeCube(const cv::Mat& texture = cv::Mat()) {
  Mesh mesh;
  mesh.name = "test-cube";
  // Corners of each side starting at uv (0,0), then uv (1,0), (1,1), (0,1); for side 0 that is
  // image-like (u right, v down) when seen from the camera looking along +z.
  const float h = kHalf;
  const Eigen::Vector3f sides[6][4] = {
      {{-h, -h, -h}, {h, -h, -h}, {h, h, -h}, {-h, h, -h}},  // -z: seen from -z, x right y down
      {{h, -h, h}, {-h, -h, h}, {-h, h, h}, {h, h, h}},      // +z
      {{-h, -h, h}, {-h, -h, -h}, {-h, h, -h}, {-h, h, h}},  // -x
      {{h, -h, -h}, {h, -h, h}, {h, h, h}, {h, h, -h}},      // +x
      {{-h, -h, h}, {h, -h, h}, {h, -h, -h}, {-h, -h, -h}},  // -y
      {{-h, h, -h}, {h, h, -h}, {h, h, h}, {-h, h, h}},      // +y
  };
  const Eigen::Vector2f uvs[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (uint32_t f = 0; f < 6; ++f) {
    const auto base = static_cast<uint32_t>(mesh.vertices.size());
    for (const auto& v : sides[f]) mesh.vertices.push_back(v);
    // The listed order turns clockwise about the outward normal, so triangles take it reversed
    // (counter-clockwise from outside); OutwardNormals checks this.
    for (const std::array<int, 3>& tri : {std::array<int, 3>{0, 2, 1}, {0, 3, 2}}) {
      mesh.triangles.push_back({base + tri[0], base + tri[1], base + tri[2]});
      mesh.triangle_uvs.push_back({uvs[tri[0]], uvs[tri[1]], uvs[tri[2]]});
      mesh.triangle_face.push_back(f);
    }
    mesh.face_textured.push_back(!texture.empty());
  }
  mesh.texture = texture;
  return mesh;
}

/// Colour of checker cell (column i, row j): unique per cell so flips and shifts show.
cv::Vec3b cellColour(int i, int j) {
  return cv::Vec3b(static_cast<uchar>(20 + 30 * i), static_cast<uchar>(20 + 30 * j),
                   (i + j) % 2 ? 255 : 0);
}

cv::Mat checkerTexture() {
  const int cell = 8;
  cv::Mat tex(kCells * cell, kCells * cell, CV_8UC3);
  for (int y = 0; y < tex.rows; ++y)
    for (int x = 0; x < tex.cols; ++x) tex.at<cv::Vec3b>(y, x) = cellColour(x / cell, y / cell);
  return tex;
}

Camera testCamera() {
  Eigen::Matrix3d K;
  K << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1;
  return Camera(640, 480, K);
}

/// Oblique pose showing three sides (-z, -x, -y), 50 cm in front of the camera.
Isometry3d obliquePose() {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.015, -0.01, 0.5);
  return T;
}

/// Front side (-z) squarely facing the camera.
Isometry3d frontalPose() {
  Isometry3d T = Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.02, 0.01, 0.5);
  return T;
}

/// Pixels whose centre lies inside the convex hull of the projected vertices (the rasteriser's
/// pixel-centre rule), computed on the CPU.
cv::Mat cpuSilhouette(const Mesh& mesh, const Camera& camera, const Isometry3d& T) {
  std::vector<cv::Point2f> points, hull;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector2d uv = camera.project(T * v.cast<double>());
    points.emplace_back(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
  }
  cv::convexHull(points, hull);
  const cv::Rect box = cv::boundingRect(hull) & cv::Rect(0, 0, camera.width(), camera.height());
  cv::Mat mask = cv::Mat::zeros(camera.height(), camera.width(), CV_8U);
  for (int y = box.y; y < box.br().y; ++y)
    for (int x = box.x; x < box.br().x; ++x)
      if (cv::pointPolygonTest(hull, cv::Point2f(static_cast<float>(x), static_cast<float>(y)),
                               false) > 0)
        mask.at<uchar>(y, x) = 255;
  return mask;
}

double iou(const cv::Mat& a, const cv::Mat& b) {
  const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 0;
}

/// Camera-frame centre and outward normal of cube side f.
void sideCentre(int f, const Isometry3d& T, Eigen::Vector3d& centre, Eigen::Vector3d& normal) {
  static const Eigen::Vector3d normals[6] = {-Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ(),
                                             -Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitX(),
                                             -Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitY()};
  centre = T * (normals[f] * kHalf);
  normal = T.linear() * normals[f];
}

class Renderer : public ::testing::Test {
 protected:
  void SetUp() override {
    context_ = Context::create();
    current_ = std::make_unique<ScopedCurrent>(*context_);
  }
  void TearDown() override { current_.reset(); }
  std::unique_ptr<Context> context_;
  std::unique_ptr<ScopedCurrent> current_;
};

TEST(RendererMesh, OutwardNormals) {
  const Mesh cube = makeCube();
  ASSERT_NO_THROW(cube.validate());
  for (size_t t = 0; t < cube.triangles.size(); ++t) {
    const Eigen::Vector3f centroid =
        (cube.vertices[cube.triangles[t][0]] + cube.vertices[cube.triangles[t][1]] +
         cube.vertices[cube.triangles[t][2]]) /
        3;
    EXPECT_GT(cube.triangleNormal(t).dot(centroid), 0) << "triangle " << t;
  }
}

TEST_F(Renderer, SilhouetteMatchesProjectedCube) {
  const Mesh cube = makeCube();
  MeshRenderer renderer(*context_, cube);
  const Camera camera = testCamera();
  for (const Isometry3d& T : {obliquePose(), frontalPose()}) {
    const RenderedView view = renderer.render(camera, T);
    ASSERT_EQ(view.colour.type(), CV_8UC3);
    ASSERT_EQ(view.depth.type(), CV_32F);
    ASSERT_EQ(view.face_id.type(), CV_32S);
    EXPECT_EQ(view.roi, cv::Rect(0, 0, 640, 480));
    const cv::Mat rendered = view.face_id >= 0;
    const cv::Mat expected = cpuSilhouette(cube, camera, T);
    EXPECT_GT(iou(rendered, expected), 0.98);
    // Background is black with depth 0; foreground has positive depth and non-black colour.
    cv::Mat grey;
    cv::cvtColor(view.colour, grey, cv::COLOR_BGR2GRAY);
    EXPECT_EQ(cv::countNonZero(grey & ~rendered), 0);
    EXPECT_EQ(cv::countNonZero((view.depth > 0) != rendered), 0);
    EXPECT_EQ(cv::countNonZero((grey > 0) != rendered), 0);
  }
}

TEST_F(Renderer, DepthIsMetricCameraZ) {
  MeshRenderer renderer(*context_, makeCube());
  const Camera camera = testCamera();
  const Isometry3d T = frontalPose();
  const RenderedView view = renderer.render(camera, T);
  const Eigen::Vector3d front = T * Eigen::Vector3d(0, 0, -kHalf);
  const Eigen::Vector2d uv = camera.project(front);
  const float z = view.depth.at<float>(static_cast<int>(std::lround(uv.y())),
                                       static_cast<int>(std::lround(uv.x())));
  EXPECT_NEAR(z, front.z(), 1e-3);
  EXPECT_NEAR(z, 0.46, 1e-3);
}

TEST_F(Renderer, FaceIdsAndDepthAtVisibleFaceCentres) {
  MeshRenderer renderer(*context_, makeCube());
  const Camera camera = testCamera();
  const Isometry3d T = obliquePose();
  const RenderedView view = renderer.render(camera, T);
  int visible = 0;
  for (int f = 0; f < 6; ++f) {
    Eigen::Vector3d centre, normal;
    sideCentre(f, T, centre, normal);
    if (normal.dot(centre) >= -0.2 * centre.norm()) continue;  // back-facing or grazing
    ++visible;
    const Eigen::Vector2d uv = camera.project(centre);
    const cv::Point px(static_cast<int>(std::lround(uv.x())),
                       static_cast<int>(std::lround(uv.y())));
    EXPECT_EQ(view.face_id.at<int>(px), f) << "side " << f;
    EXPECT_NEAR(view.depth.at<float>(px), centre.z(), 1e-3) << "side " << f;
  }
  EXPECT_EQ(visible, 3);
  // Flat shading makes neighbouring sides differ in grey, so geometry edges show.
  std::vector<int> greys;
  for (int f = 0; f < 6; ++f) {
    Eigen::Vector3d centre, normal;
    sideCentre(f, T, centre, normal);
    if (normal.dot(centre) >= -0.2 * centre.norm()) continue;
    const Eigen::Vector2d uv = camera.project(centre);
    const cv::Vec3b c = view.colour.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())),
                                                  static_cast<int>(std::lround(uv.x())));
    EXPECT_EQ(c[0], c[1]);
    EXPECT_EQ(c[1], c[2]);
    greys.push_back(c[0]);
  }
  for (size_t i = 0; i < greys.size(); ++i)
    for (size_t j = i + 1; j < greys.size(); ++j) EXPECT_GT(std::abs(greys[i] - greys[j]), 8);
}

TEST_F(Renderer, RoiRenderEqualsCropOfFullRender) {
  MeshRenderer renderer(*context_, makeCube(checkerTexture()));
  const Camera camera = testCamera();
  const Isometry3d T = obliquePose();
  const RenderedView full = renderer.render(camera, T);
  const cv::Rect bounds = MeshRenderer::projectedBounds(renderer.mesh(), camera, T, 3);
  ASSERT_FALSE(bounds.empty());
  // The whole silhouette lies inside the projected bounds.
  EXPECT_EQ(cv::countNonZero(full.face_id >= 0), cv::countNonZero(full.face_id(bounds) >= 0));
  for (const cv::Rect& roi : {bounds, cv::Rect(300, 200, 57, 41), cv::Rect(0, 0, 640, 480)}) {
    const RenderedView part = renderer.render(camera, T, {}, roi);
    ASSERT_EQ(part.roi, roi);
    ASSERT_EQ(part.colour.size(), roi.size());
    const double n = roi.area();
    EXPECT_LE(cv::countNonZero(part.face_id != full.face_id(roi)) / n, 0.002);
    cv::Mat colour_diff;
    cv::absdiff(part.colour, full.colour(roi), colour_diff);
    EXPECT_LE(cv::countNonZero(colour_diff.reshape(1) > 2) / (3 * n), 0.003);
    cv::Mat both = (part.face_id >= 0) & (full.face_id(roi) >= 0);
    cv::Mat depth_diff;
    cv::absdiff(part.depth, full.depth(roi), depth_diff);
    double max_diff = 0;
    cv::minMaxLoc(depth_diff, nullptr, &max_diff, nullptr, nullptr, both);
    EXPECT_LT(max_diff, 1e-4);
  }
}

TEST_F(Renderer, TexturedFaceShowsChecker) {
  MeshRenderer renderer(*context_, makeCube(checkerTexture()));
  const Camera camera = testCamera();
  const Isometry3d T = frontalPose();
  const RenderedView view = renderer.render(camera, T);
  for (const cv::Point cell :
       {cv::Point(0, 0), cv::Point(7, 0), cv::Point(2, 5), cv::Point(6, 7), cv::Point(3, 3)}) {
    // Cell centre on side 0: uv (0,0) at (-h,-h), u along +x, v along +y.
    const double u = (cell.x + 0.5) / kCells, v = (cell.y + 0.5) / kCells;
    const Eigen::Vector3d p =
        T * Eigen::Vector3d(-kHalf + 2 * kHalf * u, -kHalf + 2 * kHalf * v, -kHalf);
    const Eigen::Vector2d px = camera.project(p);
    const cv::Vec3b got = view.colour.at<cv::Vec3b>(static_cast<int>(std::lround(px.y())),
                                                    static_cast<int>(std::lround(px.x())));
    const cv::Vec3b want = cellColour(cell.x, cell.y);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(got[c], want[c], 6) << "cell " << cell << " channel " << c;
  }
  // Per-face override: untextured rendering of the same mesh is flat grey.
  ShadingOptions flat;
  flat.use_texture.assign(6, false);
  const RenderedView grey = renderer.render(camera, T, flat);
  const Eigen::Vector2d c = camera.project(T * Eigen::Vector3d(0, 0, -kHalf));
  const cv::Vec3b g = grey.colour.at<cv::Vec3b>(static_cast<int>(std::lround(c.y())),
                                                static_cast<int>(std::lround(c.x())));
  EXPECT_EQ(g[0], g[1]);
  EXPECT_EQ(g[1], g[2]);
  EXPECT_GT(g[0], 0);
  // Wrong-sized override is rejected.
  ShadingOptions bad;
  bad.use_texture.assign(5, true);
  EXPECT_THROW(renderer.render(camera, T, bad), Error);
}

TEST_F(Renderer, SetTextureReplacesTexture) {
  MeshRenderer renderer(*context_, makeCube(checkerTexture()));
  renderer.setTexture(cv::Mat(16, 16, CV_8UC3, cv::Scalar(10, 200, 90)));
  const Camera camera = testCamera();
  const Isometry3d T = frontalPose();
  const Eigen::Vector2d c = camera.project(T * Eigen::Vector3d(0.01, 0.01, -kHalf));
  const cv::Vec3b got = renderer.render(camera, T).colour.at<cv::Vec3b>(
      static_cast<int>(std::lround(c.y())), static_cast<int>(std::lround(c.x())));
  EXPECT_EQ(got, cv::Vec3b(10, 200, 90));
}

TEST_F(Renderer, BackFacesAreCulledAndHiddenFacesOccluded) {
  MeshRenderer renderer(*context_, makeCube());
  const Camera camera = testCamera();
  // Shifted right so that the camera sees the front (-z) and the left (-x) side only.
  Isometry3d T = Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.08, 0.0, 0.5);
  const RenderedView view = renderer.render(camera, T);
  std::vector<int> seen(6, 0);
  for (int y = 0; y < view.face_id.rows; ++y)
    for (int x = 0; x < view.face_id.cols; ++x) {
      const int f = view.face_id.at<int>(y, x);
      ASSERT_LT(f, 6);
      if (f >= 0) ++seen[static_cast<size_t>(f)];
    }
  EXPECT_GT(seen[0], 5000);
  EXPECT_GT(seen[2], 100);
  for (int f : {1, 3, 4, 5}) EXPECT_EQ(seen[static_cast<size_t>(f)], 0) << "side " << f;
  EXPECT_GT(iou(view.face_id >= 0, cpuSilhouette(renderer.mesh(), camera, T)), 0.98);
}

TEST_F(Renderer, ProjectedBoundsContainsSilhouetteAndClips) {
  const Mesh cube = makeCube();
  const Camera camera = testCamera();
  const cv::Rect b = MeshRenderer::projectedBounds(cube, camera, obliquePose());
  const cv::Mat mask = cpuSilhouette(cube, camera, obliquePose());
  EXPECT_EQ(cv::countNonZero(mask(b)), cv::countNonZero(mask));
  EXPECT_LT(b.area(), 2 * cv::countNonZero(mask));
  Isometry3d off = frontalPose();
  off.translation().x() = 0.3;  // partially outside the image on the right
  const cv::Rect clipped = MeshRenderer::projectedBounds(cube, camera, off);
  EXPECT_EQ(clipped.br().x, 640);
  Isometry3d behind = frontalPose();
  behind.translation().z() = -0.5;
  EXPECT_TRUE(MeshRenderer::projectedBounds(cube, camera, behind).empty());
}

TEST_F(Renderer, ObjectBehindCameraRendersBackground) {
  MeshRenderer renderer(*context_, makeCube());
  Isometry3d behind = frontalPose();
  behind.translation().z() = -0.5;
  const RenderedView view = renderer.render(testCamera(), behind);
  EXPECT_EQ(cv::countNonZero(view.face_id >= 0), 0);
  EXPECT_EQ(cv::countNonZero(view.depth), 0);
}

TEST_F(Renderer, RejectsBadInput) {
  MeshRenderer renderer(*context_, makeCube());
  Isometry3d nan_pose = frontalPose();
  nan_pose.translation().x() = std::nan("");
  EXPECT_THROW(renderer.render(testCamera(), nan_pose), Error);
  EXPECT_THROW(renderer.render(testCamera(), frontalPose(), {}, cv::Rect(600, 400, 100, 100)),
               Error);
  Mesh broken = makeCube();
  broken.triangles[0][0] = 999;
  EXPECT_THROW(MeshRenderer(*context_, broken), Error);
}

TEST(RendererThreads, TwoContextsRenderConcurrently) {
  const Mesh cube = makeCube(checkerTexture());
  const Camera camera = testCamera();
  const Isometry3d poses[2] = {obliquePose(), frontalPose()};
  std::string failures[2];
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      try {
        auto context = Context::create();
        ScopedCurrent current(*context);
        MeshRenderer renderer(*context, cube);
        const cv::Mat expected = cpuSilhouette(cube, camera, poses[t]);
        for (int round = 0; round < 8; ++round) {
          const RenderedView view = renderer.render(camera, poses[t]);
          const double overlap = iou(view.face_id >= 0, expected);
          if (overlap < 0.98) failures[t] = "IoU " + std::to_string(overlap);
        }
      } catch (const std::exception& e) {
        failures[t] = e.what();
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures[0], "");
  EXPECT_EQ(failures[1], "");
}

}  // namespace
}  // namespace blort::gl
