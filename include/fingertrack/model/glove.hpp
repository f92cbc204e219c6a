#pragma once
// The glove: four retroreflective balls on a rigid exoskeleton over the index finger, p0 over
// the knuckle (MCP joint), p1 over the PIP joint, p2 over the DIP joint and p3 over the
// fingertip. The finger is a planar chain (paper, figure 7): the base frame has its origin at
// p0, x towards p1, z normal to the finger plane and y = z × x the side the finger bends to.
// α is the flexion at p1 and β at p2, both rotations about the base z axis.
#include <array>
#include <string>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {

enum class Handedness { kLeft, kRight };

struct GloveModel {
  int glove_id = 0;
  Handedness handedness = Handedness::kRight;
  /// |p1 − p0|, |p2 − p1|, |p3 − p2| in metres. They must differ so base and tip cannot swap.
  std::array<double, 3> link_lengths{0.044, 0.026, 0.020};
  double ball_diameter = 0.009;
  /// Fingertip hot spot relative to p3 in the distal frame (x along p2→p3, y to the bending side).
  Vec3 tip_offset{0.004, 0.009, 0.0};

  /// Smallest allowed difference between any two link lengths.
  static constexpr double kMinLinkDifference = 0.003;

  Violations validate() const;
};

/// The pose of the finger chain: its base frame in the world and the two joint angles.
struct ChainPose {
  Pose3 T_world_base = Pose3::Identity();
  double alpha = 0.0;
  double beta = 0.0;
};

using MarkerSet = std::array<Vec3, kMarkerCount>;

/// Rotation about z by angle (the paper's R_α, R_β).
Mat3 rotationZ(double angle);

/// Forward kinematics (paper, equations 11–14): marker positions in the world frame.
MarkerSet markerPositions(const GloveModel& glove, const ChainPose& pose);
/// Distal frame in the world: origin p3, x along p2→p3, same z as the base.
Pose3 distalFrame(const GloveModel& glove, const ChainPose& pose);
/// Fingertip hot spot pose: distal orientation at p3 + R_distal · tip_offset.
Pose3 tipPose(const GloveModel& glove, const ChainPose& pose);

/// Base frame from the first three markers (paper, equations 1–4). When p0, p1, p2 are
/// collinear, the roll is unobservable; `fallback_z` (a unit vector) then fixes it.
Pose3 baseFrameFromMarkers(const Vec3& p0, const Vec3& p1, const Vec3& p2,
                           const Vec3& fallback_z = Vec3::UnitZ());
/// Joint angles and base frame from four markers (least assumptions: exact for exact markers).
ChainPose chainPoseFromMarkers(const MarkerSet& markers);

/// Loads a glove file (config/glove.yaml documents the keys). Throws InputError.
GloveModel loadGlove(const std::string& path);
void saveGlove(const std::string& path, const GloveModel& glove);

}  // namespace fingertrack
