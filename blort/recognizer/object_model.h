#pragma once
// A learned object (mesh + captured texture + SIFT codebook + learning metadata) and its
// versioned on-disk format.
#include <string>
#include <vector>

#include "blort/core/mesh.h"
#include "blort/core/se3.h"
#include "blort/recognizer/codebook.h"

namespace blort {

/// One keyframe of the learning run.
struct Keyframe {
  int frame = 0;                                        ///< frame number in the learning video
  Isometry3d camera_T_object = Isometry3d::Identity();  ///< pose the features were mapped with
  int features = 0;                                     ///< features learned from it
};

/// Where and how an object was learned (kept for provenance; not needed to recognise).
struct LearningInfo {
  std::string source;  ///< video path or description
  int image_width = 0, image_height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  ///< intrinsics of the learning camera (pixels)
  std::vector<Keyframe> keyframes;
};

/// Everything blort knows about a learned object.
struct ObjectModel {
  std::string name;
  Mesh mesh;          ///< object frame, metres, with the captured texture
  Codebook codebook;  ///< SIFT codebook with 3D locations in the mesh's frame
  LearningInfo info;
};

/// Current version of the object directory format (see README "Object files").
constexpr int kObjectFormatVersion = 1;

/// Writes an object directory: object.yaml (format, version, name, counts, learning metadata),
/// mesh.obj/.mtl/.png (saveMeshObj) and codebook.bin (binary samples, entries, checksum).
/// Creates the directory. Throws blort::Error on I/O failure.
void saveObjectModel(const ObjectModel& object, const std::string& dir);

/// Reads and validates an object directory; throws blort::Error naming the file and the problem
/// for a missing/corrupt file, a wrong format/version, a checksum mismatch or counts that
/// disagree between object.yaml, the mesh and the codebook.
ObjectModel loadObjectModel(const std::string& dir);

}  // namespace blort
