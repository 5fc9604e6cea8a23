#include "support/test_util.h"

#include <unistd.h>

#include <cstdlib>

namespace blort::test {

std::filesystem::path freshTempDir(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("blort_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

std::filesystem::path vispImagesDir() {
  const std::filesystem::path dir = "/usr/share/visp-images-data/ViSP-images";
  return std::filesystem::exists(dir / "mbt" / "cube.cao") ? dir : std::filesystem::path();
}

std::filesystem::path sourceDir() {
  const char* env = std::getenv("BLORT_SOURCE_DIR");
  return env ? std::filesystem::path(env) : std::filesystem::current_path();
}

Camera vgaCamera() {
  Eigen::Matrix3d K;
  K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  return Camera(640, 480, K);
}

}  // namespace blort::test
