// The geometry a policy was trained on, read from the file written by `python -m pas.export`.
//
// The TorchScript archive is a zip; pas.export stores metadata.json (archive/extra/metadata.json,
// covered by the file's sha256) uncompressed. Reading it runs no code: the zip's central
// directory is parsed and the JSON document decoded by a small strict parser. pas_driver reads
// it at start-up so that its grid is the model's (launch/driver_params.yaml).
#pragma once

#include <string>

#include "pas/crowd.h"
#include "pas/tracker.h"

namespace pas_ros {

struct ModelGeometry {
  std::string method;
  std::string kinematics;       // "unicycle" or "holonomic"
  double time_step = 0;         // control period [s]
  int frames = 0, rows = 0, cols = 0;
  double resolution = 0;        // [m per cell]
  double fov_radius = 0;        // [m]
  bool heading_aligned = false;
  int num_beams = 0;            // the grid builder's laser layout
  double laser_fov = 0, range_min = 0, range_max = 0;
  // A policy that corrects obs-orca (metadata "prior": "obs-orca"; empty: none) and the values its
  // obs-orca had in training: the resolved config's robot_orca and env.scenario's robot_radius,
  // orca_radius_pad and robot_max_speed, and env.tracker (metadata "config"; a model exported
  // before env.tracker existed: the defaults), which the driver then takes.
  std::string prior;
  // A policy inside the obs-orca shield (metadata "shield": "obs-orca", holonomic only; empty:
  // none): its obs-orca's values are read as a prior's.
  std::string shield;
  pas::RobotOrcaParams robot_orca;
  pas::TrackerParams tracker;
  double robot_radius = 0, orca_radius_pad = 0, robot_max_speed = 0;
  double robot_max_accel = 0;   // limits.robot_max_accel (read for a shield)
};

// The "archive/extra/metadata.json" member of a zip held in `bytes` (stored, not deflated).
// Throws std::runtime_error with a one-line reason.
std::string zip_stored_member(const std::string& bytes, const std::string& suffix);

// Geometry from the metadata JSON text; throws std::runtime_error naming the missing field.
ModelGeometry parse_model_geometry(const std::string& json);

// Reads `path` (at most 1 GiB) and parses its metadata; throws std::runtime_error
// "<path>: <reason>".
ModelGeometry read_model_geometry(const std::string& path);

}  // namespace pas_ros
