// libFuzzer harness of the LaserScan -> occupancy grid path as the driver runs it
// (cpp/ros/src/scan_conversion.cc, cluster_detector.cc, the core's GridBuilder):
//   check_scan -> (accepted only) resample_scan, detect_people, ObservationStack::push,
// plus the core's GridBuilder::observation_from_scan / observation_analytic / Laser::scan with
// fuzzed laser and grid parameters, ranges (NaN, +-inf, negatives, huge) and poses.
// Post-conditions: every cell code in {0, 1, 2}; a scan of discarded readings frees nothing.
#include <fuzzer/FuzzedDataProvider.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "pas/grid.h"
#include "pas/laser.h"
#include "pas_ros/cluster_detector.h"
#include "pas_ros/scan_conversion.h"

namespace {

void require(bool ok) {
  if (!ok) __builtin_trap();
}

float reading(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange<int>(0, 9)) {
    case 0: return std::numeric_limits<float>::quiet_NaN();
    case 1: return std::numeric_limits<float>::infinity();
    case 2: return -std::numeric_limits<float>::infinity();
    case 3: return -in.ConsumeFloatingPointInRange<float>(0.0f, 1e3f);
    case 4: return in.ConsumeFloatingPoint<float>();  // anything, incl. 3.4e38 and subnormals
    default: return in.ConsumeFloatingPointInRange<float>(0.0f, 30.0f);
  }
}

double pose(FuzzedDataProvider& in) {
  return in.ConsumeBool() ? in.ConsumeFloatingPointInRange<double>(-100.0, 100.0)
                          : in.ConsumeFloatingPoint<double>();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  // ---- the driver's path ----
  pas_ros::ScanData s;
  s.angle_min = in.ConsumeBool() ? -3.14159 : in.ConsumeFloatingPoint<double>();
  s.angle_increment = in.ConsumeBool() ? 2 * 3.14159 / 360 : in.ConsumeFloatingPoint<double>();
  s.range_min = in.ConsumeBool() ? 0.15 : in.ConsumeFloatingPoint<double>();
  s.range_max = in.ConsumeBool() ? 12.0 : in.ConsumeFloatingPoint<double>();
  const int n = in.ConsumeIntegralInRange<int>(0, 2000);
  s.ranges.resize(n);
  for (float& r : s.ranges) r = reading(in);
  const double angle_max = in.ConsumeBool() ? s.angle_min + s.angle_increment * (n - 1)
                                            : in.ConsumeFloatingPoint<double>();
  pas::LaserParams laser;  // the builder's layout: 1440 beams, full circle
  pas::GridParams grid;
  grid.size = 32;
  if (pas_ros::check_scan(s, angle_max).empty()) {
    std::vector<float> beams(laser.num_beams);
    pas_ros::resample_scan(s, laser, in.ConsumeFloatingPointInRange<double>(-10, 10), beams.data());
    pas_ros::ClusterParams cp;
    std::vector<pas::Circle> people;
    for (const pas::Vec2& q : pas_ros::detect_people(s, cp)) {
      require(q.allFinite());
      people.push_back({q, cp.person_radius});
    }
    pas_ros::ObservationStack stack(grid, laser, 4);
    const double x = pose(in), y = pose(in), yaw = pose(in);
    if (std::isfinite(x) && std::isfinite(y) && std::isfinite(yaw)) {
      stack.push(pas::Vec2(x, y), yaw, beams.data(), people);
      std::vector<std::uint8_t> out(4 * stack.cells_per_frame());
      stack.copy_stack(out.data());
      for (std::uint8_t c : out) require(c <= 2);
    }
  }
  // ---- the core with fuzzed parameters ----
  pas::LaserParams lp;
  lp.num_beams = in.ConsumeIntegralInRange<int>(-1, 3000);
  lp.fov = in.ConsumeBool() ? 6.283185307179586 : in.ConsumeFloatingPoint<double>();
  lp.range_min = in.ConsumeFloatingPointInRange<double>(-1.0, 5.0);
  lp.range_max = in.ConsumeBool() ? 25.0 : in.ConsumeFloatingPoint<double>();
  pas::GridParams gp;
  gp.size = in.ConsumeIntegralInRange<int>(0, 80);
  gp.resolution = in.ConsumeBool() ? 0.1 : in.ConsumeFloatingPoint<double>();
  gp.fov_radius = in.ConsumeBool() ? 3.0 : in.ConsumeFloatingPoint<double>();
  gp.heading_aligned = in.ConsumeBool();
  try {
    lp.validate();
    gp.validate();
  } catch (const std::invalid_argument&) {
    return 0;  // invalid parameters are refused with a clear error: that is the contract
  }
  pas::GridBuilder g(gp, lp);
  pas::Laser l(lp);
  std::vector<float> ranges(lp.num_beams);
  for (float& r : ranges) r = reading(in);
  std::vector<pas::Circle> disks(in.ConsumeIntegralInRange<int>(0, 6));
  for (auto& d : disks) {
    d.center = pas::Vec2(pose(in), pose(in));
    d.radius = in.ConsumeBool() ? 0.3 : in.ConsumeFloatingPoint<double>();
  }
  const pas::Vec2 c(pose(in), pose(in));
  const double h = pose(in);
  std::vector<std::uint8_t> out(gp.num_cells()), det(disks.size());
  g.observation_from_scan(c, h, ranges.data(), disks.data(), static_cast<int>(disks.size()), out.data());
  for (std::uint8_t v : out) require(v <= 2);
  std::vector<float> none(lp.num_beams, std::numeric_limits<float>::quiet_NaN());
  g.observation_from_scan(c, h, none.data(), nullptr, 0, out.data());
  for (std::uint8_t v : out) require(v == pas::kUnknown);
  g.observation_analytic(c, h, disks.data(), static_cast<int>(disks.size()), out.data(), det.data());
  for (std::uint8_t v : out) require(v <= 2);
  g.ground_truth(c, h, disks.data(), static_cast<int>(disks.size()), out.data());
  for (std::uint8_t v : out) require(v == pas::kFree || v == pas::kOccupied);
  std::vector<std::int16_t> ids(lp.num_beams);
  l.scan(c, h, disks.data(), static_cast<int>(disks.size()), nullptr, 0, ranges.data(), ids.data());
  return 0;
}
