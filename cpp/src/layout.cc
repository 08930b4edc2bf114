#include "pas/layout.h"

#include <algorithm>
#include <cmath>

namespace pas {
namespace {

constexpr long kMaxReachCells = 1000000;
// The depth of the people's goal zone at each end of an arm or corridor, where they turn [m].
constexpr double kGoalZoneDepth = 1.5;
// How far the robot's start and goal areas stay from an end: past the people's turning zone,
// so that nobody turns on the robot's goal [m].
constexpr double kEndMargin = 2.0;

// The counter-clockwise rectangle [x0, x1] x [y0, y1].
Polygon rectangle(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

LayoutPlan plan_corridor(const LayoutDims& d, double clearance) {
  const double w = 0.5 * d.corridor_width, l = 0.5 * d.corridor_length, t = d.wall_thickness;
  LayoutPlan p;
  // The long walls, and the end walls between them: a closed hallway nobody leaves.
  p.walls = {rectangle(-l - t, -w - t, l + t, -w), rectangle(-l - t, w, l + t, w + t),
             rectangle(-l - t, -w, -l, w), rectangle(l, -w, l + t, w)};
  p.robot_start = {{-l + kEndMargin, -w + clearance}, {-0.25 * l, w - clearance}};
  p.robot_goal = {{0.25 * l, -w + clearance}, {l - kEndMargin, w - clearance}};
  p.human_spawn = {{{-l, -w}, {l, w}}};
  p.spawn_goal_zone = {-1};
  // Walking to -x the right is +y, to +x it is -y.
  p.human_goal = {{{-l, 0.0}, {-l + kGoalZoneDepth, w}}, {{l - kGoalZoneDepth, -w}, {l, 0.0}}};
  return p;
}

LayoutPlan plan_corner(const LayoutDims& d, double clearance) {
  const double w = d.arm_width, a = d.arm_length, t = d.wall_thickness;
  LayoutPlan p;
  // The outer wall runs under the -x arm and the junction, then up the right of the +y arm; the
  // inner wall's convex corner at (0, w) is the corner people come round; an end wall closes
  // each arm, so that nobody leaves the L.
  const double e = w + a + t;  // the far side of the +y arm's end wall
  p.walls = {{{-a - t, -t}, {w + t, -t}, {w + t, e}, {w, e}, {w, 0.0}, {-a - t, 0.0}},
             {{-a - t, w}, {0.0, w}, {0.0, e}, {-t, e}, {-t, w + t}, {-a - t, w + t}},
             rectangle(-a - t, 0.0, -a, w), rectangle(0.0, w + a, w, e)};
  p.robot_start = {{-a + kEndMargin, clearance}, {-a / 3.0, w - clearance}};
  p.robot_goal = {{clearance, w + a / 3.0}, {w - clearance, w + a - kEndMargin}};
  p.human_spawn = {{{-a, 0.0}, {0.0, w}}, {{0.0, w}, {w, w + a}}};
  p.spawn_goal_zone = {1, 0};  // from one arm to the far end of the other
  // Zone 0, the end of the -x arm, is reached turning right round the inner corner (the inner
  // lanes, the junction's quarter at (0, w)); zone 1, the end of the +y arm, turning left (the
  // outer lanes, the quarter at (w, 0)).
  p.human_goal = {{{-a, 0.5 * w}, {-a + kGoalZoneDepth, w}},
                  {{0.5 * w, w + a - kGoalZoneDepth}, {w, w + a}}};
  p.waypoints = {{0.5 * w, 0.5 * w}};
  p.via_area = {{{0.15 * w, 0.5 * w}, {0.5 * w, 0.85 * w}}, {{0.5 * w, 0.15 * w}, {0.85 * w, 0.5 * w}}};
  p.waypoint_reach = 0.5 * w;
  return p;
}

}  // namespace

Vec2 Area::sample(Rng& rng) const {
  const double x = rng.uniform(lo.x(), hi.x());
  const double y = rng.uniform(lo.y(), hi.y());
  return {x, y};
}

LayoutPlan plan_layout(const LayoutDims& dims, double clearance) {
  switch (dims.layout) {
    case Layout::kCorridor: return plan_corridor(dims, clearance);
    case Layout::kCorner: return plan_corner(dims, clearance);
    case Layout::kOpen: break;
  }
  return {};
}

Vec2 SceneFrame::to_world(const Vec2& p) const {
  Vec2 q = p - origin;
  if (mirror) q.y() = -q.y();
  const double c = std::cos(angle), s = std::sin(angle);
  return {c * q.x() - s * q.y(), s * q.x() + c * q.y()};
}

Polygon SceneFrame::to_world(const Polygon& polygon) const {
  Polygon out;
  out.reserve(polygon.size());
  for (const Vec2& v : polygon) out.push_back(to_world(v));
  if (mirror) std::reverse(out.begin(), out.end());
  return out;
}

ReachMap::ReachMap(const Walls& walls, const Vec2& lo, const Vec2& hi, double clearance,
                   double cell)
    : lo_(lo), cell_(cell) {
  const Vec2 size = (hi - lo).cwiseMax(Vec2(cell, cell));
  nx_ = static_cast<long>(std::ceil(size.x() / cell_));
  ny_ = static_cast<long>(std::ceil(size.y() / cell_));
  if (nx_ * ny_ > kMaxReachCells) {
    cell_ *= std::sqrt(static_cast<double>(nx_ * ny_) / kMaxReachCells) * 1.001;
    nx_ = static_cast<long>(std::ceil(size.x() / cell_));
    ny_ = static_cast<long>(std::ceil(size.y() / cell_));
  }
  free_.assign(nx_ * ny_, 0);
  reached_.assign(nx_ * ny_, 0);
  clearance_.assign(nx_ * ny_, 0.0f);
  const double need = clearance + 0.5 * cell_;
  for (long i = 0; i < nx_ * ny_; ++i) {
    const double d = walls.signed_distance(centre(i));
    clearance_[i] = static_cast<float>(std::min(d, 1e6));
    free_[i] = d >= need;
  }
}

long ReachMap::index(const Vec2& p) const {
  const double fx = std::floor((p.x() - lo_.x()) / cell_);
  const double fy = std::floor((p.y() - lo_.y()) / cell_);
  if (!(fx >= 0 && fx < nx_ && fy >= 0 && fy < ny_)) return -1;
  return static_cast<long>(fy) * nx_ + static_cast<long>(fx);
}

Vec2 ReachMap::centre(long i) const {
  return lo_ + cell_ * Vec2(static_cast<double>(i % nx_) + 0.5, static_cast<double>(i / nx_) + 0.5);
}

bool ReachMap::flood(const Vec2& from) {
  const long start = index(from);
  if (start < 0 || !free_[start]) return false;
  if (reached_[start]) return true;
  std::vector<long> queue{start};
  reached_[start] = 1;
  // Every cell enters the queue at most once, so this ends after nx * ny visits.
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const long c = queue[head], x = c % nx_, y = c / nx_;
    const long next[4] = {x > 0 ? c - 1 : -1, x + 1 < nx_ ? c + 1 : -1, y > 0 ? c - nx_ : -1,
                          y + 1 < ny_ ? c + nx_ : -1};
    for (long n : next) {
      if (n >= 0 && free_[n] && !reached_[n]) {
        reached_[n] = 1;
        queue.push_back(n);
      }
    }
  }
  return true;
}

bool ReachMap::free(const Vec2& p) const {
  const long i = index(p);
  return i >= 0 && free_[i];
}

bool ReachMap::reached(const Vec2& p) const {
  const long i = index(p);
  return i >= 0 && reached_[i];
}

void ReachMap::flood(const Area& area) {
  for (long i = 0; i < nx_ * ny_; ++i) {
    const Vec2 c = centre(i);
    if (free_[i] && !reached_[i] && (c.array() >= area.lo.array()).all() &&
        (c.array() <= area.hi.array()).all())
      flood(c);
  }
}

void ReachMap::forget() { std::fill(reached_.begin(), reached_.end(), 0); }

bool ReachMap::any_in(const Area& area, const std::vector<std::uint8_t>& mask, const Vec2& away,
                      double min_dist, double clearance) const {
  for (long i = 0; i < nx_ * ny_; ++i) {
    if (!mask[i] || clearance_[i] < clearance) continue;
    const Vec2 c = centre(i);
    if ((c.array() >= area.lo.array()).all() && (c.array() <= area.hi.array()).all() &&
        (min_dist <= 0.0 || (c - away).norm() >= min_dist))
      return true;
  }
  return false;
}

bool ReachMap::reaches(const Area& area, const Vec2& away, double min_dist,
                       double clearance) const {
  return any_in(area, reached_, away, min_dist, clearance);
}

bool ReachMap::has_clear(const Area& area, double clearance) const {
  return any_in(area, free_, Vec2::Zero(), 0.0, clearance);
}

}  // namespace pas
