#include "pas/bench.h"

#include <chrono>
#include <cmath>
#include <vector>

#include "pas/common.h"
#include "pas/grid.h"
#include "pas/laser.h"
#include "pas/orca.h"
#include "pas/rng.h"

namespace pas::bench {
namespace {

using Clock = std::chrono::steady_clock;

double elapsed_us(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

using V = orca::Vector2<float>;

void set_prefs_towards(orca::Simulator<float>& sim, const std::vector<V>& goals) {
  for (std::size_t i = 0; i < sim.num_agents(); ++i) {
    V g = goals[i] - sim.agent_position(i);
    const float d2 = orca::abs_sq(g);
    const float vmax = sim.agent_max_speed(i);
    if (d2 > vmax * vmax) g = orca::normalize(g) * vmax;
    sim.set_agent_pref_velocity(i, g);
  }
}

std::vector<Circle> scene(std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Circle> disks;
  while (disks.size() < 6) {
    Circle c{Vec2(rng.uniform(-3.5, 3.5), rng.uniform(-3.5, 3.5)), rng.uniform(0.3, 0.4)};
    if (c.center.norm() > c.radius + 0.5) disks.push_back(c);
  }
  return disks;
}

}  // namespace

double orca_circle_us_per_agent_step(int num_agents, int steps) {
  orca::AgentParams<float> p;
  p.neighbor_dist = 15.0f;
  p.max_neighbors = 10;
  p.time_horizon = 10.0f;
  p.time_horizon_obst = 10.0f;
  p.radius = 1.5f;
  p.max_speed = 2.0f;
  orca::Simulator<float> sim(0.25f, p);
  const float R = 2.5f * num_agents / (2.0f * static_cast<float>(kPi));
  std::vector<V> goals;
  for (int i = 0; i < num_agents; ++i) {
    const float a = 2.0f * static_cast<float>(kPi) * i / num_agents;
    const V pos(R * std::cos(a), R * std::sin(a));
    sim.add_agent(pos);
    goals.push_back(-pos);
  }
  // Warm up past the first steps, where everybody is still far apart.
  for (int t = 0; t < 10; ++t) {
    set_prefs_towards(sim, goals);
    sim.do_step();
  }
  const auto t0 = Clock::now();
  for (int t = 0; t < steps; ++t) {
    set_prefs_towards(sim, goals);
    sim.do_step();
  }
  return elapsed_us(t0) / (static_cast<double>(steps) * num_agents);
}

double orca_paper_us_per_step(int steps, std::uint64_t seed) {
  orca::AgentParams<float> p;
  p.neighbor_dist = 10.0f;
  p.max_neighbors = 5;
  p.time_horizon = 5.0f;
  p.time_horizon_obst = 5.0f;
  p.radius = 0.46f;
  p.max_speed = 1.0f;
  orca::Simulator<float> sim(0.25f, p);
  Rng rng(seed);
  std::vector<V> goals;
  for (int i = 0; i < 6; ++i) {
    const double a = 2 * kPi * i / 6 + rng.uniform(-0.2, 0.2);
    const V pos(static_cast<float>(4 * std::cos(a)), static_cast<float>(4 * std::sin(a)));
    sim.add_agent(pos);
    goals.push_back(-pos);
  }
  const auto t0 = Clock::now();
  for (int t = 0; t < steps; ++t) {
    if (t % 40 == 0) {  // restart the crossing so the crowd keeps interacting
      for (int i = 0; i < 6; ++i) {
        sim.set_agent_position(i, -goals[i]);
        sim.set_agent_velocity(i, V(0.0f, 0.0f));
      }
    }
    set_prefs_towards(sim, goals);
    sim.do_step();
  }
  return elapsed_us(t0) / steps;
}

double laser_scan_us(int iterations, std::uint64_t seed) {
  const auto disks = scene(seed);
  Laser laser{LaserParams{}};
  std::vector<float> ranges(laser.params().num_beams);
  std::vector<std::int16_t> ids(laser.params().num_beams);
  const auto t0 = Clock::now();
  for (int i = 0; i < iterations; ++i)
    laser.scan(Vec2(0, 0), 0.0, disks.data(), 6, nullptr, 0, ranges.data(), ids.data());
  return elapsed_us(t0) / iterations;
}

double observation_grid_us(int iterations, std::uint64_t seed) {
  const auto disks = scene(seed);
  Laser laser{LaserParams{}};
  GridBuilder grids{GridParams{}, LaserParams{}};
  std::vector<float> ranges(laser.params().num_beams);
  std::vector<std::int16_t> ids(laser.params().num_beams);
  laser.scan(Vec2(0, 0), 0.0, disks.data(), 6, nullptr, 0, ranges.data(), ids.data());
  std::vector<Circle> detected;
  for (int h = 0; h < 6; ++h)
    for (int k = 0; k < laser.params().num_beams; ++k)
      if (ids[k] == h && ranges[k] < 3.0f) {
        detected.push_back(disks[h]);
        break;
      }
  std::vector<std::uint8_t> out(grids.params().num_cells());
  const auto t0 = Clock::now();
  for (int i = 0; i < iterations; ++i)
    grids.observation_from_scan(Vec2(0, 0), 0.0, ranges.data(), detected.data(),
                                static_cast<int>(detected.size()), out.data());
  return elapsed_us(t0) / iterations;
}

double ground_truth_grid_us(int iterations, std::uint64_t seed) {
  const auto disks = scene(seed);
  GridBuilder grids{GridParams{}, LaserParams{}};
  std::vector<std::uint8_t> out(grids.params().num_cells());
  const auto t0 = Clock::now();
  for (int i = 0; i < iterations; ++i) grids.ground_truth(Vec2(0, 0), 0.0, disks.data(), 6, out.data());
  return elapsed_us(t0) / iterations;
}

}  // namespace pas::bench
