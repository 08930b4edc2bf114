// The geometry a policy was trained on, read from the file written by `python -m pas.export`.
//
// The TorchScript archive is a zip; pas.export stores metadata.json (archive/extra/metadata.json,
// covered by the file's sha256) uncompressed. Reading it runs no code: the zip's central
// directory is parsed and the JSON document decoded by a small strict parser. pas_driver reads
// it at start-up so that its grid is the model's (launch/driver_params.yaml).
#pragma once

#include <string>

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
