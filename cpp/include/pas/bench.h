// Timing kernels for `python -m pas.bench`: loops that must not pay for Python per call.
// Each returns the mean time of one unit of work in microseconds, measured on a steady clock.
#pragma once

#include <cstdint>

namespace pas::bench {

// ORCA (float32, as RVO2) on RVO2's "Circle" example scaled to `num_agents`: agents evenly on a
// circle (spacing 2.5 m), goals at the antipodes, neighbor_dist 15, max_neighbors 10, horizons
// 10 s, radius 1.5, max speed 2, dt 0.25. Returns us per agent-step over `steps` steps.
double orca_circle_us_per_agent_step(int num_agents, int steps);

// ORCA step of the paper's crowd: 6 humans on the 4 m circle (radius 0.46 = 0.3 + 0.01 + 0.15,
// max speed 1, neighbor_dist 10, max_neighbors 5, horizons 5). Returns us per step.
double orca_paper_us_per_step(int steps, std::uint64_t seed);

// One 1440-beam scan / O_t from a scan with detections / G_t, on a random 6-person scene.
double laser_scan_us(int iterations, std::uint64_t seed);
double observation_grid_us(int iterations, std::uint64_t seed);
double ground_truth_grid_us(int iterations, std::uint64_t seed);

}  // namespace pas::bench
