#include "pas/grid.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace pas {
namespace {

// True when the segment from the origin to q passes strictly within r of c.
inline bool segment_hits_disk(double qx, double qy, double cx, double cy, double r2) {
  const double qq = qx * qx + qy * qy;
  double t = qq > 0.0 ? (cx * qx + cy * qy) / qq : 0.0;
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  const double dx = cx - t * qx, dy = cy - t * qy;
  return dx * dx + dy * dy < r2;
}

}  // namespace

void GridParams::validate() const {
  validate_fields(*this, "grid.");
}

GridBuilder::GridBuilder(const GridParams& grid, const LaserParams& laser)
    : grid_(grid), laser_(laser) {
  grid_.validate();
  laser_.validate();
  const int n = grid_.size;
  const double half = 0.5 * n * grid_.resolution;
  for (int i = 0; i < n; ++i) {
    const double y = -half + grid_.resolution * (i + 0.5);
    for (int j = 0; j < n; ++j) {
      const double x = -half + grid_.resolution * (j + 0.5);
      const double d = std::sqrt(x * x + y * y);
      if (d < grid_.fov_radius) fov_cells_.push_back({i * n + j, x, y, d});
    }
  }
  beam_of_cell_.resize(fov_cells_.size());
  const double a0 = laser_.angle_min(), inc = laser_.angle_increment();
  for (int k = 0; k < laser_.num_beams; ++k) {
    beam_cos_.push_back(static_cast<float>(std::cos(a0 + k * inc)));
    beam_sin_.push_back(static_cast<float>(std::sin(a0 + k * inc)));
  }
}

Vec2 GridBuilder::to_grid_frame(const Vec2& center, double heading, const Vec2& p) const {
  const Vec2 d = p - center;
  if (!grid_.heading_aligned) return d;
  const double c = std::cos(heading), s = std::sin(heading);
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y()};
}

void GridBuilder::update_beams(double heading) const {
  // The sensor x axis relative to the grid frame.
  const double rel = grid_.heading_aligned ? 0.0 : heading;
  if (cache_valid_ && rel == cached_heading_) return;
  const int nb = laser_.num_beams;
  const double a0 = laser_.angle_min(), inc = laser_.angle_increment();
  const bool full = laser_.fov >= kTwoPi - kFullCircleTolerance;
  for (std::size_t c = 0; c < fov_cells_.size(); ++c) {
    double bearing = std::atan2(fov_cells_[c].y, fov_cells_[c].x) - rel;
    // Bring the bearing into [a0, a0 + 2*pi).
    bearing = a0 + std::fmod(std::fmod(bearing - a0, kTwoPi) + kTwoPi, kTwoPi);
    long k = static_cast<long>(std::floor((bearing - a0) / inc + 0.5));
    if (full) {
      k %= nb;
    } else if (k < 0 || k >= nb) {
      // Beyond the edge beams by more than half a sector; the far side of the circle may wrap.
      const double back = bearing - kTwoPi;
      const long kb = static_cast<long>(std::floor((back - a0) / inc + 0.5));
      k = (kb >= 0 && kb < nb) ? kb : -1;
    }
    beam_of_cell_[c] = static_cast<std::int32_t>(k);
  }
  // Cells grouped by beam (counting sort) and the all-seen template.
  beam_start_.assign(nb + 1, 0);
  for (std::size_t c = 0; c < fov_cells_.size(); ++c)
    if (beam_of_cell_[c] >= 0) ++beam_start_[beam_of_cell_[c] + 1];
  for (int k = 0; k < nb; ++k) beam_start_[k + 1] += beam_start_[k];
  cells_by_beam_.resize(beam_start_[nb]);
  std::vector<std::int32_t> fill(beam_start_.begin(), beam_start_.end() - 1);
  free_template_.assign(grid_.num_cells(), kUnknown);
  for (std::size_t c = 0; c < fov_cells_.size(); ++c) {
    const std::int32_t b = beam_of_cell_[c];
    if (b < 0) continue;
    cells_by_beam_[fill[b]++] = {fov_cells_[c].index, static_cast<float>(fov_cells_[c].dist)};
    free_template_[fov_cells_[c].index] = kFree;
  }
  cached_heading_ = rel;
  cache_valid_ = true;
}

void GridBuilder::paint_disk(const Vec2& center, double heading, const Circle& disk,
                             std::uint8_t code, std::uint8_t* out) const {
  if (!(disk.radius > 0.0) || !std::isfinite(disk.radius) || !disk.center.allFinite()) return;
  const Vec2 c = to_grid_frame(center, heading, disk.center);
  const int n = grid_.size;
  const double res = grid_.resolution, half = 0.5 * n * res, r2 = disk.radius * disk.radius;
  // Cell index range covering the disk, clipped to the window. Clipped in double before the
  // conversion to int: a huge disk (or an inf - inf = NaN from a huge grid) must not overflow it.
  const auto lo = [&](double v) {
    const double k = std::floor((v - disk.radius + half) / res - 0.5);
    return !(k > 0.0) ? 0 : (k >= n - 1 ? n - 1 : static_cast<int>(k));
  };
  const auto hi = [&](double v) {
    const double k = std::ceil((v + disk.radius + half) / res - 0.5);
    return !(k < n - 1) ? n - 1 : (k <= 0.0 ? 0 : static_cast<int>(k));
  };
  if (!std::isfinite(c.x()) || !std::isfinite(c.y())) return;
  if (c.x() + disk.radius < -half || c.x() - disk.radius > half) return;
  if (c.y() + disk.radius < -half || c.y() - disk.radius > half) return;
  const int j0 = lo(c.x()), j1 = hi(c.x()), i0 = lo(c.y()), i1 = hi(c.y());
  for (int i = i0; i <= i1; ++i) {
    const double dy = -half + res * (i + 0.5) - c.y();
    const double rest = r2 - dy * dy;
    if (!(rest > 0.0)) continue;
    // The row's span from the chord, then corrected cell by cell with the exact test
    // (dx^2 + dy^2 < r^2), so the result is the same as testing every cell.
    const auto inside = [&](int j) {
      const double dx = -half + res * (j + 0.5) - c.x();
      return dx * dx + dy * dy < r2;
    };
    const double w = std::sqrt(rest);
    int a = static_cast<int>(std::max<double>(j0, std::min<double>(j1, std::ceil((c.x() - w + half) / res - 0.5))));
    int b = static_cast<int>(std::max<double>(j0, std::min<double>(j1, std::floor((c.x() + w + half) / res - 0.5))));
    while (a > j0 && inside(a - 1)) --a;
    while (a <= b && !inside(a)) ++a;
    while (b < j1 && inside(b + 1)) ++b;
    while (b >= a && !inside(b)) --b;
    if (a <= b) std::memset(out + i * n + a, code, static_cast<std::size_t>(b - a + 1));
  }
}

void GridBuilder::paint_polygon(const Vec2& center, double heading, const Polygon& polygon,
                                std::uint8_t code, std::uint8_t* out) const {
  const int n = grid_.size;
  const double res = grid_.resolution, half = 0.5 * n * res;
  // The edges in the grid frame as (y range, x at y_lo, dx/dy), horizontal ones left out.
  edges_.clear();
  Vec2 lo(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
  Vec2 hi = -lo;
  Vec2 prev = to_grid_frame(center, heading, polygon.empty() ? Vec2::Zero() : polygon.back());
  for (const Vec2& p : polygon) {
    const Vec2 q = to_grid_frame(center, heading, p);
    if (!q.allFinite()) return;
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
    if (q.y() != prev.y()) {
      const bool up = q.y() > prev.y();
      const Vec2& a = up ? prev : q;
      const Vec2& b = up ? q : prev;
      edges_.push_back({a.y(), b.y(), a.x(), (b.x() - a.x()) / (b.y() - a.y())});
    }
    prev = q;
  }
  if (polygon.size() < 3 || hi.x() < -half || lo.x() > half || hi.y() < -half || lo.y() > half)
    return;  // nothing of it in the window
  // Rows whose centre line meets the polygon, clipped to the window in double first.
  const double r0 = std::clamp(std::ceil((lo.y() + half) / res - 0.5), 0.0, 1.0 * n);
  const double r1 = std::clamp(std::floor((hi.y() + half) / res - 0.5), -1.0, n - 1.0);
  double xs[64];
  for (int i = static_cast<int>(r0); i <= static_cast<int>(r1); ++i) {
    const double yc = -half + res * (i + 0.5);
    // Crossings of the row's centre line with the edges, half-open in y as the crossing-number
    // test (y_lo <= yc < y_hi); the cells between the 1st and 2nd, 3rd and 4th, ... are inside.
    int m = 0;
    for (const EdgeSpan& e : edges_) {
      if (!(e.y_lo <= yc && yc < e.y_hi)) continue;
      const double x = e.x_lo + (yc - e.y_lo) * e.slope;
      if (m == 64) break;  // a polygon with more crossings of one row is drawn in part
      int j = m++;
      for (; j > 0 && xs[j - 1] > x; --j) xs[j] = xs[j - 1];  // insertion sort
      xs[j] = x;
    }
    for (int c = 0; c + 1 < m; c += 2) {
      // Columns whose centre lies strictly between the two crossings.
      const double j0 = std::clamp(std::floor((xs[c] + half) / res - 0.5) + 1.0, 0.0, 1.0 * n);
      const double j1 = std::clamp(std::ceil((xs[c + 1] + half) / res - 0.5) - 1.0, -1.0, n - 1.0);
      if (j0 <= j1)
        std::memset(out + i * n + static_cast<int>(j0), code,
                    static_cast<std::size_t>(j1 - j0 + 1.0));
    }
  }
}

void GridBuilder::paint_returns(const Vec2& center, double heading, const float* ranges,
                                const std::int16_t* static_ids, std::uint8_t code,
                                std::uint8_t* out) const {
  if (!center.allFinite() || !std::isfinite(heading)) return;
  constexpr float kBehindSurface = 1e-3f;  // [m]
  const int n = grid_.size;
  // Single precision, four beams per instruction: a cell is 0.1 m, a rounding 1e-6 m.
  const float inv_res = static_cast<float>(1.0 / grid_.resolution);
  const float half = static_cast<float>(0.5 * n * grid_.resolution), size = static_cast<float>(n);
  const float rmin = static_cast<float>(laser_.range_min);
  const float reach = static_cast<float>(std::min(grid_.fov_radius, laser_.range_max));
  // The sensor axes in the grid frame: the robot's own in a heading-aligned grid.
  const double rel = grid_.heading_aligned ? 0.0 : heading;
  const float ch = static_cast<float>(std::cos(rel)), sh = static_cast<float>(std::sin(rel));
  // Locals: the byte stores below may alias any member, which the loop would reload.
  const int nb = laser_.num_beams;
  const float* cs = beam_cos_.data();
  const float* sn = beam_sin_.data();
  // In chunks: first every beam's cell (-1: none), a loop without branches that the compiler
  // vectorises, then the stores.
  constexpr int kChunk = 256;
  std::int32_t cell[kChunk];
  for (int c0 = 0; c0 < nb; c0 += kChunk) {
    const int c1 = std::min(nb, c0 + kChunk);
    for (int k = c0; k < c1; ++k) {
      const float r = ranges[k];
      const float d = r + kBehindSurface;
      // Cell coordinates from the window's corner; truncation is floor for the ones inside.
      const float x = (d * (ch * cs[k] - sh * sn[k]) + half) * inv_res;
      const float y = (d * (sh * cs[k] + ch * sn[k]) + half) * inv_res;
      // & not &&: no branches; NaN fails every comparison.
      const bool paint = (static_ids[k] >= 0) & (r >= rmin) & (r < reach) & (x >= 0.0f) &
                         (x < size) & (y >= 0.0f) & (y < size);
      const std::int32_t at = static_cast<std::int32_t>(paint ? y : 0.0f) * n +
                              static_cast<std::int32_t>(paint ? x : 0.0f);
      cell[k - c0] = paint ? at : -1;
    }
    // Stores without branches: a beam that paints nothing writes a scratch byte.
    std::uint8_t sink = 0;
    for (int k = 0; k < c1 - c0; ++k) *(cell[k] >= 0 ? out + cell[k] : &sink) = code;
  }
}

void GridBuilder::ground_truth(const Vec2& center, double heading, const Circle* disks,
                               int num_disks, std::uint8_t* out) const {
  std::memset(out, kFree, grid_.num_cells());
  for (int h = 0; h < num_disks; ++h) paint_disk(center, heading, disks[h], kOccupied, out);
}

void GridBuilder::observation_from_scan(const Vec2& center, double heading, const float* ranges,
                                        const Circle* detections, int num_detections,
                                        std::uint8_t* out) const {
  if (!center.allFinite() || !std::isfinite(heading)) {  // no pose: nothing is known
    std::memset(out, kUnknown, grid_.num_cells());
    return;
  }
  update_beams(heading);
  // Start from "everything in the field of view is free", then take back, beam by beam, the
  // cells a beam did not see. Only beams that stop short of fov_radius cost anything.
  std::memcpy(out, free_template_.data(), free_template_.size());
  const int nb = laser_.num_beams;
  const float rmin = static_cast<float>(laser_.range_min);
  const float rmax = static_cast<float>(laser_.range_max);
  const float horizon = static_cast<float>(grid_.fov_radius);
  const std::int32_t* start = beam_start_.data();
  const CellRef* cells = cells_by_beam_.data();
  const float inf = std::numeric_limits<float>::infinity();
  const bool inf_sees_all = rmax >= horizon;
  // Pass 1 (vectorisable): which beams see their whole sector up to fov_radius.
  done_.resize(nb);
  std::uint8_t* done = done_.data();
  for (int k = 0; k < nb; ++k) {
    const float r = ranges[k];
    done[k] = static_cast<std::uint8_t>((r >= horizon) & (r >= rmin) &
                                        ((r <= rmax) | ((r == inf) & inf_sees_all)));
  }
  // Pass 2: take back the cells of the other beams that they did not see (eight beams are
  // skipped at once when all of them are done).
  constexpr std::uint64_t kAllDone = 0x0101010101010101ULL;
  for (int k = 0; k < nb; ++k) {
    if ((k & 7) == 0 && k + 8 <= nb) {
      std::uint64_t eight;
      std::memcpy(&eight, done + k, 8);
      if (eight == kAllDone) {
        k += 7;
        continue;
      }
    }
    if (done[k]) continue;
    const float r = ranges[k];
    // REP-117: a valid reading sees up to r; +inf sees up to range_max inclusive; NaN, -inf and
    // readings outside [range_min, range_max] see nothing.
    const bool valid = r >= rmin && r <= rmax;  // false for NaN
    const bool to_max = r == inf;
    const std::int32_t end = start[k + 1];  // a local: the byte stores may alias start[]
    // Every cell of the sector is free in the template: writing free or unknown without a
    // branch gives the same grid (no mispredicted branch per cell).
    static_assert(kFree == 0 && kUnknown == 1, "the store below writes !seen");
    for (std::int32_t c = start[k]; c < end; ++c) {
      const float d = cells[c].dist;
      const bool seen = valid ? d < r : (to_max && d <= rmax);
      out[cells[c].index] = static_cast<std::uint8_t>(!seen);
    }
  }
  for (int h = 0; h < num_detections; ++h)
    paint_disk(center, heading, detections[h], kOccupied, out);
}

void GridBuilder::observation_analytic(const Vec2& center, double heading, const Circle* disks,
                                       int num_disks, std::uint8_t* out,
                                       std::uint8_t* detected) const {
  std::memset(out, kUnknown, grid_.num_cells());
  if (!center.allFinite() || !std::isfinite(heading)) {  // no pose: nothing is known
    if (detected) std::fill(detected, detected + num_disks, std::uint8_t{0});
    return;
  }
  update_beams(heading);
  thread_local std::vector<double> cx, cy, r2;
  cx.resize(num_disks);
  cy.resize(num_disks);
  r2.resize(num_disks);
  for (int h = 0; h < num_disks; ++h) {
    const Vec2 c = to_grid_frame(center, heading, disks[h].center);
    cx[h] = c.x();
    cy[h] = c.y();
    r2[h] = disks[h].radius > 0.0 ? disks[h].radius * disks[h].radius : 0.0;
  }
  thread_local std::vector<std::uint8_t> seen_by;
  seen_by.assign(num_disks, 0);
  for (std::size_t c = 0; c < fov_cells_.size(); ++c) {
    if (beam_of_cell_[c] < 0) continue;  // outside the angular field of view
    const double qx = fov_cells_[c].x, qy = fov_cells_[c].y;
    int blockers = 0, last = -1;
    for (int h = 0; h < num_disks; ++h) {
      if (segment_hits_disk(qx, qy, cx[h], cy[h], r2[h])) {
        ++blockers;
        last = h;
      }
    }
    if (blockers == 0) {
      out[fov_cells_[c].index] = kFree;
    } else if (blockers == 1) {
      // The only disk on the way: if the cell lies inside it, that person is seen here.
      const double dx = qx - cx[last], dy = qy - cy[last];
      if (dx * dx + dy * dy < r2[last]) seen_by[last] = 1;
    }
  }
  for (int h = 0; h < num_disks; ++h) {
    if (detected) detected[h] = seen_by[h];
    if (seen_by[h]) paint_disk(center, heading, disks[h], kOccupied, out);
  }
}

}  // namespace pas
