// ORCA crowd simulation (optimal reciprocal collision avoidance) with the semantics of RVO2 2.0.x.
//
// The solver follows van den Berg, Guy, Snape, Lin and Manocha, "Reciprocal n-body collision
// avoidance" (ISRR 2011), in the exact formulation of the RVO2 library: obstacle polygons split
// into vertices with convexity flags, an agent kd-tree and an obstacle kd-tree, obstacle ORCA lines
// before agent ORCA lines, and the incremental 2D linear programs 1/2/3. `Simulator<float>`
// reproduces RVO2's float32 trajectories bit for bit (given the same inputs and a build without
// FMA contraction or fast-math); `Simulator<double>` matches RVO2 with every float replaced by
// double.
//
// Units: metres, seconds, metres per second. Frame: any fixed 2D world frame.
// Positions and velocities cross the API as pas::orca::Vector2<Real> (fields x, y).
//
// Differences from RVO2 (none of them changes a non-degenerate result):
//  * Every parameter and input is checked: a rule violation throws std::invalid_argument whose
//    message names the parameter; a bad index throws std::out_of_range.
//  * Coincident agents (or, in general, a collision whose cut-off vector w is exactly zero) have
//    no direction to be pushed apart in; RVO2 divides by zero there. This solver then uses the
//    fixed direction +x for the agent with the lower index and -x for the other, so coincident
//    agents separate deterministically.
//  * Consecutive duplicate obstacle vertices (zero-length edges, including last == first) are
//    dropped when the obstacle is added; vertex ids count only the vertices kept.
//  * An obstacle ORCA line that is not finite (possible only for an agent placed exactly on an
//    obstacle vertex or inside an obstacle) is skipped instead of being fed to the linear program.
//
// Thread safety: one Simulator must not be used from several threads at once; distinct
// simulators are independent.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

namespace pas::orca {

// A 2D vector with the exact arithmetic of RVO2's Vector2.
//
// The solver uses this type rather than Eigen on purpose: bit-exactness with RVO2 depends on the
// evaluation order of every expression. Eigen may vectorize or reorder reductions; here a dot
// product is always x*x' + y*y', `abs` is sqrt(v.v), division by a scalar multiplies by its
// reciprocal (1/s computed once, as RVO2 does) and `normalize(v)` is v / abs(v). Do not build
// with -ffast-math or FMA contraction (-ffp-contract=off is required for float bit-exactness).
template <class Real>
struct Vector2 {
  Real x = Real(0);
  Real y = Real(0);

  constexpr Vector2() = default;
  constexpr Vector2(Real x_in, Real y_in) : x(x_in), y(y_in) {}

  constexpr Vector2 operator-() const { return {-x, -y}; }
  // Dot product.
  constexpr Real operator*(const Vector2& v) const { return x * v.x + y * v.y; }
  constexpr Vector2 operator*(Real s) const { return {x * s, y * s}; }
  Vector2 operator/(Real s) const {
    const Real inv_s = Real(1) / s;
    return {x * inv_s, y * inv_s};
  }
  constexpr Vector2 operator+(const Vector2& v) const { return {x + v.x, y + v.y}; }
  constexpr Vector2 operator-(const Vector2& v) const { return {x - v.x, y - v.y}; }
  constexpr bool operator==(const Vector2& v) const { return x == v.x && y == v.y; }
  constexpr bool operator!=(const Vector2& v) const { return !(*this == v); }
  Vector2& operator+=(const Vector2& v) {
    x += v.x;
    y += v.y;
    return *this;
  }
};

template <class Real>
constexpr Vector2<Real> operator*(Real s, const Vector2<Real>& v) {
  return {s * v.x, s * v.y};
}
template <class Real>
constexpr Real abs_sq(const Vector2<Real>& v) {
  return v * v;
}
template <class Real>
Real abs(const Vector2<Real>& v) {
  return std::sqrt(v * v);
}
template <class Real>
Vector2<Real> normalize(const Vector2<Real>& v) {
  return v / abs(v);
}
// Determinant of the 2x2 matrix with columns a and b (z of the 3D cross product).
template <class Real>
constexpr Real det(const Vector2<Real>& a, const Vector2<Real>& b) {
  return a.x * b.y - a.y * b.x;
}

// Per-agent parameters. All lengths in m, times in s, speeds in m/s; every value must be finite.
template <class Real>
struct AgentParams {
  // Centre-to-centre distance within which other agents are considered, >= 0.
  Real neighbor_dist = Real(10);
  // Most other agents considered (the nearest ones); 0 disables agent avoidance.
  std::size_t max_neighbors = 10;
  // Horizon of the agent-agent velocity obstacles, > 0. Larger: earlier, gentler avoidance.
  Real time_horizon = Real(5);
  // Horizon of the agent-obstacle velocity obstacles, > 0.
  Real time_horizon_obst = Real(5);
  // Disc radius, >= 0.
  Real radius = Real(0.3);
  // Largest speed the solver may choose, >= 0.
  Real max_speed = Real(1);
  // Share of each agent-agent avoidance this agent takes, in [0, 1]. RVO2: 0.5 (each agent of a
  // pair moves half way out of their velocity obstacle). 1: the agent avoids its neighbours
  // alone, as it must where they do not avoid it (people who do not see a robot).
  Real responsibility = Real(0.5);
};

// A directed ORCA line: the permitted half-plane of velocities lies to the left of `direction`
// (unit vector) through `point` (m/s).
template <class Real>
struct Line {
  Vector2<Real> point;
  Vector2<Real> direction;
};

// An ORCA crowd simulator (RVO2 semantics). Agents and obstacle vertices are addressed by the
// consecutive indices returned when they are added. Instantiated for float and double.
//
// Typical use: add agents and obstacles, call process_obstacles() once, then every step set each
// agent's preferred velocity and call do_step().
template <class Real>
class Simulator {
 public:
  using Vec2 = Vector2<Real>;
  using Params = AgentParams<Real>;

  // time_step: simulation step in s, > 0. defaults: parameters of agents added without their own.
  Simulator(Real time_step, const Params& defaults);
  ~Simulator();
  Simulator(const Simulator&);
  Simulator(Simulator&&) noexcept;
  Simulator& operator=(const Simulator&);
  Simulator& operator=(Simulator&&) noexcept;

  // Adds an agent at `position` (m) with the default parameters and zero velocity; returns its
  // index (0, 1, 2, ... in insertion order).
  std::size_t add_agent(Vec2 position);
  // Adds an agent with its own parameters and initial velocity (m/s); returns its index.
  std::size_t add_agent(Vec2 position, const Params& params, Vec2 velocity);
  // Removes all agents; obstacles stay. Storage is kept so that an episode reset does not
  // reallocate. Indices restart at 0.
  void clear_agents();

  // Adds a polygonal obstacle. `vertices` (m): counter-clockwise for a solid polygon (the agents
  // stay outside), clockwise for a room whose inside is free; two vertices make a segment
  // obstacle. At least 2 distinct vertices; consecutive duplicates are dropped. Returns the
  // index of the first vertex kept; the vertices of one obstacle get consecutive indices.
  // Throws std::invalid_argument once process_obstacles() has been called.
  std::size_t add_obstacle(const std::vector<Vec2>& vertices);
  // Builds the obstacle kd-tree. Obstacles count only once this has been called; a second call
  // does nothing. The tree may split edges, which appends vertices (num_obstacle_vertices()).
  void process_obstacles();
  // Removes every obstacle (agents stay), so that another episode can add its own; the
  // simulator is then as if no obstacle had ever been added. Storage is kept.
  void clear_obstacles();

  // One simulation step: neighbours and new velocities for all agents, then
  // velocity = new velocity and position += velocity * time_step for all agents.
  // New speeds are <= max_speed up to the linear program's rounding, as in RVO2: in float
  // typically < 1e-4 relative, up to a few percent when nearly parallel ORCA lines meet (agents
  // a hair from obstacle corners); about 1e-11 in double. Not clamped, to stay RVO2-exact.
  // Does not allocate once the buffers have grown to the crowd's needs.
  void do_step();

  void set_time_step(Real time_step);  // s, > 0
  void set_agent_pref_velocity(std::size_t agent, Vec2 velocity);  // m/s, finite
  // Sets the preferred velocity of every agent at once: `xy` holds count = num_agents() rows of
  // (vx, vy) in m/s. Everything is checked before anything is set.
  void set_agent_pref_velocities(const Real* xy, std::size_t count);
  void set_agent_position(std::size_t agent, Vec2 position);  // m, finite
  void set_agent_velocity(std::size_t agent, Vec2 velocity);  // m/s, finite
  void set_agent_max_speed(std::size_t agent, Real max_speed);  // m/s, >= 0
  void set_agent_radius(std::size_t agent, Real radius);  // m, >= 0

  Real time_step() const { return time_step_; }
  std::size_t num_agents() const { return num_agents_; }
  std::size_t num_obstacle_vertices() const;
  Vec2 agent_position(std::size_t agent) const;
  Vec2 agent_velocity(std::size_t agent) const;
  Vec2 agent_pref_velocity(std::size_t agent) const;
  Real agent_radius(std::size_t agent) const;
  Real agent_max_speed(std::size_t agent) const;
  const Params& agent_params(std::size_t agent) const;
  // Write num_agents() rows of (x, y) into `out` (2 * num_agents() values).
  void copy_positions(Real* out) const;
  void copy_velocities(Real* out) const;

  // Debug view of the last do_step(): agent neighbours (nearest first), obstacle-edge
  // neighbours (ids of the edges' first vertices, nearest first) and ORCA lines (obstacle lines
  // first, then agent lines, in the order the linear program used them).
  std::vector<std::size_t> agent_neighbors(std::size_t agent) const;
  std::vector<std::size_t> agent_obstacle_neighbors(std::size_t agent) const;
  std::vector<Line<Real>> agent_orca_lines(std::size_t agent) const;

 private:
  struct Agent;
  struct Vertex;
  struct AgentTreeNode;
  struct ObstacleTreeNode;
  struct KdEntry;

  void check_agent(std::size_t agent) const;
  void build_agent_tree();
  void build_agent_tree_recursive(std::size_t begin, std::size_t end, std::size_t node);
  void query_agent_tree(Agent& agent, Real& range_sq, std::size_t node) const;
  int build_obstacle_tree_recursive(const std::vector<std::size_t>& edges);
  void query_obstacle_tree(Agent& agent, Real range_sq, int node) const;
  void compute_neighbors(Agent& agent) const;
  void compute_new_velocity(Agent& agent);
  void insert_agent_neighbor(Agent& agent, const KdEntry& other, Real& range_sq) const;
  void insert_obstacle_neighbor(Agent& agent, std::size_t edge, Real range_sq) const;
  void add_obstacle_lines(const Agent& agent, std::vector<Line<Real>>& lines) const;
  void add_agent_lines(const Agent& agent, std::vector<Line<Real>>& lines) const;
  void linear_program3(const std::vector<Line<Real>>& lines, std::size_t num_obst_lines,
                       std::size_t begin_line, Real radius, Vec2& result);

  Real time_step_;
  Params defaults_;
  // Agent slots; the first num_agents_ are live. Slots are reused after clear_agents().
  std::vector<Agent> agents_;
  std::size_t num_agents_ = 0;
  std::vector<Vertex> vertices_;
  bool obstacles_processed_ = false;
  // Agent kd-tree: a permutation of the agents (kept from step to step, as RVO2 does) and nodes.
  std::vector<KdEntry> kd_agents_;
  std::vector<AgentTreeNode> agent_tree_;
  std::vector<ObstacleTreeNode> obstacle_tree_;
  int obstacle_root_ = -1;
  // Scratch lines of linear_program3, reused across calls.
  std::vector<Line<Real>> projected_lines_;
};

extern template class Simulator<float>;
extern template class Simulator<double>;

}  // namespace pas::orca
