#include "pas/walls.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace pas {
namespace {

// > 0 when c lies left of the directed line a -> b, < 0 right of it, 0 on it.
double orientation(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

// Squared distance from p to the segment a-b [m^2].
double point_segment_distance_sq(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 e = b - a;
  const double ee = e.squaredNorm();
  double t = ee > 0.0 ? (p - a).dot(e) / ee : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (a + t * e - p).squaredNorm();
}

// c, known to be on the line through a and b, lies within their bounding box.
bool within_box(const Vec2& a, const Vec2& b, const Vec2& c) {
  return std::min(a.x(), b.x()) <= c.x() && c.x() <= std::max(a.x(), b.x()) &&
         std::min(a.y(), b.y()) <= c.y() && c.y() <= std::max(a.y(), b.y());
}

// Whether the closed segments p0-p1 and a-b have a point in common.
bool segments_touch(const Vec2& p0, const Vec2& p1, const Vec2& a, const Vec2& b) {
  const double o1 = orientation(p0, p1, a), o2 = orientation(p0, p1, b);
  const double o3 = orientation(a, b, p0), o4 = orientation(a, b, p1);
  if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0)))
    return true;  // a proper crossing
  // An end point on the other segment (collinear overlaps included).
  return (o1 == 0 && within_box(p0, p1, a)) || (o2 == 0 && within_box(p0, p1, b)) ||
         (o3 == 0 && within_box(a, b, p0)) || (o4 == 0 && within_box(a, b, p1));
}

std::string edge_text(std::size_t i, std::size_t n) {
  std::ostringstream s;
  s << "edge " << i << " (vertices " << i << "-" << (i + 1) % n << ")";
  return s.str();
}

[[noreturn]] void refuse(const std::string& name, const std::string& why) {
  throw std::invalid_argument(name + ": " + why);
}

}  // namespace

double twice_signed_area(const Polygon& polygon) {
  double a = 0.0;
  const std::size_t n = polygon.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2& p = polygon[i];
    const Vec2& q = polygon[(i + 1) % n];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return a;
}

void check_polygon(const Polygon& polygon, const std::string& name) {
  const std::size_t n = polygon.size();
  if (n < 3) refuse(name, "has " + std::to_string(n) + " vertices, a polygon needs at least 3");
  for (std::size_t i = 0; i < n; ++i)
    if (!polygon[i].allFinite()) refuse(name, "vertex " + std::to_string(i) + " is not finite");
  for (std::size_t i = 0; i < n; ++i)
    if (polygon[i] == polygon[(i + 1) % n])
      refuse(name, "vertex " + std::to_string((i + 1) % n) + " repeats vertex " +
                       std::to_string(i));
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 &a0 = polygon[i], &a1 = polygon[(i + 1) % n];
    for (std::size_t j = i + 1; j < n; ++j) {
      const Vec2 &b0 = polygon[j], &b1 = polygon[(j + 1) % n];
      if (j == i + 1 || (i == 0 && j == n - 1)) {
        // Neighbours share one vertex; they must not run back along each other.
        const Vec2& shared = (j == i + 1) ? a1 : a0;
        const Vec2& u = (j == i + 1) ? a0 : a1;
        const Vec2& w = (j == i + 1) ? b1 : b0;
        if (orientation(shared, u, w) == 0 && (u - shared).dot(w - shared) > 0)
          refuse(name, edge_text(i, n) + " and " + edge_text(j, n) +
                           " fold back onto each other: the polygon must be simple");
        continue;
      }
      if (segments_touch(a0, a1, b0, b1))
        refuse(name, edge_text(i, n) + " and " + edge_text(j, n) +
                         " cross or touch: the polygon must be simple");
    }
  }
  const double area2 = twice_signed_area(polygon);
  if (!(area2 > 0)) {
    std::ostringstream s;
    s << "the vertices run clockwise (signed area " << 0.5 * area2
      << " m^2): give them counter-clockwise, the inside is solid";
    refuse(name, s.str());
  }
}

bool polygon_contains(const Polygon& polygon, const Vec2& p) {
  bool inside = false;
  const std::size_t n = polygon.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const Vec2 &a = polygon[i], &b = polygon[j];
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (p.x() < x) inside = !inside;
    }
  }
  return inside;
}

double point_segment_distance(const Vec2& p, const Vec2& a, const Vec2& b) {
  return std::sqrt(point_segment_distance_sq(p, a, b));
}

double segment_segment_distance(const Vec2& p0, const Vec2& p1, const Vec2& a, const Vec2& b) {
  if (segments_touch(p0, p1, a, b)) return 0.0;
  return std::min({point_segment_distance(p0, a, b), point_segment_distance(p1, a, b),
                   point_segment_distance(a, p0, p1), point_segment_distance(b, p0, p1)});
}

void Walls::assign(const std::vector<Polygon>& polygons) {
  clear();
  polygons_ = polygons;
  for (std::size_t k = 0; k < polygons_.size(); ++k) {
    const Polygon& poly = polygons_[k];
    first_edge_.push_back(edges_.size());
    Vec2 lo = poly.empty() ? Vec2::Zero() : poly[0], hi = lo;
    for (std::size_t i = 0; i < poly.size(); ++i) {
      edges_.push_back({poly[i], poly[(i + 1) % poly.size()]});
      edge_polygon_.push_back(static_cast<int>(k));
      lo = lo.cwiseMin(poly[i]);
      hi = hi.cwiseMax(poly[i]);
    }
    box_lo_.push_back(lo);
    box_hi_.push_back(hi);
  }
  first_edge_.push_back(edges_.size());
}

void Walls::clear() {
  polygons_.clear();
  edges_.clear();
  edge_polygon_.clear();
  first_edge_.clear();
  box_lo_.clear();
  box_hi_.clear();
}

bool Walls::near_box(std::size_t k, const Vec2& lo, const Vec2& hi, double m) const {
  return hi.x() >= box_lo_[k].x() - m && lo.x() <= box_hi_[k].x() + m &&
         hi.y() >= box_lo_[k].y() - m && lo.y() <= box_hi_[k].y() + m;
}

double Walls::signed_distance(const Vec2& p) const {
  double d = std::numeric_limits<double>::infinity();
  for (const Segment& e : edges_) d = std::min(d, point_segment_distance(p, e.a, e.b));
  for (const Polygon& poly : polygons_)
    if (polygon_contains(poly, p)) return -d;
  return d;
}

bool Walls::disk_clear(const Vec2& p, double r) const {
  for (std::size_t k = 0; k < polygons_.size(); ++k) {
    if (!near_box(k, p, p, r)) continue;
    for (std::size_t e = first_edge_[k]; e < first_edge_[k + 1]; ++e)
      if (point_segment_distance_sq(p, edges_[e].a, edges_[e].b) < r * r) return false;
    if (polygon_contains(polygons_[k], p)) return false;
  }
  return true;
}

int Walls::nearest(const Vec2& p) const {
  int best = -1;
  double d = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < edges_.size(); ++k) {
    const double dk = point_segment_distance(p, edges_[k].a, edges_[k].b);
    if (dk < d) {
      d = dk;
      best = edge_polygon_[k];
    }
  }
  return best;
}

bool Walls::crosses(const Vec2& a, const Vec2& b) const {
  const Vec2 lo = a.cwiseMin(b), hi = a.cwiseMax(b);
  for (std::size_t k = 0; k < polygons_.size(); ++k) {
    if (!near_box(k, lo, hi, 0.0)) continue;
    for (std::size_t e = first_edge_[k]; e < first_edge_[k + 1]; ++e)
      if (segments_touch(a, b, edges_[e].a, edges_[e].b)) return true;
  }
  return false;
}

bool Walls::clear_path(const Vec2& a, const Vec2& b, double clearance) const {
  const Vec2 lo = a.cwiseMin(b), hi = a.cwiseMax(b);
  for (std::size_t k = 0; k < polygons_.size(); ++k) {
    if (!near_box(k, lo, hi, clearance)) continue;
    for (std::size_t e = first_edge_[k]; e < first_edge_[k + 1]; ++e)
      if (segment_segment_distance(a, b, edges_[e].a, edges_[e].b) < clearance) return false;
    // No edge near the path: it is all inside this wall or all outside; a tells which.
    if (polygon_contains(polygons_[k], a)) return false;
  }
  return true;
}

}  // namespace pas
