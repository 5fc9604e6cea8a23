// Generates the bundled textured models (models/box, models/cylinder) with blort's own
// primitives and OBJ writer. The textures imitate printed packages: large text, stripes, a
// barcode and random blobs, so that every part of the surface looks different (good for
// texture-based tracking). Deterministic: a fixed seed and raw mt19937 output only.
//
// Build and run from the repository root (after building blort_core into build/):
//   g++ -std=c++17 -O2 -I. models/make_models.cpp build/blort/core/libblort_core.a
//       $(pkg-config --cflags --libs eigen3 opencv4) -lassimp -o /tmp/make_models   (one line)
//   /tmp/make_models models
#include <Eigen/Geometry>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "blort/core/mesh.h"

namespace {

constexpr double kPixelsPerCm = 64;  ///< drawing density of the undistorted side canvases

/// Small deterministic helpers on a shared generator.
struct Rng {
  std::mt19937 gen;
  explicit Rng(unsigned seed) : gen(seed) {}
  int uniform(int lo, int hi) { return lo + int(gen() % unsigned(hi - lo + 1)); }
  cv::Scalar colour() { return cv::Scalar(uniform(0, 255), uniform(0, 255), uniform(0, 255)); }
  /// Saturated colour, so that the package has strong contrast.
  cv::Scalar vivid() {
    cv::Scalar c(uniform(0, 60), uniform(0, 60), uniform(0, 60));
    c[uniform(0, 2)] = uniform(200, 255);
    if (uniform(0, 1)) c[uniform(0, 2)] = uniform(150, 255);
    return c;
  }
};

/// Draws `s` with its baseline-left corner at `at`, scaled to fit max_w x max_h pixels, with an
/// optional outline for contrast on any background. Returns the text height used.
int fittedText(cv::Mat& img, const std::string& s, cv::Point at, int max_w, int max_h,
               cv::Scalar colour, const cv::Scalar* outline = nullptr) {
  const int font = cv::FONT_HERSHEY_DUPLEX;
  int base = 0;
  const cv::Size unit = cv::getTextSize(s, font, 1.0, 1, &base);
  const double scale = std::min(double(max_w) / unit.width, double(max_h) / unit.height);
  const int thick = std::max(1, int(scale * 1.5));
  if (outline)
    cv::putText(img, s, at, font, scale, *outline, thick + std::max(2, thick), cv::LINE_AA);
  cv::putText(img, s, at, font, scale, colour, thick, cv::LINE_AA);
  return int(unit.height * scale);
}

void blobs(cv::Mat& img, Rng& rng, int count, int max_radius) {
  for (int i = 0; i < count; ++i) {
    const cv::Point c(rng.uniform(0, img.cols - 1), rng.uniform(0, img.rows - 1));
    const cv::Size axes(rng.uniform(4, max_radius), rng.uniform(4, max_radius));
    cv::ellipse(img, c, axes, rng.uniform(0, 179), 0, 360, rng.vivid(), cv::FILLED, cv::LINE_8);
  }
}

void stripes(cv::Mat& img, Rng& rng, cv::Rect band, bool diagonal) {
  for (int x = band.x - band.height; x < band.x + band.width; x += rng.uniform(8, 30)) {
    const int w = rng.uniform(3, 12);
    const cv::Point a(x, band.y), b(diagonal ? x + band.height : x, band.y + band.height);
    cv::line(img, a, b, rng.vivid(), w, cv::LINE_8);
  }
}

void barcode(cv::Mat& img, Rng& rng, cv::Rect r) {
  cv::rectangle(img, r, cv::Scalar(255, 255, 255), cv::FILLED);
  for (int x = r.x + 6; x < r.x + r.width - 6;) {
    const int w = rng.uniform(1, 5);
    cv::rectangle(img, cv::Rect(x, r.y + 4, w, r.height - 8), cv::Scalar(0, 0, 0), cv::FILLED);
    x += w + rng.uniform(1, 5);
  }
}

/// One package side as seen from outside, undistorted (width x height in cm).
cv::Mat drawSide(double w_cm, double h_cm, int variant, Rng& rng) {
  const int W = int(w_cm * kPixelsPerCm), H = int(h_cm * kPixelsPerCm);
  cv::Mat img(H, W, CV_8UC3, rng.vivid());
  stripes(img, rng, cv::Rect(0, H * 3 / 4, W, H / 4), variant % 2 == 0);
  blobs(img, rng, 18 + 4 * variant, std::max(12, H / 8));
  const char* titles[] = {"BLORT", "CRUNCH", "TRACK-O", "POSE!", "6 DoF", "FLAKES"};
  const cv::Scalar white(255, 255, 255), black(0, 0, 0);
  const int x0 = W / 14;
  int y = H / 14 + H / 4;
  fittedText(img, titles[variant % 6], {x0, y}, W * 3 / 4, H / 4, cv::Scalar(20, 20, 20), &white);
  y += H / 7;
  fittedText(img, "side " + std::to_string(variant + 1) + " - net wt 375 g", {x0, y}, W * 3 / 5,
             H / 12, black);
  y += H / 9;
  fittedText(img, "render & compare since 2009", {x0, y}, W / 2, H / 14, white, &black);
  barcode(img, rng, cv::Rect(W - W / 3 - 10, H - H / 4 - 20, W / 3, H / 5));
  cv::rectangle(img, cv::Rect(0, 0, W, H), cv::Scalar(0, 0, 0), 6);  // printed border
  return img;
}

/// Box atlas (3x2 cells of `cell` pixels) in makeBox's side order and orientation.
cv::Mat boxTexture(const Eigen::Vector3f& size_m, int cell) {
  const Eigen::Vector3f cm = size_m * 100.f;
  // (width, height) of each side in image terms: +X/-X: y by z, +Y/-Y: x by z, +Z/-Z: x by y.
  const double dims[6][2] = {{cm.y(), cm.z()}, {cm.y(), cm.z()}, {cm.x(), cm.z()},
                             {cm.x(), cm.z()}, {cm.x(), cm.y()}, {cm.x(), cm.y()}};
  Rng rng(20240611);
  cv::Mat atlas(2 * cell, 3 * cell, CV_8UC3);
  for (int f = 0; f < 6; ++f) {
    const cv::Mat side = drawSide(dims[f][0], dims[f][1], f, rng);
    cv::resize(side, atlas(cv::Rect((f % 3) * cell, (f / 3) * cell, cell, cell)),
               cv::Size(cell, cell), 0, 0, cv::INTER_AREA);
  }
  return atlas;
}

/// A lid/bottom disc drawn in a square cell.
void drawCap(cv::Mat cell, Rng& rng, const std::string& label) {
  const int s = cell.cols;
  cell.setTo(cv::Scalar(60, 60, 60));
  const cv::Point c(s / 2, s / 2);
  cv::circle(cell, c, s / 2 - 2, rng.vivid(), cv::FILLED, cv::LINE_8);
  for (int r = s / 2 - 12; r > s / 6; r -= rng.uniform(10, 28))
    cv::circle(cell, c, r, rng.vivid(), rng.uniform(2, 8), cv::LINE_8);
  blobs(cell, rng, 10, s / 14);
  const cv::Scalar white(255, 255, 255);
  fittedText(cell, label, {s / 5, s / 2 - s / 12}, s / 3, s / 10, cv::Scalar(0, 0, 0), &white);
  // Keep the cell outside the disc plain (it is never sampled).
  cv::Mat outside(cell.size(), CV_8UC1, cv::Scalar(255));
  cv::circle(outside, c, s / 2 - 1, cv::Scalar(0), cv::FILLED);
  cell.setTo(cv::Scalar(60, 60, 60), outside);
  cv::line(cell, c, {s - s / 8, s / 2}, cv::Scalar(0, 0, 0), 4);  // marks the +x direction
}

/// Cylinder atlas in makeCylinder's layout: side label on the upper half, caps below.
cv::Mat cylinderTexture(float radius_m, float height_m, int size) {
  Rng rng(77);
  cv::Mat atlas(size, size, CV_8UC3, cv::Scalar(60, 60, 60));
  const double circumference_cm = 2 * M_PI * radius_m * 100, height_cm = height_m * 100;
  cv::Mat label = drawSide(circumference_cm, height_cm, 0, rng);
  // A second title around the back, so the label does not repeat when the can turns.
  const int W = label.cols, H = label.rows;
  const cv::Scalar white(255, 255, 255);
  cv::rectangle(label, cv::Rect(W / 2 + W / 16, H / 8, W / 3, H / 4), cv::Scalar(30, 30, 160),
                cv::FILLED);
  fittedText(label, "SOUP No. 32", {W / 2 + W / 12, H / 8 + H / 5}, W / 3 - W / 24, H / 6, white);
  stripes(label, rng, cv::Rect(W / 2, H / 2 + H / 10, W / 2, H / 8), true);
  cv::resize(label, atlas(cv::Rect(0, 0, size, size / 2)), cv::Size(size, size / 2), 0, 0,
             cv::INTER_AREA);
  drawCap(atlas(cv::Rect(0, size / 2, size / 2, size / 2)), rng, "LID");
  drawCap(atlas(cv::Rect(size / 2, size / 2, size / 2, size / 2)), rng, "BASE");
  return atlas;
}

}  // namespace

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  const fs::path out = argc > 1 ? argv[1] : "models";
  try {
    const Eigen::Vector3f box_size(0.09f, 0.06f, 0.04f);
    fs::create_directories(out / "box");
    blort::Mesh box = blort::makeBox(box_size, boxTexture(box_size, 400));
    box.name = "box";
    blort::saveMeshObj(box, (out / "box" / "box.obj").string());
    fs::create_directories(out / "cylinder");
    blort::Mesh cyl = blort::makeCylinder(0.035f, 0.10f, 32, cylinderTexture(0.035f, 0.10f, 1024));
    cyl.name = "cylinder";
    blort::saveMeshObj(cyl, (out / "cylinder" / "cylinder.obj").string());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_models: %s\n", e.what());
    return 1;
  }
  return 0;
}
