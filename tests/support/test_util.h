#pragma once
// Shared helpers for blort tests: fresh temporary directories and data locations.
#include <filesystem>
#include <string>

#include "blort/core/camera.h"

namespace blort::test {

/// A new empty directory under the system temp dir, unique per process and name.
std::filesystem::path freshTempDir(const std::string& name);
/// Root of the ViSP dataset from Debian's visp-images-data, or empty if it is not installed.
std::filesystem::path vispImagesDir();
/// The blort source tree (for bundled models).
std::filesystem::path sourceDir();
/// A 640x480 pinhole camera without distortion: focal length 600 px, principal point at
/// (320, 240).
Camera vgaCamera();

}  // namespace blort::test
