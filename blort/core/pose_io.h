#pragma once
// Text formats for camera_T_object: CSV `frame,tx,ty,tz,qx,qy,qz,qw[,extra...]` and ViSP .pos.
#include <string>
#include <vector>

#include "blort/core/se3.h"

namespace blort {

/// One pose row of a CSV file.
struct PoseRow {
  long frame = 0;
  Isometry3d camera_T_object = Isometry3d::Identity();
  std::vector<std::string> extra;  ///< columns after qw, as text
};

/// Reads a CSV with header starting `frame,tx,ty,tz,qx,qy,qz,qw`. Throws naming file and line.
std::vector<PoseRow> readPoseCsv(const std::string& path);
/// Parses "tx,ty,tz,qx,qy,qz,qw" (metres, quaternion x y z w).
Isometry3d parsePoseString(const std::string& text);
/// Reads ViSP's .pos: six numbers tx ty tz thetaux thetauy thetauz.
Isometry3d readVispPos(const std::string& path);
/// Parses one finite number that fills the whole text; throws "<where>: '<text>' is not a
/// number" (or "non-finite value") otherwise. Shared by the pose readers and the tools.
double parseNumber(const std::string& text, const std::string& where);
/// Formats "tx,ty,tz,qx,qy,qz,qw" with enough digits to round-trip.
std::string formatPose(const Isometry3d& camera_T_object);

}  // namespace blort
