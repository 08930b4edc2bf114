// Validation and robustness tests of the ORCA solver: every parameter rule throws an error naming
// the parameter, degenerate geometry keeps every state finite, a reset episode replays
// identically and a steady-state step does not touch the heap.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "pas/orca.h"

// ---- heap allocation counter (counts only while enabled) ---------------------------------------
// The replaced operators pair new with malloc and delete with free; GCC's
// -Wmismatched-new-delete cannot see that pairing once they are inlined.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  }
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

using pas::orca::AgentParams;
using pas::orca::Simulator;
using pas::orca::Vector2;

template <class Real>
class OrcaValidationTest : public testing::Test {};
using RealTypes = testing::Types<float, double>;
TYPED_TEST_SUITE(OrcaValidationTest, RealTypes);

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Expects `call` to throw E with a message containing `name`.
template <class E, class F>
void expect_throw_naming(F&& call, const std::string& name) {
  try {
    call();
    ADD_FAILURE() << "no exception; expected one naming " << name;
  } catch (const E& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos)
        << "message \"" << e.what() << "\" does not name " << name;
  } catch (...) {
    ADD_FAILURE() << "wrong exception type; expected one naming " << name;
  }
}

template <class Real>
bool finite(const Vector2<Real>& v) {
  return std::isfinite(v.x) && std::isfinite(v.y);
}

// Every state is finite and every speed within max_speed * (1 + tolerance); the default
// tolerance is the linear program's rounding in ordinary crowds (see below).
template <class Real>
void expect_all_finite_and_bounded(const Simulator<Real>& sim, double tolerance = -1) {
  for (std::size_t i = 0; i < sim.num_agents(); ++i) {
    const auto p = sim.agent_position(i);
    const auto v = sim.agent_velocity(i);
    ASSERT_TRUE(finite(p)) << "agent " << i;
    ASSERT_TRUE(finite(v)) << "agent " << i;
    // The linear program lands on the speed circle up to rounding. In float the circle-line
    // intersection of a nearly tangent line loses digits (sqrt of a cancelling discriminant):
    // in the dense crowd below RVO2's arithmetic overshoots by up to 0.15% (1e-11 in double).
    if (tolerance < 0) tolerance = sizeof(Real) == sizeof(float) ? 5e-3 : 1e-9;
    const double max_speed = sim.agent_max_speed(i);
    EXPECT_LE(std::sqrt(double(v.x) * v.x + double(v.y) * v.y), max_speed * (1 + tolerance))
        << "agent " << i;
  }
}

TYPED_TEST(OrcaValidationTest, InvalidConstructorParametersThrowNamingTheParameter) {
  using Real = TypeParam;
  const AgentParams<Real> ok;
  for (double bad : {0.0, -0.25, kNaN, kInf}) {
    expect_throw_naming<std::invalid_argument>([&] { Simulator<Real>(Real(bad), ok); },
                                               "time_step");
  }
  const auto with = [&ok](auto&& change) {
    AgentParams<Real> p = ok;
    change(p);
    return p;
  };
  const std::vector<std::pair<std::string, AgentParams<Real>>> bad_params = {
      {"neighbor_dist", with([](auto& p) { p.neighbor_dist = Real(-1); })},
      {"neighbor_dist", with([](auto& p) { p.neighbor_dist = Real(kNaN); })},
      {"neighbor_dist", with([](auto& p) { p.neighbor_dist = Real(kInf); })},
      {"time_horizon", with([](auto& p) { p.time_horizon = Real(0); })},
      {"time_horizon", with([](auto& p) { p.time_horizon = Real(-5); })},
      {"time_horizon", with([](auto& p) { p.time_horizon = Real(kNaN); })},
      {"time_horizon_obst", with([](auto& p) { p.time_horizon_obst = Real(0); })},
      {"time_horizon_obst", with([](auto& p) { p.time_horizon_obst = Real(kInf); })},
      {"radius", with([](auto& p) { p.radius = Real(-0.1); })},
      {"radius", with([](auto& p) { p.radius = Real(kNaN); })},
      {"max_speed", with([](auto& p) { p.max_speed = Real(-1); })},
      {"max_speed", with([](auto& p) { p.max_speed = Real(-kInf); })},
  };
  for (const auto& [name, params] : bad_params) {
    SCOPED_TRACE(name);
    expect_throw_naming<std::invalid_argument>([&] { Simulator<Real>(Real(0.25), params); }, name);
    Simulator<Real> sim(Real(0.25), ok);
    expect_throw_naming<std::invalid_argument>(
        [&] { sim.add_agent({Real(0), Real(0)}, params, {Real(0), Real(0)}); }, name);
    EXPECT_EQ(sim.num_agents(), 0u);
  }
  // The boundary values are valid.
  AgentParams<Real> edge = ok;
  edge.neighbor_dist = Real(0);
  edge.max_neighbors = 0;
  edge.radius = Real(0);
  edge.max_speed = Real(0);
  EXPECT_NO_THROW(Simulator<Real>(Real(0.25), edge));
}

TYPED_TEST(OrcaValidationTest, ExactMessageFormat) {
  using Real = TypeParam;
  try {
    Simulator<Real>(Real(0), AgentParams<Real>());
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "time_step must be > 0, got 0");
  }
}

TYPED_TEST(OrcaValidationTest, NonFiniteStatesAndBadIndicesThrow) {
  using Real = TypeParam;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  const Vector2<Real> nan_x(Real(kNaN), Real(0));
  const Vector2<Real> inf_y(Real(0), Real(kInf));
  expect_throw_naming<std::invalid_argument>([&] { sim.add_agent(nan_x); }, "position");
  expect_throw_naming<std::invalid_argument>(
      [&] { sim.add_agent({Real(0), Real(0)}, AgentParams<Real>(), inf_y); }, "velocity");
  EXPECT_EQ(sim.num_agents(), 0u);
  sim.add_agent({Real(0), Real(0)});
  sim.add_agent({Real(1), Real(0)});

  expect_throw_naming<std::invalid_argument>([&] { sim.set_agent_pref_velocity(0, nan_x); },
                                             "pref_velocity");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_agent_position(0, inf_y); },
                                             "position");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_agent_velocity(1, nan_x); },
                                             "velocity");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_agent_max_speed(0, Real(-1)); },
                                             "max_speed");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_agent_max_speed(0, Real(kNaN)); },
                                             "max_speed");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_agent_radius(1, Real(-0.5)); },
                                             "radius");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_time_step(Real(0)); }, "time_step");
  expect_throw_naming<std::invalid_argument>([&] { sim.set_time_step(Real(kNaN)); }, "time_step");
  EXPECT_EQ(sim.time_step(), Real(0.25));

  // Batch setter: checked completely before anything is set.
  const std::vector<Real> batch = {Real(1), Real(0), Real(kNaN), Real(0)};
  expect_throw_naming<std::invalid_argument>(
      [&] { sim.set_agent_pref_velocities(batch.data(), 2); }, "pref_velocities[1]");
  EXPECT_EQ(sim.agent_pref_velocity(0), Vector2<Real>());
  expect_throw_naming<std::invalid_argument>(
      [&] { sim.set_agent_pref_velocities(batch.data(), 1); }, "pref_velocities");

  expect_throw_naming<std::out_of_range>([&] { sim.agent_position(2); }, "agent index 2");
  expect_throw_naming<std::out_of_range>([&] { sim.set_agent_pref_velocity(7, {}); }, "agent");
  expect_throw_naming<std::out_of_range>([&] { sim.agent_neighbors(2); }, "agent");
  expect_throw_naming<std::out_of_range>([&] { sim.agent_orca_lines(99); }, "agent");
  sim.clear_agents();
  expect_throw_naming<std::out_of_range>([&] { sim.agent_velocity(0); }, "agent");
}

TYPED_TEST(OrcaValidationTest, InvalidObstaclesThrow) {
  using Real = TypeParam;
  using V = Vector2<Real>;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  expect_throw_naming<std::invalid_argument>([&] { sim.add_obstacle({}); }, "vertices");
  expect_throw_naming<std::invalid_argument>([&] { sim.add_obstacle({V(1, 1)}); }, "vertices");
  expect_throw_naming<std::invalid_argument>(
      [&] { sim.add_obstacle({V(0, 0), V(Real(kNaN), 1), V(1, 0)}); }, "vertices[1]");
  expect_throw_naming<std::invalid_argument>(
      [&] { sim.add_obstacle({V(2, 2), V(2, 2), V(2, 2)}); }, "distinct");
  EXPECT_EQ(sim.num_obstacle_vertices(), 0u);
  EXPECT_EQ(sim.add_obstacle({V(0, 0), V(1, 0), V(1, 1)}), 0u);
  EXPECT_EQ(sim.add_obstacle({V(5, 5), V(6, 5)}), 3u);
  sim.process_obstacles();
  expect_throw_naming<std::invalid_argument>([&] { sim.add_obstacle({V(9, 9), V(9, 8)}); },
                                             "process_obstacles");
  EXPECT_NO_THROW(sim.process_obstacles());  // a second call does nothing
}

TYPED_TEST(OrcaValidationTest, CoincidentAgentsSeparate) {
  using Real = TypeParam;
  for (int count : {2, 3, 5}) {
    SCOPED_TRACE(count);
    Simulator<Real> sim(Real(0.25), AgentParams<Real>());
    for (int i = 0; i < count; ++i) sim.add_agent({Real(1), Real(2)});
    for (int step = 0; step < 40; ++step) {
      sim.do_step();
      expect_all_finite_and_bounded(sim);
    }
    // They no longer all share one point.
    const auto p0 = sim.agent_position(0);
    bool apart = false;
    for (int i = 1; i < count; ++i) apart = apart || sim.agent_position(i) != p0;
    EXPECT_TRUE(apart);
  }
}

TYPED_TEST(OrcaValidationTest, CoincidentAgentsWithZeroRadiusStayFinite) {
  using Real = TypeParam;
  AgentParams<Real> p;
  p.radius = Real(0);
  Simulator<Real> sim(Real(0.1), p);
  sim.add_agent({Real(0), Real(0)});
  sim.add_agent({Real(0), Real(0)});
  sim.set_agent_pref_velocity(0, {Real(1), Real(0)});
  for (int step = 0; step < 20; ++step) {
    sim.do_step();
    expect_all_finite_and_bounded(sim);
  }
}

TYPED_TEST(OrcaValidationTest, OverlappingAgentsPushApart) {
  using Real = TypeParam;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  sim.add_agent({Real(0), Real(0)});
  sim.add_agent({Real(0.1), Real(0)});
  sim.add_agent({Real(0.05), Real(0.05)});
  for (int step = 0; step < 40; ++step) {
    sim.do_step();
    expect_all_finite_and_bounded(sim);
  }
  const auto d = sim.agent_position(1) - sim.agent_position(0);
  EXPECT_GT(std::sqrt(double(pas::orca::abs_sq(d))), 0.5);
}

TYPED_TEST(OrcaValidationTest, ZeroMaxSpeedStandsStill) {
  using Real = TypeParam;
  AgentParams<Real> still;
  still.max_speed = Real(0);
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  sim.add_agent({Real(0), Real(0)}, still, {Real(0), Real(0)});
  sim.add_agent({Real(0), Real(0)}, still, {Real(0.5), Real(0)});
  sim.add_agent({Real(0.3), Real(0)});
  sim.add_obstacle({{Real(-1), Real(-1)}, {Real(-0.5), Real(-1)}, {Real(-0.5), Real(-0.5)}});
  sim.process_obstacles();
  for (int step = 0; step < 30; ++step) {
    sim.set_agent_pref_velocity(0, {Real(1), Real(1)});
    sim.set_agent_pref_velocity(2, {Real(-1), Real(0)});
    sim.do_step();
    expect_all_finite_and_bounded(sim);
    EXPECT_EQ(sim.agent_velocity(0), Vector2<Real>());
    EXPECT_EQ(sim.agent_velocity(1), Vector2<Real>());
  }
  sim.set_agent_max_speed(0, Real(2));
  EXPECT_EQ(sim.agent_max_speed(0), Real(2));
}

TYPED_TEST(OrcaValidationTest, DuplicateObstacleVerticesAreDropped) {
  using Real = TypeParam;
  using V = Vector2<Real>;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  // A square with a repeated corner and a closing vertex equal to the first one.
  EXPECT_EQ(sim.add_obstacle({V(-1, -1), V(1, -1), V(1, -1), V(1, 1), V(-1, 1), V(-1, -1)}), 0u);
  EXPECT_EQ(sim.num_obstacle_vertices(), 4u);
  // A segment given with a duplicated end.
  EXPECT_EQ(sim.add_obstacle({V(3, 0), V(3, 2), V(3, 2)}), 4u);
  EXPECT_EQ(sim.num_obstacle_vertices(), 6u);
  sim.process_obstacles();
  const std::vector<V> starts = {V(-3, 0), V(3, -2), V(0, 3), V(5, 1), V(2, 1)};
  for (const V& s : starts) sim.add_agent(s);
  for (int step = 0; step < 80; ++step) {
    for (std::size_t i = 0; i < sim.num_agents(); ++i) {
      const V goal = -starts[i];
      V g = goal - sim.agent_position(i);
      if (pas::orca::abs_sq(g) > Real(1)) g = pas::orca::normalize(g);
      sim.set_agent_pref_velocity(i, g);
    }
    sim.do_step();
    expect_all_finite_and_bounded(sim);
  }
}

TYPED_TEST(OrcaValidationTest, AgentsOnAndInsideObstaclesStayFinite) {
  using Real = TypeParam;
  using V = Vector2<Real>;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  sim.add_obstacle({V(0, 0), V(2, 0), V(2, 2), V(0, 2)});
  sim.add_obstacle({V(4, 0), V(5, 0)});
  sim.process_obstacles();
  // Exactly on vertices, on an edge, inside, on the segment's ends.
  for (const V& p : {V(0, 0), V(2, 0), V(2, 2), V(1, 0), V(1, 1), V(4, 0), V(5, 0), V(4.5, 0)}) {
    sim.add_agent(p);
  }
  for (int step = 0; step < 40; ++step) {
    for (std::size_t i = 0; i < sim.num_agents(); ++i) {
      sim.set_agent_pref_velocity(i, {Real(1), Real(0.5)});
    }
    sim.do_step();
    expect_all_finite_and_bounded(sim);
  }
}

TYPED_TEST(OrcaValidationTest, AgentsJustOffObstacleVerticesStayFinite) {
  using Real = TypeParam;
  using V = Vector2<Real>;
  // Convex and non-convex corners, a thin sliver and a segment; agents a hair off the vertices
  // and edges, where the velocity-obstacle legs degenerate.
  const std::vector<std::vector<V>> obstacles = {
      {V(0, 0), V(2, 0), V(2, 2), V(1, 1), V(0, 2)},
      {V(4, 0), V(6, 0), V(6, Real(0.001))},
      {V(8, 0), V(9, 0)},
  };
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Simulator<Real> sim(Real(0.25), AgentParams<Real>());
    for (const auto& o : obstacles) sim.add_obstacle(o);
    sim.process_obstacles();
    for (const auto& o : obstacles) {
      for (std::size_t k = 0; k < o.size(); ++k) {
        const V a = o[k];
        const V b = o[(k + 1) % o.size()];
        for (double offset : {1e-7, 1e-4, 0.05, 0.29}) {
          const double angle = M_PI * unit(rng);
          const V d(Real(offset * std::cos(angle)), Real(offset * std::sin(angle)));
          sim.add_agent(a + d, AgentParams<Real>(), V(Real(unit(rng)), Real(unit(rng))));
          sim.add_agent(Real(0.5) * (a + b) + d, AgentParams<Real>(), V());
        }
      }
    }
    for (int step = 0; step < 10; ++step) {
      for (std::size_t i = 0; i < sim.num_agents(); ++i) {
        sim.set_agent_pref_velocity(i, V(Real(unit(rng)), Real(unit(rng))));
      }
      sim.do_step();
      // Nearly parallel ORCA lines (|det| just above RVO_EPSILON) put linear_program3's
      // projected lines far from the origin, and the circle intersection loses digits: here the
      // speed overshoots by a few percent in float (RVO2 arithmetic, kept for bit-exactness).
      expect_all_finite_and_bounded(sim, sizeof(Real) == sizeof(float) ? 0.1 : 1e-6);
      if (testing::Test::HasFatalFailure()) return;
    }
  }
}

TYPED_TEST(OrcaValidationTest, DenseCrowdStaysFiniteAndWithinMaxSpeed) {
  using Real = TypeParam;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  AgentParams<Real> p;
  p.max_neighbors = 10;
  Simulator<Real> sim(Real(0.25), p);
  for (int i = 0; i < 200; ++i) {
    AgentParams<Real> own = p;
    own.radius = Real(0.2 + 0.2 * unit(rng));
    own.max_speed = Real(0.5 + unit(rng));
    sim.add_agent({Real(2 * unit(rng)), Real(2 * unit(rng))}, own, {Real(0), Real(0)});
  }
  sim.add_obstacle({{Real(0.5), Real(0.5)}, {Real(1), Real(0.5)}, {Real(1), Real(1)}});
  sim.process_obstacles();
  for (int step = 0; step < 200; ++step) {
    for (std::size_t i = 0; i < sim.num_agents(); ++i) {
      const double a = 2 * M_PI * unit(rng);
      sim.set_agent_pref_velocity(i, {Real(std::cos(a)), Real(std::sin(a))});
    }
    sim.do_step();
    expect_all_finite_and_bounded(sim);
    if (testing::Test::HasFatalFailure()) return;
  }
}

// A circle-crossing episode; returns the final positions.
template <class Real>
std::vector<Vector2<Real>> run_circle_episode(Simulator<Real>& sim, int agents, int steps) {
  using V = Vector2<Real>;
  std::vector<V> goals;
  for (int i = 0; i < agents; ++i) {
    const double a = 2 * M_PI * i / agents;
    const V start(Real(4 * std::cos(a)), Real(4 * std::sin(a)));
    sim.add_agent(start);
    goals.push_back(-start);
  }
  for (int step = 0; step < steps; ++step) {
    for (int i = 0; i < agents; ++i) {
      V g = goals[i] - sim.agent_position(i);
      if (pas::orca::abs_sq(g) > Real(1)) g = pas::orca::normalize(g);
      sim.set_agent_pref_velocity(i, g);
    }
    sim.do_step();
  }
  std::vector<V> out;
  for (int i = 0; i < agents; ++i) out.push_back(sim.agent_position(i));
  return out;
}

TYPED_TEST(OrcaValidationTest, ClearedSimulatorReplaysLikeAFreshOne) {
  using Real = TypeParam;
  Simulator<Real> fresh(Real(0.25), AgentParams<Real>());
  const auto expected = run_circle_episode(fresh, 12, 60);
  Simulator<Real> reused(Real(0.25), AgentParams<Real>());
  run_circle_episode(reused, 20, 30);
  reused.clear_agents();
  EXPECT_EQ(reused.num_agents(), 0u);
  const auto got = run_circle_episode(reused, 12, 60);
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], expected[i]) << "agent " << i;
}

TYPED_TEST(OrcaValidationTest, SteadyStateDoesNotAllocate) {
  using Real = TypeParam;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  sim.add_obstacle({{Real(-0.5), Real(-0.5)}, {Real(0.5), Real(-0.5)}, {Real(0.5), Real(0.5)},
                    {Real(-0.5), Real(0.5)}});
  sim.process_obstacles();
  run_circle_episode(sim, 16, 80);
  sim.clear_agents();
  // The second, identical episode (agents re-added, every step) must reuse all buffers.
  g_allocations = 0;
  g_count_allocations = true;
  run_circle_episode(sim, 16, 80);
  g_count_allocations = false;
  // run_circle_episode's own two small vectors grow a few times; the simulator adds nothing.
  EXPECT_LE(g_allocations.load(), 12);
  g_allocations = 0;
  g_count_allocations = true;
  for (int step = 0; step < 50; ++step) sim.do_step();
  g_count_allocations = false;
  EXPECT_EQ(g_allocations.load(), 0);
}

TYPED_TEST(OrcaValidationTest, DebugGettersDescribeTheLastStep) {
  using Real = TypeParam;
  Simulator<Real> sim(Real(0.25), AgentParams<Real>());
  sim.add_agent({Real(0), Real(0)});
  sim.add_agent({Real(3), Real(0)});
  sim.add_agent({Real(1), Real(0)});
  sim.add_obstacle({{Real(0), Real(-1)}, {Real(1), Real(-1)}, {Real(1), Real(-0.8)}});
  sim.process_obstacles();
  sim.set_agent_pref_velocity(0, {Real(1), Real(0)});
  sim.do_step();
  EXPECT_EQ(sim.agent_neighbors(0), (std::vector<std::size_t>{2, 1}));
  EXPECT_FALSE(sim.agent_obstacle_neighbors(0).empty());
  const auto lines = sim.agent_orca_lines(0);
  EXPECT_GE(lines.size(), 2u);
  for (const auto& l : lines) {
    EXPECT_NEAR(std::sqrt(double(pas::orca::abs_sq(l.direction))), 1.0, 1e-5);
  }
  EXPECT_EQ(sim.agent_radius(0), Real(0.3));
  sim.set_agent_radius(0, Real(0.5));
  EXPECT_EQ(sim.agent_params(0).radius, Real(0.5));
}

}  // namespace
