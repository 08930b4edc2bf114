// Python bindings of the ORCA solver: _core.OrcaSimulatorF32 and _core.OrcaSimulatorF64.
//
// Thin by design: argument conversion and array shape checks only; every rule lives in
// pas/orca.h. std::invalid_argument becomes ValueError and std::out_of_range IndexError (pybind11's
// standard translation); a wrong argument type raises TypeError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "pas/orca.h"

namespace py = pybind11;

namespace {

template <class Real>
using Pair = std::array<Real, 2>;

template <class Real>
pas::orca::Vector2<Real> to_vec(const Pair<Real>& v) {
  return {v[0], v[1]};
}

template <class Real>
py::tuple to_tuple(const pas::orca::Vector2<Real>& v) {
  return py::make_tuple(v.x, v.y);
}

std::string shape_text(const py::array& a) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) {
    if (d > 0) text += ", ";
    text += std::to_string(a.shape(d));
  }
  return text + (a.ndim() == 1 ? ",)" : ")");
}

template <class Real>
void bind_simulator(py::module_& m, const char* name, const char* dtype) {
  using Sim = pas::orca::Simulator<Real>;
  using Params = pas::orca::AgentParams<Real>;
  using Array = py::array_t<Real, py::array::c_style | py::array::forcecast>;

  const auto make_params = [](Real neighbor_dist, std::size_t max_neighbors, Real time_horizon,
                              Real time_horizon_obst, Real radius, Real max_speed) {
    Params p;
    p.neighbor_dist = neighbor_dist;
    p.max_neighbors = max_neighbors;
    p.time_horizon = time_horizon;
    p.time_horizon_obst = time_horizon_obst;
    p.radius = radius;
    p.max_speed = max_speed;
    return p;
  };
  const auto rows = [](const Sim& sim, void (Sim::*copy)(Real*) const) {
    Array out({static_cast<py::ssize_t>(sim.num_agents()), py::ssize_t{2}});
    (sim.*copy)(out.mutable_data());
    return out;
  };

  py::class_<Sim>(m, name,
                  (std::string("ORCA crowd simulator with RVO2 2.0 semantics, computing in ") +
                   dtype + ". Units: m, s, m/s. See pas.sim.orca.Simulator for the documented API.")
                      .c_str())
      .def(py::init([make_params](Real time_step, Real neighbor_dist, std::size_t max_neighbors,
                                  Real time_horizon, Real time_horizon_obst, Real radius,
                                  Real max_speed) {
             return Sim(time_step, make_params(neighbor_dist, max_neighbors, time_horizon,
                                               time_horizon_obst, radius, max_speed));
           }),
           py::arg("time_step"), py::arg("neighbor_dist") = Real(10),
           py::arg("max_neighbors") = std::size_t{10}, py::arg("time_horizon") = Real(5),
           py::arg("time_horizon_obst") = Real(5), py::arg("radius") = Real(0.3),
           py::arg("max_speed") = Real(1))
      .def_property_readonly_static("dtype", [dtype](py::object) { return std::string(dtype); })
      .def(
          "add_agent", [](Sim& s, const Pair<Real>& p) { return s.add_agent(to_vec(p)); },
          py::arg("position"), "Adds an agent with the default parameters; returns its index.")
      .def(
          "add_agent",
          [make_params](Sim& s, const Pair<Real>& p, Real neighbor_dist, std::size_t max_neighbors,
                        Real time_horizon, Real time_horizon_obst, Real radius, Real max_speed,
                        const Pair<Real>& velocity) {
            return s.add_agent(to_vec(p),
                               make_params(neighbor_dist, max_neighbors, time_horizon,
                                           time_horizon_obst, radius, max_speed),
                               to_vec(velocity));
          },
          py::arg("position"), py::arg("neighbor_dist"), py::arg("max_neighbors"),
          py::arg("time_horizon"), py::arg("time_horizon_obst"), py::arg("radius"),
          py::arg("max_speed"), py::arg("velocity"))
      .def("clear_agents", &Sim::clear_agents)
      .def(
          "add_obstacle",
          [](Sim& s, const std::vector<Pair<Real>>& vertices) {
            std::vector<pas::orca::Vector2<Real>> v;
            v.reserve(vertices.size());
            for (const auto& p : vertices) v.push_back(to_vec(p));
            return s.add_obstacle(v);
          },
          py::arg("vertices"))
      .def("process_obstacles", &Sim::process_obstacles)
      .def("do_step", &Sim::do_step, py::call_guard<py::gil_scoped_release>())
      .def("set_time_step", &Sim::set_time_step, py::arg("time_step"))
      .def(
          "set_agent_pref_velocity",
          [](Sim& s, std::size_t i, const Pair<Real>& v) {
            s.set_agent_pref_velocity(i, to_vec(v));
          },
          py::arg("agent"), py::arg("pref_velocity"))
      .def(
          "set_pref_velocities",
          [](Sim& s, const Array& v) {
            if (v.ndim() != 2 || v.shape(1) != 2 ||
                static_cast<std::size_t>(v.shape(0)) != s.num_agents()) {
              throw py::value_error("pref_velocities.shape should be (" +
                                    std::to_string(s.num_agents()) + ", 2), got " +
                                    shape_text(v));
            }
            s.set_agent_pref_velocities(v.data(), s.num_agents());
          },
          py::arg("pref_velocities"))
      .def(
          "set_agent_position",
          [](Sim& s, std::size_t i, const Pair<Real>& p) { s.set_agent_position(i, to_vec(p)); },
          py::arg("agent"), py::arg("position"))
      .def(
          "set_agent_velocity",
          [](Sim& s, std::size_t i, const Pair<Real>& v) { s.set_agent_velocity(i, to_vec(v)); },
          py::arg("agent"), py::arg("velocity"))
      .def("set_agent_max_speed", &Sim::set_agent_max_speed, py::arg("agent"), py::arg("max_speed"))
      .def("set_agent_radius", &Sim::set_agent_radius, py::arg("agent"), py::arg("radius"))
      .def_property_readonly("time_step", &Sim::time_step)
      .def_property_readonly("num_agents", &Sim::num_agents)
      .def_property_readonly("num_obstacle_vertices", &Sim::num_obstacle_vertices)
      .def(
          "agent_position",
          [](const Sim& s, std::size_t i) { return to_tuple(s.agent_position(i)); },
          py::arg("agent"))
      .def(
          "agent_velocity",
          [](const Sim& s, std::size_t i) { return to_tuple(s.agent_velocity(i)); },
          py::arg("agent"))
      .def(
          "agent_pref_velocity",
          [](const Sim& s, std::size_t i) { return to_tuple(s.agent_pref_velocity(i)); },
          py::arg("agent"))
      .def("agent_radius", &Sim::agent_radius, py::arg("agent"))
      .def("agent_max_speed", &Sim::agent_max_speed, py::arg("agent"))
      .def("agent_neighbors", &Sim::agent_neighbors, py::arg("agent"))
      .def("agent_obstacle_neighbors", &Sim::agent_obstacle_neighbors, py::arg("agent"))
      .def(
          "agent_orca_lines",
          [](const Sim& s, std::size_t i) {
            const auto lines = s.agent_orca_lines(i);
            Array out({static_cast<py::ssize_t>(lines.size()), py::ssize_t{4}});
            Real* d = out.mutable_data();
            for (const auto& l : lines) {
              *d++ = l.point.x;
              *d++ = l.point.y;
              *d++ = l.direction.x;
              *d++ = l.direction.y;
            }
            return out;
          },
          py::arg("agent"), "ORCA lines of the last step as rows (px, py, dx, dy).")
      .def("positions", [rows](const Sim& s) { return rows(s, &Sim::copy_positions); },
           "Positions of all agents, shape (num_agents, 2), m.")
      .def("velocities", [rows](const Sim& s) { return rows(s, &Sim::copy_velocities); },
           "Velocities of all agents, shape (num_agents, 2), m/s.");
}

}  // namespace

void init_orca(py::module_& m) {
  bind_simulator<float>(m, "OrcaSimulatorF32", "float32");
  bind_simulator<double>(m, "OrcaSimulatorF64", "float64");
}
