// A built-in person detector from one laser scan, for when no PoseArray detector (DR-SPAAM)
// runs: consecutive returns closer than jump_distance form a cluster; a cluster of
// [min_points, ...] returns whose end-to-end width is in [min_width, max_width] is a person,
// centred 2 r / pi behind the centroid of its returns along the ray (the laser sees the near
// half of a body of radius r = person_radius; that arc's centroid lies 2 r / pi in front of the
// centre). No ROS, unit-tested.
//
// It cannot tell people from pillars, chair legs or other person-sized things: on a real robot
// remove the static map's returns first (see docs/deployment.md) or run DR-SPAAM.
#pragma once

#include <vector>

#include "pas/geometry.h"
#include "pas_ros/scan_conversion.h"

namespace pas_ros {

struct ClusterParams {
  double max_range = 3.5;       // returns beyond this are ignored [m]
  double jump_distance = 0.15;  // a larger gap between neighbouring returns splits clusters [m]
  int min_points = 3;           // fewer returns: noise
  double min_width = 0.05;      // [m]
  double max_width = 0.9;       // wider: a wall or a group [m]
  double person_radius = 0.3;   // disk painted per detection [m]
  void validate() const;        // throws std::invalid_argument naming the parameter
};

// Person centres in the laser frame [m].
std::vector<pas::Vec2> detect_people(const ScanData& scan, const ClusterParams& p);

}  // namespace pas_ros
