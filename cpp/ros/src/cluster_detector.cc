#include "pas_ros/cluster_detector.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace pas_ros {

void ClusterParams::validate() const {
  auto req = [](bool ok, const char* name, double v) {
    if (!ok) throw std::invalid_argument(std::string("detector.") + name + " is invalid: " +
                                         std::to_string(v));
  };
  req(std::isfinite(max_range) && max_range > 0, "max_range", max_range);
  req(std::isfinite(jump_distance) && jump_distance > 0, "jump_distance", jump_distance);
  req(min_points >= 1, "min_points", min_points);
  req(std::isfinite(min_width) && min_width >= 0, "min_width", min_width);
  req(std::isfinite(max_width) && max_width > min_width, "max_width", max_width);
  req(std::isfinite(person_radius) && person_radius > 0, "person_radius", person_radius);
}

std::vector<pas::Vec2> detect_people(const ScanData& scan, const ClusterParams& p) {
  const int n = static_cast<int>(scan.ranges.size());
  std::vector<pas::Vec2> pts(n);
  std::vector<char> valid(n, 0);
  for (int k = 0; k < n; ++k) {
    const float r = scan.ranges[k];
    if (std::isfinite(r) && r >= scan.range_min && r <= scan.range_max && r <= p.max_range &&
        r > 0) {
      const double a = scan.angle_min + k * scan.angle_increment;
      pts[k] = pas::Vec2(r * std::cos(a), r * std::sin(a));
      valid[k] = 1;
    }
  }
  // Clusters as index runs [first, last] (a run may wrap around a full-circle scan).
  struct Run {
    std::vector<int> idx;
  };
  std::vector<Run> runs;
  Run cur;
  for (int k = 0; k < n; ++k) {
    if (!valid[k]) {
      if (!cur.idx.empty()) runs.push_back(cur), cur.idx.clear();
      continue;
    }
    if (!cur.idx.empty() && (pts[k] - pts[cur.idx.back()]).norm() > p.jump_distance)
      runs.push_back(cur), cur.idx.clear();
    cur.idx.push_back(k);
  }
  if (!cur.idx.empty()) runs.push_back(cur);
  const bool full_circle = std::abs(scan.angle_increment) * n >= 2 * 3.14159265358979 - 1e-3;
  if (full_circle && runs.size() >= 2 && runs.front().idx.front() == 0 &&
      runs.back().idx.back() == n - 1 && (pts[0] - pts[n - 1]).norm() <= p.jump_distance) {
    runs.front().idx.insert(runs.front().idx.begin(), runs.back().idx.begin(),
                            runs.back().idx.end());
    runs.pop_back();
  }
  std::vector<pas::Vec2> people;
  for (const Run& r : runs) {
    if (static_cast<int>(r.idx.size()) < p.min_points) continue;
    const double width = (pts[r.idx.front()] - pts[r.idx.back()]).norm();
    if (width < p.min_width || width > p.max_width) continue;
    pas::Vec2 c(0, 0);
    for (int k : r.idx) c += pts[k];
    c /= static_cast<double>(r.idx.size());
    const double d = c.norm();
    // The returns lie on the near half of the body; that arc's centroid is 2r/pi from its centre.
    if (d > 1e-9) c *= (d + p.person_radius * 2.0 / 3.14159265358979) / d;
    people.push_back(c);
  }
  return people;
}

}  // namespace pas_ros
