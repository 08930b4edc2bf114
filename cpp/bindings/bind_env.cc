// Bindings of the laser, the grid builder and the batched crowd env. Parameters arrive as
// nested dicts (made by pas.config); every key is checked so a typo fails loudly.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <set>
#include <string>

#include "pas/batch_env.h"
#include "pas/bench.h"
#include "pas/crowd.h"
#include "pas/grid.h"
#include "pas/laser.h"

namespace py = pybind11;
using namespace pas;

namespace {

// ---- parameter dicts --------------------------------------------------------------------------

class DictReader {
 public:
  DictReader(const py::dict& d, std::string prefix) : d_(d), prefix_(std::move(prefix)) {}
  template <typename T>
  void get(const char* key, T& out) {
    seen_.insert(key);
    if (!d_.contains(key)) return;
    py::object value = d_[key];
    try {
      out = value.cast<T>();
    } catch (const py::cast_error&) {
      throw py::type_error(prefix_ + key + " has the wrong type: " +
                           std::string(py::str(py::type::handle_of(value).attr("__name__"))));
    }
  }
  py::dict sub(const char* key) {
    seen_.insert(key);
    if (!d_.contains(key)) return py::dict();
    return d_[key].cast<py::dict>();
  }
  bool has(const char* key) const { return d_.contains(key); }
  void finish() const {
    for (auto item : d_) {
      const std::string k = py::str(item.first);
      if (!seen_.count(k)) throw py::value_error("unknown parameter " + prefix_ + k);
    }
  }

 private:
  py::dict d_;
  std::string prefix_;
  std::set<std::string> seen_;
};

LaserParams laser_from(const py::dict& d) {
  LaserParams p;
  DictReader r(d, "laser.");
  r.get("num_beams", p.num_beams);
  r.get("fov", p.fov);
  r.get("range_min", p.range_min);
  r.get("range_max", p.range_max);
  r.finish();
  p.validate();
  return p;
}

GridParams grid_from(const py::dict& d) {
  GridParams p;
  DictReader r(d, "grid.");
  r.get("size", p.size);
  r.get("resolution", p.resolution);
  r.get("fov_radius", p.fov_radius);
  r.get("heading_aligned", p.heading_aligned);
  r.finish();
  p.validate();
  return p;
}

ScenarioParams scenario_from(const py::dict& d) {
  ScenarioParams p;
  DictReader r(d, "scenario.");
  r.get("time_step", p.time_step);
  r.get("max_steps", p.max_steps);
  r.get("num_humans", p.num_humans);
  r.get("human_radius_min", p.human_radius_min);
  r.get("human_radius_max", p.human_radius_max);
  r.get("human_speed_min", p.human_speed_min);
  r.get("human_speed_max", p.human_speed_max);
  r.get("circle_radius", p.circle_radius);
  r.get("spawn_noise", p.spawn_noise);
  r.get("spawn_gap", p.spawn_gap);
  r.get("orca_neighbor_dist", p.orca_neighbor_dist);
  r.get("orca_time_horizon", p.orca_time_horizon);
  r.get("orca_time_horizon_obst", p.orca_time_horizon_obst);
  r.get("orca_radius_pad", p.orca_radius_pad);
  r.get("orca_safety_space", p.orca_safety_space);
  std::string kin = "holonomic";
  r.get("kinematics", kin);
  if (kin == "holonomic") p.kinematics = Kinematics::kHolonomic;
  else if (kin == "unicycle") p.kinematics = Kinematics::kUnicycle;
  else throw py::value_error("scenario.kinematics must be 'holonomic' or 'unicycle', got '" + kin + "'");
  r.get("robot_radius", p.robot_radius);
  r.get("robot_max_speed", p.robot_max_speed);
  r.get("robot_max_accel", p.robot_max_accel);
  r.get("unicycle_max_dv", p.unicycle_max_dv);
  r.get("unicycle_max_dtheta", p.unicycle_max_dtheta);
  r.get("start_half_width", p.start_half_width);
  r.get("min_start_goal_dist", p.min_start_goal_dist);
  r.get("success_reward", p.success_reward);
  r.get("collision_penalty", p.collision_penalty);
  r.get("discomfort_dist", p.discomfort_dist);
  r.get("discomfort_penalty_factor", p.discomfort_penalty_factor);
  r.get("progress_factor", p.progress_factor);
  r.get("spin_penalty", p.spin_penalty);
  r.get("back_penalty", p.back_penalty);
  r.finish();
  p.validate();
  return p;
}

EnvParams env_from(const py::dict& d) {
  EnvParams p;
  DictReader r(d, "");
  p.scenario = scenario_from(r.sub("scenario"));
  p.laser = laser_from(r.sub("laser"));
  p.grid = grid_from(r.sub("grid"));
  std::string src = "scan";
  r.get("grid_source", src);
  if (src == "scan") p.grid_source = GridSource::kScan;
  else if (src == "analytic") p.grid_source = GridSource::kAnalytic;
  else throw py::value_error("grid_source must be 'scan' or 'analytic', got '" + src + "'");
  r.get("obs_frames", p.obs_frames);
  r.get("gt_frames", p.gt_frames);
  r.finish();
  p.validate();
  return p;
}

RobotOrcaParams robot_orca_from(const py::dict& d) {
  RobotOrcaParams p;
  DictReader r(d, "robot_orca.");
  r.get("neighbor_dist", p.neighbor_dist);
  r.get("max_neighbors", p.max_neighbors);
  r.get("time_horizon", p.time_horizon);
  r.get("time_horizon_obst", p.time_horizon_obst);
  r.get("safety_space", p.safety_space);
  r.get("pref_speed", p.pref_speed);
  r.finish();
  p.validate();
  return p;
}

// ---- arrays -----------------------------------------------------------------------------------

std::string shape_str(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

std::string shape_str(const std::vector<py::ssize_t>& shape) {
  std::string s = "(";
  for (std::size_t k = 0; k < shape.size(); ++k) s += (k ? ", " : "") + std::to_string(shape[k]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

// Checks dtype, shape and layout of a caller-owned output buffer.
void check_buffer(const py::array& a, const py::dtype& dtype, const std::vector<py::ssize_t>& shape,
                  const char* name) {
  if (!a.dtype().is(dtype))
    throw py::type_error(std::string(name) + ".dtype should be " + std::string(py::str(dtype)) +
                         ", got " + std::string(py::str(a.dtype())));
  bool same = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t k = 0; same && k < shape.size(); ++k) same = a.shape(k) == shape[k];
  if (!same)
    throw py::value_error(std::string(name) + ".shape should be " + shape_str(shape) + ", got " +
                          shape_str(a));
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(name) + " must be C-contiguous");
  if (!a.writeable()) throw py::value_error(std::string(name) + " must be writeable");
}

// Reads an (n, k) float64 input array (any float dtype is converted).
py::array_t<double, py::array::c_style> rows_of(const py::handle& obj, py::ssize_t k,
                                                  const char* name) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a) throw py::type_error(std::string(name) + " must be an array of numbers");
  if (a.ndim() == 1 && a.shape(0) == 0)
    return py::array_t<double, py::array::c_style>(std::vector<py::ssize_t>{0, k});
  if (a.ndim() != 2 || a.shape(1) != k)
    throw py::value_error(std::string(name) + ".shape should be (n, " + std::to_string(k) +
                          "), got " + shape_str(a));
  return a;
}

std::vector<Circle> circles_of(const py::handle& obj, const char* name) {
  auto a = rows_of(obj, 3, name);
  std::vector<Circle> out(a.shape(0));
  auto v = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    if (!std::isfinite(v(i, 0)) || !std::isfinite(v(i, 1)) || !std::isfinite(v(i, 2)) || v(i, 2) < 0)
      throw py::value_error(std::string(name) + " rows must be finite (x, y, radius >= 0)");
    out[i] = {Vec2(v(i, 0), v(i, 1)), v(i, 2)};
  }
  return out;
}

Vec2 point_of(const py::handle& obj, const char* name) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.size() != 2)
    throw py::value_error(std::string(name) + " must have 2 values (x, y)");
  const Vec2 p(a.data()[0], a.data()[1]);
  if (!p.allFinite()) throw py::value_error(std::string(name) + " must be finite");
  return p;
}

double finite_of(double v, const char* name) {
  if (!std::isfinite(v)) throw py::value_error(std::string(name) + " must be finite");
  return v;
}

py::array_t<std::uint8_t> new_grid(const GridParams& g) {
  return py::array_t<std::uint8_t>({g.size, g.size});
}

// ---- BatchEnv wrapper -------------------------------------------------------------------------

struct PyBatchEnv {
  std::unique_ptr<BatchEnv> env;
  py::dict buffers;  // keeps the numpy arrays alive while C++ writes into them
};

}  // namespace

void init_env(py::module_& m) {
  m.attr("CELL_FREE") = static_cast<int>(kFree);
  m.attr("CELL_UNKNOWN") = static_cast<int>(kUnknown);
  m.attr("CELL_OCCUPIED") = static_cast<int>(kOccupied);
  m.attr("INFO_NOTHING") = static_cast<int>(kInfoNothing);
  m.attr("INFO_SUCCESS") = static_cast<int>(kInfoSuccess);
  m.attr("INFO_COLLISION") = static_cast<int>(kInfoCollision);
  m.attr("INFO_TIMEOUT") = static_cast<int>(kInfoTimeout);
  m.attr("INFO_DISCOMFORT") = static_cast<int>(kInfoDiscomfort);

  // Timing kernels for pas.bench (GIL released; microseconds per unit of work).
  py::module_ b = m.def_submodule("bench", "timing kernels of python -m pas.bench");
  b.def("orca_circle_us_per_agent_step", &bench::orca_circle_us_per_agent_step,
        py::arg("num_agents"), py::arg("steps"), py::call_guard<py::gil_scoped_release>());
  b.def("orca_paper_us_per_step", &bench::orca_paper_us_per_step, py::arg("steps"),
        py::arg("seed") = 0, py::call_guard<py::gil_scoped_release>());
  b.def("laser_scan_us", &bench::laser_scan_us, py::arg("iterations"), py::arg("seed") = 0,
        py::call_guard<py::gil_scoped_release>());
  b.def("observation_grid_us", &bench::observation_grid_us, py::arg("iterations"),
        py::arg("seed") = 0, py::call_guard<py::gil_scoped_release>());
  b.def("ground_truth_grid_us", &bench::ground_truth_grid_us, py::arg("iterations"),
        py::arg("seed") = 0, py::call_guard<py::gil_scoped_release>());

  m.def("validate_env_params", [](const py::dict& d) { env_from(d); },
        "Checks an env parameter dict; raises ValueError/TypeError naming the bad key.");

  py::class_<Laser>(m, "Laser")
      .def(py::init([](const py::dict& d) { return Laser(laser_from(d)); }), py::arg("params"))
      .def_property_readonly("angle_min", [](const Laser& l) { return l.params().angle_min(); })
      .def_property_readonly("angle_increment",
                             [](const Laser& l) { return l.params().angle_increment(); })
      .def_property_readonly("num_beams", [](const Laser& l) { return l.params().num_beams; })
      .def(
          "scan",
          [](const Laser& l, const py::object& origin, double heading, const py::object& disks,
             const py::object& segments) {
            const Vec2 o = point_of(origin, "origin");
            finite_of(heading, "heading");
            std::vector<Circle> c = circles_of(disks, "disks");
            std::vector<Segment> s;
            if (!segments.is_none()) {
              auto a = rows_of(segments, 4, "segments");
              auto v = a.unchecked<2>();
              for (py::ssize_t i = 0; i < a.shape(0); ++i)
                s.push_back({Vec2(v(i, 0), v(i, 1)), Vec2(v(i, 2), v(i, 3))});
            }
            py::array_t<float> ranges(l.params().num_beams);
            py::array_t<std::int16_t> hits(l.params().num_beams);
            l.scan(o, heading, c.data(), static_cast<int>(c.size()), s.data(),
                   static_cast<int>(s.size()), ranges.mutable_data(), hits.mutable_data());
            return py::make_tuple(ranges, hits);
          },
          py::arg("origin"), py::arg("heading"), py::arg("disks"), py::arg("segments") = py::none(),
          "Casts a scan; returns (ranges float32 (num_beams,), hit_ids int16 (num_beams,)).");

  py::class_<GridBuilder>(m, "GridBuilder")
      .def(py::init([](const py::dict& grid, const py::dict& laser) {
             return GridBuilder(grid_from(grid), laser_from(laser));
           }),
           py::arg("grid"), py::arg("laser"))
      .def(
          "ground_truth",
          [](const GridBuilder& g, const py::object& center, double heading, const py::object& disks) {
            const Vec2 c = point_of(center, "center");
            finite_of(heading, "heading");
            auto d = circles_of(disks, "disks");
            auto out = new_grid(g.params());
            g.ground_truth(c, heading, d.data(), static_cast<int>(d.size()), out.mutable_data());
            return out;
          },
          py::arg("center"), py::arg("heading"), py::arg("disks"))
      .def(
          "observation_from_scan",
          [](const GridBuilder& g, const py::object& center, double heading,
             const py::object& ranges, const py::object& detections) {
            const Vec2 c = point_of(center, "center");
            finite_of(heading, "heading");
            auto r = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(ranges);
            if (!r || r.ndim() != 1 || r.shape(0) != g.laser_params().num_beams)
              throw py::value_error("ranges.shape should be (" +
                                    std::to_string(g.laser_params().num_beams) + ",), got " +
                                    (r ? shape_str(r) : std::string("not an array")));
            auto d = circles_of(detections, "detections");
            auto out = new_grid(g.params());
            g.observation_from_scan(c, heading, r.data(), d.data(), static_cast<int>(d.size()),
                                    out.mutable_data());
            return out;
          },
          py::arg("center"), py::arg("heading"), py::arg("ranges"), py::arg("detections"))
      .def(
          "observation_analytic",
          [](const GridBuilder& g, const py::object& center, double heading, const py::object& disks) {
            const Vec2 c = point_of(center, "center");
            finite_of(heading, "heading");
            auto d = circles_of(disks, "disks");
            auto out = new_grid(g.params());
            py::array_t<std::uint8_t> det(static_cast<py::ssize_t>(d.size()));
            g.observation_analytic(c, heading, d.data(), static_cast<int>(d.size()),
                                   out.mutable_data(), det.mutable_data());
            return py::make_tuple(out, det);
          },
          py::arg("center"), py::arg("heading"), py::arg("disks"));

  py::class_<PyBatchEnv>(m, "BatchEnv")
      .def(py::init([](int num_envs, const py::dict& params, std::uint64_t seed_base, int threads) {
             auto p = env_from(params);
             PyBatchEnv w;
             py::gil_scoped_release release;
             w.env = std::make_unique<BatchEnv>(num_envs, p, seed_base, threads);
             return w;
           }),
           py::arg("num_envs"), py::arg("params"), py::arg("seed_base"), py::arg("num_threads") = 1)
      .def_property_readonly("num_envs", [](const PyBatchEnv& w) { return w.env->num_envs(); })
      .def_property_readonly("num_threads", [](const PyBatchEnv& w) { return w.env->num_threads(); })
      .def_property_readonly("state_dim", [](const PyBatchEnv& w) { return w.env->params().state_dim(); })
      .def_property_readonly("grid_size", [](const PyBatchEnv& w) { return w.env->params().grid.size; })
      .def_property_readonly("obs_frames", [](const PyBatchEnv& w) { return w.env->params().obs_frames; })
      .def_property_readonly("gt_frames", [](const PyBatchEnv& w) { return w.env->params().gt_frames; })
      .def(
          "set_buffers",
          [](PyBatchEnv& w, const py::dict& arrays, const std::string& grid_dtype) {
            const EnvParams& p = w.env->params();
            const py::ssize_t n = w.env->num_envs(), g = p.grid.size;
            GridDtype dt;
            py::dtype gdt;
            if (grid_dtype == "uint8") { dt = GridDtype::kUint8; gdt = py::dtype::of<std::uint8_t>(); }
            else if (grid_dtype == "float16") { dt = GridDtype::kFloat16; gdt = py::dtype("float16"); }
            else throw py::value_error("grid_dtype must be 'uint8' or 'float16', got '" + grid_dtype + "'");
            const auto f32 = py::dtype::of<float>(), u8 = py::dtype::of<std::uint8_t>(),
                       i32 = py::dtype::of<std::int32_t>(), u64 = py::dtype::of<std::uint64_t>();
            struct Spec { const char* name; py::dtype dtype; std::vector<py::ssize_t> shape; bool required; void** slot; };
            BatchBuffers b;
            std::vector<Spec> specs = {
                {"obs", gdt, {n, p.obs_frames, g, g}, true, reinterpret_cast<void**>(&b.obs)},
                {"gt", gdt, {n, p.gt_frames, g, g}, false, reinterpret_cast<void**>(&b.gt)},
                {"state", f32, {n, p.state_dim()}, true, reinterpret_cast<void**>(&b.state)},
                {"reward", f32, {n}, true, reinterpret_cast<void**>(&b.reward)},
                {"terminated", u8, {n}, true, reinterpret_cast<void**>(&b.terminated)},
                {"truncated", u8, {n}, true, reinterpret_cast<void**>(&b.truncated)},
                {"info", i32, {n}, true, reinterpret_cast<void**>(&b.info)},
                {"min_dist", f32, {n}, true, reinterpret_cast<void**>(&b.min_dist)},
                {"swept", u8, {n}, false, reinterpret_cast<void**>(&b.swept)},
                {"final_obs", gdt, {n, p.obs_frames, g, g}, false, reinterpret_cast<void**>(&b.final_obs)},
                {"final_gt", gdt, {n, p.gt_frames, g, g}, false, reinterpret_cast<void**>(&b.final_gt)},
                {"final_state", f32, {n, p.state_dim()}, false, reinterpret_cast<void**>(&b.final_state)},
                {"episode_seed", u64, {n}, false, reinterpret_cast<void**>(&b.episode_seed)},
                {"episode_length", i32, {n}, false, reinterpret_cast<void**>(&b.episode_length)},
                {"episode_return", f32, {n}, false, reinterpret_cast<void**>(&b.episode_return)},
                {"episode_path_length", f32, {n}, false, reinterpret_cast<void**>(&b.episode_path_length)},
                {"episode_discomfort_steps", i32, {n}, false, reinterpret_cast<void**>(&b.episode_discomfort_steps)},
                {"episode_swept_collision", u8, {n}, false, reinterpret_cast<void**>(&b.episode_swept_collision)},
            };
            std::set<std::string> known;
            for (auto& s : specs) {
              known.insert(s.name);
              if (!arrays.contains(s.name) || arrays[s.name].is_none()) {
                if (s.required) throw py::value_error(std::string("buffer '") + s.name + "' is required");
                continue;
              }
              py::array a = arrays[s.name].cast<py::array>();
              check_buffer(a, s.dtype, s.shape, s.name);
              *s.slot = a.mutable_data();
            }
            for (auto item : arrays)
              if (!known.count(py::str(item.first))) throw py::value_error("unknown buffer '" + std::string(py::str(item.first)) + "'");
            w.env->set_buffers(b, dt);
            w.buffers = arrays;
          },
          py::arg("arrays"), py::arg("grid_dtype") = "uint8",
          "Registers the output arrays (kept alive by the env); writes the current observations.")
      .def_property(
          "autoreset", [](const PyBatchEnv& w) { return w.env->autoreset(); },
          [](PyBatchEnv& w, bool on) { w.env->set_autoreset(on); },
          "True: reset in the step that ends an episode (same-step); False: keep the final "
          "state and reset on the next step (next-step).")
      .def("reset", [](PyBatchEnv& w, std::uint64_t seed_base) {
             py::gil_scoped_release release;
             w.env->reset(seed_base);
           }, py::arg("seed_base"))
      .def("reset_env", [](PyBatchEnv& w, int i, std::uint64_t seed) { w.env->reset_env(i, seed); },
           py::arg("index"), py::arg("seed"))
      .def(
          "step",
          [](PyBatchEnv& w, const py::array& actions) {
            const py::ssize_t n = w.env->num_envs();
            if (!actions.dtype().is(py::dtype::of<float>()))
              throw py::type_error("actions.dtype should be float32, got " + std::string(py::str(actions.dtype())));
            if (actions.ndim() != 2 || actions.shape(0) != n || actions.shape(1) != 2)
              throw py::value_error("actions.shape should be (" + std::to_string(n) + ", 2), got " + shape_str(actions));
            if (!(actions.flags() & py::array::c_style)) throw py::value_error("actions must be C-contiguous");
            const float* a = static_cast<const float*>(actions.data());
            py::gil_scoped_release release;
            w.env->step(a);
          },
          py::arg("actions"), "Steps every env (GIL released); outputs go to the registered buffers.")
      .def(
          "orca_actions",
          [](PyBatchEnv& w, bool ground_truth, const py::dict& orca) {
            const RobotOrcaParams o = robot_orca_from(orca);
            py::array_t<float> out({static_cast<py::ssize_t>(w.env->num_envs()), py::ssize_t(2)});
            float* ptr = out.mutable_data();
            {
              py::gil_scoped_release release;
              w.env->orca_actions(ground_truth, o, ptr);
            }
            return out;
          },
          py::arg("ground_truth"), py::arg("params"),
          "Actions of the ORCA robot for every env: against all humans or only detected ones.")
      .def(
          "env_state",
          [](PyBatchEnv& w, int i) {
            if (i < 0 || i >= w.env->num_envs()) throw py::index_error("env index out of range");
            const CrowdEnv& e = w.env->env(i);
            const int h = e.num_humans();
            py::array_t<double> humans({h, 5});
            auto hv = humans.mutable_unchecked<2>();
            for (int k = 0; k < h; ++k) {
              hv(k, 0) = e.humans()[k].center.x();
              hv(k, 1) = e.humans()[k].center.y();
              hv(k, 2) = e.human_velocities()[k].x();
              hv(k, 3) = e.human_velocities()[k].y();
              hv(k, 4) = e.humans()[k].radius;
            }
            py::array_t<double> goals({h, 2});
            auto gv = goals.mutable_unchecked<2>();
            for (int k = 0; k < h; ++k) {
              gv(k, 0) = e.human_goals()[k].x();
              gv(k, 1) = e.human_goals()[k].y();
            }
            py::dict d;
            d["robot_position"] = py::make_tuple(e.robot_position().x(), e.robot_position().y());
            d["robot_velocity"] = py::make_tuple(e.robot_velocity().x(), e.robot_velocity().y());
            d["robot_heading"] = e.robot_heading();
            d["robot_radius"] = e.params().scenario.robot_radius;
            d["goal"] = py::make_tuple(e.goal().x(), e.goal().y());
            d["humans"] = humans;
            d["human_goals"] = goals;
            d["detected"] = py::array_t<std::uint8_t>(h, e.detected().data());
            d["last_seen_step"] = py::array_t<int>(h, e.last_seen_step().data());
            d["scan"] = py::array_t<float>(static_cast<py::ssize_t>(e.scan().size()), e.scan().data());
            d["step"] = e.step_count();
            d["seed"] = e.stats().seed;
            return d;
          },
          py::arg("index"), "A copy of env i's state (robot, goal, humans as (H, 5) x y vx vy r, ...).");
}
