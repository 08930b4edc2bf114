// ORCA solver with RVO2 2.0.x semantics; see pas/orca.h for the contract.
//
// Bit-exactness with RVO2 rests on doing the same floating-point operations in the same order:
// every expression below keeps RVO2's operand order (including scalar products such as
// (radius * inv_time_horizon_obst) * unit_w and the reciprocal in Vector2::operator/). Reorder
// nothing without re-running the golden test.
#include "pas/orca.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace pas::orca {
namespace {

// Tolerance of the parallel-line and obstacle-side tests (RVO_EPSILON).
template <class Real>
constexpr Real kEpsilon = Real(0.00001);
// Largest agent kd-tree leaf.
constexpr std::size_t kMaxLeafSize = 10;
// Agent indices inside the solver: 32 bits keep the neighbour lists and kd-tree compact.
using Index = std::uint32_t;

template <class Real>
constexpr Real sqr(Real a) {
  return a * a;
}

// > 0 when c lies to the left of the directed line a -> b.
template <class Real>
constexpr Real left_of(const Vector2<Real>& a, const Vector2<Real>& b, const Vector2<Real>& c) {
  return det(a - c, b - a);
}

// Squared distance from point c to the segment a-b.
template <class Real>
Real dist_sq_point_segment(const Vector2<Real>& a, const Vector2<Real>& b,
                           const Vector2<Real>& c) {
  const Real r = ((c - a) * (b - a)) / abs_sq(b - a);
  if (r < Real(0)) return abs_sq(c - a);
  if (r > Real(1)) return abs_sq(c - b);
  return abs_sq(c - (a + r * (b - a)));
}

template <class Real>
bool is_finite(const Vector2<Real>& v) {
  return std::isfinite(v.x) && std::isfinite(v.y);
}

template <class Real>
bool is_finite(const Line<Real>& line) {
  return is_finite(line.point) && is_finite(line.direction);
}

template <class Real>
std::string to_text(Real v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

template <class Real>
std::string to_text(const Vector2<Real>& v) {
  return "(" + to_text(v.x) + ", " + to_text(v.y) + ")";
}

template <class Real>
void require_positive(const char* name, Real value) {
  if (!std::isfinite(value)) {
    throw std::invalid_argument(std::string(name) + " must be finite, got " + to_text(value));
  }
  if (!(value > Real(0))) {
    throw std::invalid_argument(std::string(name) + " must be > 0, got " + to_text(value));
  }
}

template <class Real>
void require_non_negative(const char* name, Real value) {
  if (!std::isfinite(value)) {
    throw std::invalid_argument(std::string(name) + " must be finite, got " + to_text(value));
  }
  if (!(value >= Real(0))) {
    throw std::invalid_argument(std::string(name) + " must be >= 0, got " + to_text(value));
  }
}

template <class Real>
void require_finite(const char* name, const Vector2<Real>& v) {
  if (!is_finite(v)) {
    throw std::invalid_argument(std::string(name) + " must be finite, got " + to_text(v));
  }
}

template <class Real>
void require_valid(const AgentParams<Real>& p) {
  require_non_negative("neighbor_dist", p.neighbor_dist);
  require_positive("time_horizon", p.time_horizon);
  require_positive("time_horizon_obst", p.time_horizon_obst);
  require_non_negative("radius", p.radius);
  require_non_negative("max_speed", p.max_speed);
  if (!(p.responsibility >= Real(0) && p.responsibility <= Real(1))) {
    throw std::invalid_argument("responsibility must be in [0, 1], got " +
                                to_text(p.responsibility));
  }
}

// Solves the 1D linear program on line `line_no` subject to lines [0, line_no) and the speed
// circle of `radius`. Returns false when infeasible; `result` is then unchanged.
template <class Real>
bool linear_program1(const std::vector<Line<Real>>& lines, std::size_t line_no, Real radius,
                     const Vector2<Real>& opt_velocity, bool direction_opt,
                     Vector2<Real>& result) {
  const Line<Real>& line = lines[line_no];
  const Real dot_product = line.point * line.direction;
  const Real discriminant = sqr(dot_product) + sqr(radius) - abs_sq(line.point);
  if (discriminant < Real(0)) {
    // The speed circle fully invalidates this line.
    return false;
  }
  const Real sqrt_discriminant = std::sqrt(discriminant);
  Real t_left = -dot_product - sqrt_discriminant;
  Real t_right = -dot_product + sqrt_discriminant;

  for (std::size_t i = 0; i < line_no; ++i) {
    const Real denominator = det(line.direction, lines[i].direction);
    const Real numerator = det(lines[i].direction, line.point - lines[i].point);
    if (std::abs(denominator) <= kEpsilon<Real>) {
      // (Almost) parallel lines.
      if (numerator < Real(0)) return false;
      continue;
    }
    const Real t = numerator / denominator;
    if (denominator >= Real(0)) {
      // Line i bounds this line on the right.
      t_right = std::min(t_right, t);
    } else {
      // Line i bounds this line on the left.
      t_left = std::max(t_left, t);
    }
    if (t_left > t_right) return false;
  }

  if (direction_opt) {
    // Extreme point in the preferred direction.
    if (opt_velocity * line.direction > Real(0)) {
      result = line.point + t_right * line.direction;
    } else {
      result = line.point + t_left * line.direction;
    }
  } else {
    // Point of the feasible interval closest to opt_velocity.
    const Real t = line.direction * (opt_velocity - line.point);
    if (t < t_left) {
      result = line.point + t_left * line.direction;
    } else if (t > t_right) {
      result = line.point + t_right * line.direction;
    } else {
      result = line.point + t * line.direction;
    }
  }
  return true;
}

// Incremental 2D linear program: the velocity within `radius` closest to opt_velocity (or the
// extreme one in direction opt_velocity, a unit vector, when direction_opt) that satisfies all
// lines. Returns lines.size() on success, else the index of the first line that failed (result
// then satisfies the lines before it).
template <class Real>
std::size_t linear_program2(const std::vector<Line<Real>>& lines, Real radius,
                            const Vector2<Real>& opt_velocity, bool direction_opt,
                            Vector2<Real>& result) {
  if (direction_opt) {
    result = opt_velocity * radius;
  } else if (abs_sq(opt_velocity) > sqr(radius)) {
    // Preferred velocity outside the speed circle.
    result = normalize(opt_velocity) * radius;
  } else {
    result = opt_velocity;
  }

  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (det(lines[i].direction, lines[i].point - result) > Real(0)) {
      // result violates line i: move it onto line i.
      const Vector2<Real> temp_result = result;
      if (!linear_program1(lines, i, radius, opt_velocity, direction_opt, result)) {
        result = temp_result;
        return i;
      }
    }
  }
  return lines.size();
}

}  // namespace

template <class Real>
struct Simulator<Real>::Agent {
  Index id = 0;
  Vec2 position;
  Vec2 velocity;
  Vec2 pref_velocity;
  Vec2 new_velocity;
  Params params;
  // (squared distance, agent index), nearest first.
  std::vector<std::pair<Real, Index>> agent_neighbors;
  // (squared distance, first vertex of the edge), nearest first.
  std::vector<std::pair<Real, std::size_t>> obstacle_neighbors;
  std::vector<Line<Real>> orca_lines;
};

// An obstacle vertex; it also stands for the edge from it to `next`.
template <class Real>
struct Simulator<Real>::Vertex {
  Vec2 point;
  Vec2 unit_dir;  // direction of the edge to `next`
  std::size_t next = 0;
  std::size_t prev = 0;
  bool convex = true;
};

template <class Real>
struct Simulator<Real>::AgentTreeNode {
  Index begin = 0;
  Index end = 0;
  Index left = 0;
  Index right = 0;
  Real max_x = Real(0);
  Real max_y = Real(0);
  Real min_x = Real(0);
  Real min_y = Real(0);
};

template <class Real>
struct Simulator<Real>::ObstacleTreeNode {
  std::size_t edge = 0;
  int left = -1;
  int right = -1;
};

// An agent in the kd-tree order, with a copy of its position for cache-friendly queries.
template <class Real>
struct Simulator<Real>::KdEntry {
  Vec2 position;
  Index id = 0;
};

template <class Real>
Simulator<Real>::Simulator(Real time_step, const Params& defaults)
    : time_step_(time_step), defaults_(defaults) {
  require_positive("time_step", time_step);
  require_valid(defaults);
}

template <class Real>
Simulator<Real>::~Simulator() = default;
template <class Real>
Simulator<Real>::Simulator(const Simulator&) = default;
template <class Real>
Simulator<Real>::Simulator(Simulator&&) noexcept = default;
template <class Real>
Simulator<Real>& Simulator<Real>::operator=(const Simulator&) = default;
template <class Real>
Simulator<Real>& Simulator<Real>::operator=(Simulator&&) noexcept = default;

template <class Real>
void Simulator<Real>::check_agent(std::size_t agent) const {
  if (agent >= num_agents_) {
    throw std::out_of_range("agent index " + std::to_string(agent) +
                            " out of range, num_agents is " + std::to_string(num_agents_));
  }
}

template <class Real>
std::size_t Simulator<Real>::add_agent(Vec2 position) {
  return add_agent(position, defaults_, Vec2());
}

template <class Real>
std::size_t Simulator<Real>::add_agent(Vec2 position, const Params& params, Vec2 velocity) {
  require_finite("position", position);
  require_finite("velocity", velocity);
  require_valid(params);
  if (num_agents_ >= std::numeric_limits<Index>::max()) {
    throw std::length_error("add_agent: too many agents");
  }
  if (num_agents_ == agents_.size()) agents_.emplace_back();
  Agent& agent = agents_[num_agents_];
  agent.id = static_cast<Index>(num_agents_);
  agent.position = position;
  agent.velocity = velocity;
  agent.pref_velocity = Vec2();
  agent.new_velocity = Vec2();
  agent.params = params;
  agent.agent_neighbors.clear();
  agent.obstacle_neighbors.clear();
  agent.orca_lines.clear();
  return num_agents_++;
}

template <class Real>
void Simulator<Real>::clear_agents() {
  num_agents_ = 0;
  kd_agents_.clear();
}

template <class Real>
std::size_t Simulator<Real>::add_obstacle(const std::vector<Vec2>& vertices) {
  if (obstacles_processed_) {
    throw std::invalid_argument("add_obstacle: obstacles must be added before process_obstacles()");
  }
  if (vertices.size() < 2) {
    throw std::invalid_argument("vertices must hold at least 2 points, got " +
                                std::to_string(vertices.size()));
  }
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    if (!is_finite(vertices[i])) {
      throw std::invalid_argument("vertices[" + std::to_string(i) + "] must be finite, got " +
                                  to_text(vertices[i]));
    }
  }
  // Drop zero-length edges (their direction is undefined).
  std::vector<Vec2> kept;
  kept.reserve(vertices.size());
  for (const Vec2& v : vertices) {
    if (kept.empty() || abs_sq(v - kept.back()) > Real(0)) kept.push_back(v);
  }
  while (kept.size() > 1 && !(abs_sq(kept.front() - kept.back()) > Real(0))) kept.pop_back();
  if (kept.size() < 2) {
    throw std::invalid_argument("vertices must hold at least 2 distinct points");
  }

  const std::size_t first = vertices_.size();
  const std::size_t n = kept.size();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t i_next = (i == n - 1 ? 0 : i + 1);
    const std::size_t i_prev = (i == 0 ? n - 1 : i - 1);
    Vertex v;
    v.point = kept[i];
    v.next = first + i_next;
    v.prev = first + i_prev;
    v.unit_dir = normalize(kept[i_next] - kept[i]);
    // A segment (2 vertices) is convex at both ends.
    v.convex = (n == 2) || left_of(kept[i_prev], kept[i], kept[i_next]) >= Real(0);
    vertices_.push_back(v);
  }
  return first;
}

template <class Real>
void Simulator<Real>::process_obstacles() {
  if (obstacles_processed_) return;
  obstacles_processed_ = true;
  obstacle_tree_.clear();
  std::vector<std::size_t> edges(vertices_.size());
  for (std::size_t i = 0; i < edges.size(); ++i) edges[i] = i;
  obstacle_root_ = build_obstacle_tree_recursive(edges);
}

template <class Real>
void Simulator<Real>::clear_obstacles() {
  vertices_.clear();
  obstacle_tree_.clear();
  obstacle_root_ = -1;
  obstacles_processed_ = false;
  for (std::size_t i = 0; i < num_agents_; ++i) agents_[i].obstacle_neighbors.clear();
}

template <class Real>
int Simulator<Real>::build_obstacle_tree_recursive(const std::vector<std::size_t>& edges) {
  if (edges.empty()) return -1;

  // Choose the splitting edge that best balances the two sides (ties: first such edge).
  using SizePair = std::pair<std::size_t, std::size_t>;
  const auto balance = [](std::size_t a, std::size_t b) {
    return SizePair(std::max(a, b), std::min(a, b));
  };
  std::size_t optimal_split = 0;
  std::size_t min_left = edges.size();
  std::size_t min_right = edges.size();
  for (std::size_t i = 0; i < edges.size(); ++i) {
    std::size_t left_size = 0;
    std::size_t right_size = 0;
    const Vec2 i1 = vertices_[edges[i]].point;
    const Vec2 i2 = vertices_[vertices_[edges[i]].next].point;
    for (std::size_t j = 0; j < edges.size(); ++j) {
      if (i == j) continue;
      const Real j1_left = left_of(i1, i2, vertices_[edges[j]].point);
      const Real j2_left = left_of(i1, i2, vertices_[vertices_[edges[j]].next].point);
      if (j1_left >= -kEpsilon<Real> && j2_left >= -kEpsilon<Real>) {
        ++left_size;
      } else if (j1_left <= kEpsilon<Real> && j2_left <= kEpsilon<Real>) {
        ++right_size;
      } else {
        ++left_size;
        ++right_size;
      }
      if (balance(left_size, right_size) >= balance(min_left, min_right)) break;
    }
    if (balance(left_size, right_size) < balance(min_left, min_right)) {
      min_left = left_size;
      min_right = right_size;
      optimal_split = i;
    }
  }

  // Distribute the other edges; an edge crossing the splitting line is cut in two.
  std::vector<std::size_t> left_edges;
  std::vector<std::size_t> right_edges;
  left_edges.reserve(min_left);
  right_edges.reserve(min_right);
  const std::size_t split_edge = edges[optimal_split];
  const Vec2 i1 = vertices_[split_edge].point;
  const Vec2 i2 = vertices_[vertices_[split_edge].next].point;
  for (std::size_t j = 0; j < edges.size(); ++j) {
    if (j == optimal_split) continue;
    const std::size_t j1 = edges[j];
    const std::size_t j2 = vertices_[j1].next;
    const Real j1_left = left_of(i1, i2, vertices_[j1].point);
    const Real j2_left = left_of(i1, i2, vertices_[j2].point);
    if (j1_left >= -kEpsilon<Real> && j2_left >= -kEpsilon<Real>) {
      left_edges.push_back(j1);
    } else if (j1_left <= kEpsilon<Real> && j2_left <= kEpsilon<Real>) {
      right_edges.push_back(j1);
    } else {
      const Vec2 p1 = vertices_[j1].point;
      const Vec2 p2 = vertices_[j2].point;
      const Real denominator = det(i2 - i1, p1 - p2);
      // The sides differ by more than 2 epsilon, so the edges are not parallel; the guard only
      // keeps a pathological input finite.
      const Real t = denominator != Real(0) ? det(i2 - i1, p1 - i1) / denominator : Real(0.5);
      Vertex split;
      split.point = p1 + t * (p2 - p1);
      split.prev = j1;
      split.next = j2;
      split.convex = true;
      split.unit_dir = vertices_[j1].unit_dir;
      const std::size_t split_id = vertices_.size();
      vertices_.push_back(split);
      vertices_[j1].next = split_id;
      vertices_[j2].prev = split_id;
      if (j1_left > Real(0)) {
        left_edges.push_back(j1);
        right_edges.push_back(split_id);
      } else {
        right_edges.push_back(j1);
        left_edges.push_back(split_id);
      }
    }
  }

  const int node = static_cast<int>(obstacle_tree_.size());
  obstacle_tree_.push_back(ObstacleTreeNode{split_edge, -1, -1});
  const int left = build_obstacle_tree_recursive(left_edges);
  const int right = build_obstacle_tree_recursive(right_edges);
  obstacle_tree_[node].left = left;
  obstacle_tree_[node].right = right;
  return node;
}

template <class Real>
void Simulator<Real>::build_agent_tree() {
  if (kd_agents_.size() < num_agents_) {
    // New agents join at the end; the others keep last step's order (it decides tie orders).
    for (std::size_t i = kd_agents_.size(); i < num_agents_; ++i) {
      kd_agents_.push_back(KdEntry{Vec2(), static_cast<Index>(i)});
    }
    agent_tree_.resize(2 * num_agents_ - 1);
  }
  for (KdEntry& entry : kd_agents_) entry.position = agents_[entry.id].position;
  if (num_agents_ > 0) build_agent_tree_recursive(0, num_agents_, 0);
}

template <class Real>
void Simulator<Real>::build_agent_tree_recursive(std::size_t begin, std::size_t end,
                                                 std::size_t node) {
  AgentTreeNode& n = agent_tree_[node];
  n.begin = static_cast<Index>(begin);
  n.end = static_cast<Index>(end);
  n.min_x = n.max_x = kd_agents_[begin].position.x;
  n.min_y = n.max_y = kd_agents_[begin].position.y;
  for (std::size_t i = begin + 1; i < end; ++i) {
    const Vec2& p = kd_agents_[i].position;
    n.max_x = std::max(n.max_x, p.x);
    n.min_x = std::min(n.min_x, p.x);
    n.max_y = std::max(n.max_y, p.y);
    n.min_y = std::min(n.min_y, p.y);
  }
  if (end - begin <= kMaxLeafSize) return;

  // Split the wider extent at its middle.
  const bool vertical = (n.max_x - n.min_x > n.max_y - n.min_y);
  const Real split = vertical ? Real(0.5) * (n.max_x + n.min_x) : Real(0.5) * (n.max_y + n.min_y);
  const auto coord = [vertical](const KdEntry& e) {
    return vertical ? e.position.x : e.position.y;
  };
  std::size_t left = begin;
  std::size_t right = end;
  while (left < right) {
    while (left < right && coord(kd_agents_[left]) < split) ++left;
    while (right > left && coord(kd_agents_[right - 1]) >= split) --right;
    if (left < right) {
      std::swap(kd_agents_[left], kd_agents_[right - 1]);
      ++left;
      --right;
    }
  }
  if (left == begin) {
    // All on one side: split off one agent.
    ++left;
    ++right;
  }
  n.left = static_cast<Index>(node + 1);
  n.right = static_cast<Index>(node + 2 * (left - begin));
  const std::size_t left_node = n.left;
  const std::size_t right_node = n.right;
  build_agent_tree_recursive(begin, left, left_node);
  build_agent_tree_recursive(left, end, right_node);
}

template <class Real>
void Simulator<Real>::insert_agent_neighbor(Agent& agent, const KdEntry& other,
                                            Real& range_sq) const {
  if (other.id == agent.id) return;
  const Real dist_sq = abs_sq(agent.position - other.position);
  if (!(dist_sq < range_sq)) return;
  auto& neighbors = agent.agent_neighbors;
  if (neighbors.size() < agent.params.max_neighbors) neighbors.emplace_back(dist_sq, other.id);
  // Insertion sort; equal distances keep the traversal order.
  std::size_t i = neighbors.size() - 1;
  while (i != 0 && dist_sq < neighbors[i - 1].first) {
    neighbors[i] = neighbors[i - 1];
    --i;
  }
  neighbors[i] = {dist_sq, other.id};
  // Full: only closer agents can still enter.
  if (neighbors.size() == agent.params.max_neighbors) range_sq = neighbors.back().first;
}

template <class Real>
void Simulator<Real>::query_agent_tree(Agent& agent, Real& range_sq, std::size_t node) const {
  const AgentTreeNode& n = agent_tree_[node];
  if (n.end - n.begin <= kMaxLeafSize) {
    for (std::size_t i = n.begin; i < n.end; ++i) {
      insert_agent_neighbor(agent, kd_agents_[i], range_sq);
    }
    return;
  }
  const Vec2& p = agent.position;
  const auto box_dist_sq = [&p](const AgentTreeNode& b) {
    return sqr(std::max(Real(0), b.min_x - p.x)) + sqr(std::max(Real(0), p.x - b.max_x)) +
           sqr(std::max(Real(0), b.min_y - p.y)) + sqr(std::max(Real(0), p.y - b.max_y));
  };
  const Real dist_sq_left = box_dist_sq(agent_tree_[n.left]);
  const Real dist_sq_right = box_dist_sq(agent_tree_[n.right]);
  // Nearer child first; range_sq may shrink in between.
  if (dist_sq_left < dist_sq_right) {
    if (dist_sq_left < range_sq) {
      query_agent_tree(agent, range_sq, n.left);
      if (dist_sq_right < range_sq) query_agent_tree(agent, range_sq, n.right);
    }
  } else {
    if (dist_sq_right < range_sq) {
      query_agent_tree(agent, range_sq, n.right);
      if (dist_sq_left < range_sq) query_agent_tree(agent, range_sq, n.left);
    }
  }
}

template <class Real>
void Simulator<Real>::insert_obstacle_neighbor(Agent& agent, std::size_t edge,
                                               Real range_sq) const {
  const Vertex& v1 = vertices_[edge];
  const Vertex& v2 = vertices_[v1.next];
  const Real dist_sq = dist_sq_point_segment(v1.point, v2.point, agent.position);
  if (!(dist_sq < range_sq)) return;
  auto& neighbors = agent.obstacle_neighbors;
  neighbors.emplace_back(dist_sq, edge);
  std::size_t i = neighbors.size() - 1;
  while (i != 0 && dist_sq < neighbors[i - 1].first) {
    neighbors[i] = neighbors[i - 1];
    --i;
  }
  neighbors[i] = {dist_sq, edge};
}

template <class Real>
void Simulator<Real>::query_obstacle_tree(Agent& agent, Real range_sq, int node) const {
  if (node < 0) return;
  const ObstacleTreeNode& n = obstacle_tree_[node];
  const Vertex& v1 = vertices_[n.edge];
  const Vertex& v2 = vertices_[v1.next];
  const Real agent_left_of_line = left_of(v1.point, v2.point, agent.position);
  query_obstacle_tree(agent, range_sq, agent_left_of_line >= Real(0) ? n.left : n.right);
  const Real dist_sq_line = sqr(agent_left_of_line) / abs_sq(v2.point - v1.point);
  if (dist_sq_line < range_sq) {
    // The edge is seen only from its right (outer) side.
    if (agent_left_of_line < Real(0)) insert_obstacle_neighbor(agent, n.edge, range_sq);
    // The other side may hold edges within range too.
    query_obstacle_tree(agent, range_sq, agent_left_of_line >= Real(0) ? n.right : n.left);
  }
}

template <class Real>
void Simulator<Real>::compute_neighbors(Agent& agent) const {
  const Params& p = agent.params;
  agent.obstacle_neighbors.clear();
  const Real obstacle_range_sq = sqr(p.time_horizon_obst * p.max_speed + p.radius);
  query_obstacle_tree(agent, obstacle_range_sq, obstacle_root_);

  agent.agent_neighbors.clear();
  if (p.max_neighbors > 0 && num_agents_ > 0) {
    Real range_sq = sqr(p.neighbor_dist);
    query_agent_tree(agent, range_sq, 0);
  }
}

template <class Real>
void Simulator<Real>::add_obstacle_lines(const Agent& agent, std::vector<Line<Real>>& lines) const {
  const Real radius = agent.params.radius;
  const Vec2& position = agent.position;
  const Vec2& velocity = agent.velocity;
  const Real inv_time_horizon_obst = Real(1) / agent.params.time_horizon_obst;
  const Real infinity = std::numeric_limits<Real>::infinity();
  // Skips the lines that degenerate geometry (an agent on a vertex) makes non-finite.
  const auto push = [&lines](const Line<Real>& line) {
    if (is_finite(line)) lines.push_back(line);
  };

  for (const auto& neighbor : agent.obstacle_neighbors) {
    const Vertex* obstacle1 = &vertices_[neighbor.second];
    const Vertex* obstacle2 = &vertices_[obstacle1->next];
    const Vec2 relative_position1 = obstacle1->point - position;
    const Vec2 relative_position2 = obstacle2->point - position;

    // Skip an edge whose velocity obstacle earlier lines already cover.
    bool already_covered = false;
    for (const Line<Real>& line : lines) {
      if (det(inv_time_horizon_obst * relative_position1 - line.point, line.direction) -
                  inv_time_horizon_obst * radius >= -kEpsilon<Real> &&
          det(inv_time_horizon_obst * relative_position2 - line.point, line.direction) -
                  inv_time_horizon_obst * radius >= -kEpsilon<Real>) {
        already_covered = true;
        break;
      }
    }
    if (already_covered) continue;

    const Real dist_sq1 = abs_sq(relative_position1);
    const Real dist_sq2 = abs_sq(relative_position2);
    const Real radius_sq = sqr(radius);
    const Vec2 obstacle_vector = obstacle2->point - obstacle1->point;
    const Real s = (-relative_position1 * obstacle_vector) / abs_sq(obstacle_vector);
    const Real dist_sq_line = abs_sq(-relative_position1 - s * obstacle_vector);

    Line<Real> line;
    if (s < Real(0) && dist_sq1 <= radius_sq) {
      // Collision with the left vertex; ignored if non-convex.
      if (obstacle1->convex) {
        line.point = Vec2();
        line.direction = normalize(Vec2(-relative_position1.y, relative_position1.x));
        push(line);
      }
      continue;
    }
    if (s > Real(1) && dist_sq2 <= radius_sq) {
      // Collision with the right vertex; ignored if non-convex or if the next edge handles it.
      if (obstacle2->convex && det(relative_position2, obstacle2->unit_dir) >= Real(0)) {
        line.point = Vec2();
        line.direction = normalize(Vec2(-relative_position2.y, relative_position2.x));
        push(line);
      }
      continue;
    }
    if (s >= Real(0) && s < Real(1) && dist_sq_line <= radius_sq) {
      // Collision with the edge.
      line.point = Vec2();
      line.direction = -obstacle1->unit_dir;
      push(line);
      continue;
    }

    // No collision: compute the legs. Seen obliquely, both legs can come from one vertex; at a
    // non-convex vertex a leg extends the cut-off line.
    Vec2 left_leg_direction;
    Vec2 right_leg_direction;
    if (s < Real(0) && dist_sq_line <= radius_sq) {
      // Seen obliquely: the left vertex defines the velocity obstacle.
      if (!obstacle1->convex) continue;
      obstacle2 = obstacle1;
      const Real leg1 = std::sqrt(dist_sq1 - radius_sq);
      left_leg_direction =
          Vec2(relative_position1.x * leg1 - relative_position1.y * radius,
               relative_position1.x * radius + relative_position1.y * leg1) / dist_sq1;
      right_leg_direction =
          Vec2(relative_position1.x * leg1 + relative_position1.y * radius,
               -relative_position1.x * radius + relative_position1.y * leg1) / dist_sq1;
    } else if (s > Real(1) && dist_sq_line <= radius_sq) {
      // Seen obliquely: the right vertex defines the velocity obstacle.
      if (!obstacle2->convex) continue;
      obstacle1 = obstacle2;
      const Real leg2 = std::sqrt(dist_sq2 - radius_sq);
      left_leg_direction =
          Vec2(relative_position2.x * leg2 - relative_position2.y * radius,
               relative_position2.x * radius + relative_position2.y * leg2) / dist_sq2;
      right_leg_direction =
          Vec2(relative_position2.x * leg2 + relative_position2.y * radius,
               -relative_position2.x * radius + relative_position2.y * leg2) / dist_sq2;
    } else {
      // Usual situation.
      if (obstacle1->convex) {
        const Real leg1 = std::sqrt(dist_sq1 - radius_sq);
        left_leg_direction =
            Vec2(relative_position1.x * leg1 - relative_position1.y * radius,
                 relative_position1.x * radius + relative_position1.y * leg1) / dist_sq1;
      } else {
        // Non-convex left vertex: the left leg extends the cut-off line.
        left_leg_direction = -obstacle1->unit_dir;
      }
      if (obstacle2->convex) {
        const Real leg2 = std::sqrt(dist_sq2 - radius_sq);
        right_leg_direction =
            Vec2(relative_position2.x * leg2 + relative_position2.y * radius,
                 -relative_position2.x * radius + relative_position2.y * leg2) / dist_sq2;
      } else {
        // Non-convex right vertex: the right leg extends the cut-off line.
        right_leg_direction = obstacle1->unit_dir;
      }
    }

    // A leg of a convex vertex must not point into the neighbouring edge; use that edge's
    // cut-off line instead ("foreign" leg: a velocity projected on it adds no constraint).
    const Vertex* const left_neighbor = &vertices_[obstacle1->prev];
    bool is_left_leg_foreign = false;
    bool is_right_leg_foreign = false;
    if (obstacle1->convex && det(left_leg_direction, -left_neighbor->unit_dir) >= Real(0)) {
      left_leg_direction = -left_neighbor->unit_dir;
      is_left_leg_foreign = true;
    }
    if (obstacle2->convex && det(right_leg_direction, obstacle2->unit_dir) <= Real(0)) {
      right_leg_direction = obstacle2->unit_dir;
      is_right_leg_foreign = true;
    }

    // Cut-off centres.
    const Vec2 left_cutoff = inv_time_horizon_obst * (obstacle1->point - position);
    const Vec2 right_cutoff = inv_time_horizon_obst * (obstacle2->point - position);
    const Vec2 cutoff_vector = right_cutoff - left_cutoff;
    const bool single_vertex = (obstacle1 == obstacle2);

    // Project the current velocity onto the velocity obstacle: first the cut-off circles.
    const Real t = single_vertex
                       ? Real(0.5)
                       : ((velocity - left_cutoff) * cutoff_vector) / abs_sq(cutoff_vector);
    const Real t_left = (velocity - left_cutoff) * left_leg_direction;
    const Real t_right = (velocity - right_cutoff) * right_leg_direction;
    const Real radius_over_horizon = radius * inv_time_horizon_obst;

    if ((t < Real(0) && t_left < Real(0)) ||
        (single_vertex && t_left < Real(0) && t_right < Real(0))) {
      // Left cut-off circle.
      const Vec2 unit_w = normalize(velocity - left_cutoff);
      line.direction = Vec2(unit_w.y, -unit_w.x);
      line.point = left_cutoff + radius_over_horizon * unit_w;
      push(line);
      continue;
    }
    if (t > Real(1) && t_right < Real(0)) {
      // Right cut-off circle.
      const Vec2 unit_w = normalize(velocity - right_cutoff);
      line.direction = Vec2(unit_w.y, -unit_w.x);
      line.point = right_cutoff + radius_over_horizon * unit_w;
      push(line);
      continue;
    }

    // Otherwise the nearest of the left leg, the right leg and the cut-off line.
    const Real dist_sq_cutoff =
        (t < Real(0) || t > Real(1) || single_vertex)
            ? infinity
            : abs_sq(velocity - (left_cutoff + t * cutoff_vector));
    const Real dist_sq_left =
        t_left < Real(0) ? infinity
                         : abs_sq(velocity - (left_cutoff + t_left * left_leg_direction));
    const Real dist_sq_right =
        t_right < Real(0) ? infinity
                          : abs_sq(velocity - (right_cutoff + t_right * right_leg_direction));

    if (dist_sq_cutoff <= dist_sq_left && dist_sq_cutoff <= dist_sq_right) {
      // Cut-off line.
      line.direction = -obstacle1->unit_dir;
      line.point = left_cutoff +
                   radius_over_horizon * Vec2(-line.direction.y, line.direction.x);
      push(line);
    } else if (dist_sq_left <= dist_sq_right) {
      // Left leg.
      if (is_left_leg_foreign) continue;
      line.direction = left_leg_direction;
      line.point = left_cutoff +
                   radius_over_horizon * Vec2(-line.direction.y, line.direction.x);
      push(line);
    } else {
      // Right leg.
      if (is_right_leg_foreign) continue;
      line.direction = -right_leg_direction;
      line.point = right_cutoff +
                   radius_over_horizon * Vec2(-line.direction.y, line.direction.x);
      push(line);
    }
  }
}

template <class Real>
void Simulator<Real>::add_agent_lines(const Agent& agent, std::vector<Line<Real>>& lines) const {
  const Real inv_time_horizon = Real(1) / agent.params.time_horizon;
  const Real inv_time_step = Real(1) / time_step_;
  for (const auto& neighbor : agent.agent_neighbors) {
    const Agent& other = agents_[neighbor.second];
    const Vec2 relative_position = other.position - agent.position;
    const Vec2 relative_velocity = agent.velocity - other.velocity;
    const Real dist_sq = abs_sq(relative_position);
    const Real combined_radius = agent.params.radius + other.params.radius;
    const Real combined_radius_sq = sqr(combined_radius);
    // Direction used when w has zero length: opposite for the two agents of a pair.
    const Vec2 fallback_unit_w =
        agent.id < other.id ? Vec2(Real(1), Real(0)) : Vec2(Real(-1), Real(0));

    Line<Real> line;
    Vec2 u;
    if (dist_sq > combined_radius_sq) {
      // No collision. w: from the cut-off centre to the relative velocity.
      const Vec2 w = relative_velocity - inv_time_horizon * relative_position;
      const Real w_length_sq = abs_sq(w);
      const Real dot_product1 = w * relative_position;
      if (dot_product1 < Real(0) && sqr(dot_product1) > combined_radius_sq * w_length_sq) {
        // Project on the cut-off circle.
        const Real w_length = std::sqrt(w_length_sq);
        const Vec2 unit_w = w_length > Real(0) ? w / w_length : fallback_unit_w;
        line.direction = Vec2(unit_w.y, -unit_w.x);
        u = (combined_radius * inv_time_horizon - w_length) * unit_w;
      } else {
        // Project on the legs.
        const Real leg = std::sqrt(dist_sq - combined_radius_sq);
        if (det(relative_position, w) > Real(0)) {
          // Left leg.
          line.direction =
              Vec2(relative_position.x * leg - relative_position.y * combined_radius,
                   relative_position.x * combined_radius + relative_position.y * leg) / dist_sq;
        } else {
          // Right leg.
          line.direction =
              -Vec2(relative_position.x * leg + relative_position.y * combined_radius,
                    -relative_position.x * combined_radius + relative_position.y * leg) / dist_sq;
        }
        const Real dot_product2 = relative_velocity * line.direction;
        u = dot_product2 * line.direction - relative_velocity;
      }
    } else {
      // Collision: project on the cut-off circle of one time step.
      const Vec2 w = relative_velocity - inv_time_step * relative_position;
      const Real w_length = abs(w);
      // Coincident agents with equal velocities have w = 0: RVO2 divides by zero here.
      const Vec2 unit_w = w_length > Real(0) ? w / w_length : fallback_unit_w;
      line.direction = Vec2(unit_w.y, -unit_w.x);
      u = (combined_radius * inv_time_step - w_length) * unit_w;
    }
    // The agent takes its share of the avoidance (RVO2: half, each agent of the pair).
    line.point = agent.velocity + agent.params.responsibility * u;
    lines.push_back(line);
  }
}

template <class Real>
void Simulator<Real>::linear_program3(const std::vector<Line<Real>>& lines,
                                      std::size_t num_obst_lines, std::size_t begin_line,
                                      Real radius, Vec2& result) {
  // The 2D program failed: minimise the largest violation of the agent lines, keeping the
  // obstacle lines hard (a 3D program solved as a sequence of 2D ones).
  Real distance = Real(0);
  for (std::size_t i = begin_line; i < lines.size(); ++i) {
    if (det(lines[i].direction, lines[i].point - result) <= distance) continue;
    // result violates line i by more than the current distance.
    projected_lines_.assign(lines.begin(),
                            lines.begin() + static_cast<std::ptrdiff_t>(num_obst_lines));
    for (std::size_t j = num_obst_lines; j < i; ++j) {
      Line<Real> line;
      const Real determinant = det(lines[i].direction, lines[j].direction);
      if (std::abs(determinant) <= kEpsilon<Real>) {
        // Parallel lines.
        if (lines[i].direction * lines[j].direction > Real(0)) continue;  // same direction
        line.point = Real(0.5) * (lines[i].point + lines[j].point);
      } else {
        line.point = lines[i].point +
                     (det(lines[j].direction, lines[i].point - lines[j].point) / determinant) *
                         lines[i].direction;
      }
      line.direction = normalize(lines[j].direction - lines[i].direction);
      projected_lines_.push_back(line);
    }

    const Vec2 temp_result = result;
    if (linear_program2(projected_lines_, radius, Vec2(-lines[i].direction.y, lines[i].direction.x),
                        true, result) < projected_lines_.size()) {
      // Can only fail by rounding: the result is feasible by construction. Keep the old one.
      result = temp_result;
    }
    distance = det(lines[i].direction, lines[i].point - result);
  }
}

template <class Real>
void Simulator<Real>::compute_new_velocity(Agent& agent) {
  std::vector<Line<Real>>& lines = agent.orca_lines;
  lines.clear();
  add_obstacle_lines(agent, lines);
  const std::size_t num_obst_lines = lines.size();
  add_agent_lines(agent, lines);

  const std::size_t line_fail = linear_program2(lines, agent.params.max_speed,
                                                agent.pref_velocity, false, agent.new_velocity);
  if (line_fail < lines.size()) {
    linear_program3(lines, num_obst_lines, line_fail, agent.params.max_speed, agent.new_velocity);
  }
}

template <class Real>
void Simulator<Real>::do_step() {
  build_agent_tree();
  for (std::size_t i = 0; i < num_agents_; ++i) {
    compute_neighbors(agents_[i]);
    compute_new_velocity(agents_[i]);
  }
  for (std::size_t i = 0; i < num_agents_; ++i) {
    Agent& agent = agents_[i];
    agent.velocity = agent.new_velocity;
    agent.position += agent.velocity * time_step_;
  }
}

template <class Real>
void Simulator<Real>::set_time_step(Real time_step) {
  require_positive("time_step", time_step);
  time_step_ = time_step;
}

template <class Real>
void Simulator<Real>::set_agent_pref_velocity(std::size_t agent, Vec2 velocity) {
  check_agent(agent);
  require_finite("pref_velocity", velocity);
  agents_[agent].pref_velocity = velocity;
}

template <class Real>
void Simulator<Real>::set_agent_pref_velocities(const Real* xy, std::size_t count) {
  if (count != num_agents_) {
    throw std::invalid_argument("pref_velocities must hold num_agents = " +
                                std::to_string(num_agents_) + " rows, got " +
                                std::to_string(count));
  }
  for (std::size_t i = 0; i < count; ++i) {
    const Vec2 v(xy[2 * i], xy[2 * i + 1]);
    if (!is_finite(v)) {
      throw std::invalid_argument("pref_velocities[" + std::to_string(i) +
                                  "] must be finite, got " + to_text(v));
    }
  }
  for (std::size_t i = 0; i < count; ++i) agents_[i].pref_velocity = Vec2(xy[2 * i], xy[2 * i + 1]);
}

template <class Real>
void Simulator<Real>::set_agent_position(std::size_t agent, Vec2 position) {
  check_agent(agent);
  require_finite("position", position);
  agents_[agent].position = position;
}

template <class Real>
void Simulator<Real>::set_agent_velocity(std::size_t agent, Vec2 velocity) {
  check_agent(agent);
  require_finite("velocity", velocity);
  agents_[agent].velocity = velocity;
}

template <class Real>
void Simulator<Real>::set_agent_max_speed(std::size_t agent, Real max_speed) {
  check_agent(agent);
  require_non_negative("max_speed", max_speed);
  agents_[agent].params.max_speed = max_speed;
}

template <class Real>
void Simulator<Real>::set_agent_radius(std::size_t agent, Real radius) {
  check_agent(agent);
  require_non_negative("radius", radius);
  agents_[agent].params.radius = radius;
}

template <class Real>
std::size_t Simulator<Real>::num_obstacle_vertices() const {
  return vertices_.size();
}

template <class Real>
typename Simulator<Real>::Vec2 Simulator<Real>::agent_position(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].position;
}

template <class Real>
typename Simulator<Real>::Vec2 Simulator<Real>::agent_velocity(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].velocity;
}

template <class Real>
typename Simulator<Real>::Vec2 Simulator<Real>::agent_pref_velocity(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].pref_velocity;
}

template <class Real>
Real Simulator<Real>::agent_radius(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].params.radius;
}

template <class Real>
Real Simulator<Real>::agent_max_speed(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].params.max_speed;
}

template <class Real>
const AgentParams<Real>& Simulator<Real>::agent_params(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].params;
}

template <class Real>
void Simulator<Real>::copy_positions(Real* out) const {
  for (std::size_t i = 0; i < num_agents_; ++i) {
    out[2 * i] = agents_[i].position.x;
    out[2 * i + 1] = agents_[i].position.y;
  }
}

template <class Real>
void Simulator<Real>::copy_velocities(Real* out) const {
  for (std::size_t i = 0; i < num_agents_; ++i) {
    out[2 * i] = agents_[i].velocity.x;
    out[2 * i + 1] = agents_[i].velocity.y;
  }
}

template <class Real>
std::vector<std::size_t> Simulator<Real>::agent_neighbors(std::size_t agent) const {
  check_agent(agent);
  std::vector<std::size_t> ids;
  for (const auto& n : agents_[agent].agent_neighbors) ids.push_back(n.second);
  return ids;
}

template <class Real>
std::vector<std::size_t> Simulator<Real>::agent_obstacle_neighbors(std::size_t agent) const {
  check_agent(agent);
  std::vector<std::size_t> ids;
  for (const auto& n : agents_[agent].obstacle_neighbors) ids.push_back(n.second);
  return ids;
}

template <class Real>
std::vector<Line<Real>> Simulator<Real>::agent_orca_lines(std::size_t agent) const {
  check_agent(agent);
  return agents_[agent].orca_lines;
}

template class Simulator<float>;
template class Simulator<double>;

}  // namespace pas::orca
