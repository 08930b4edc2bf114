// Bindings of the laser, the grid builder and the batched crowd env. Parameters arrive as
// nested dicts (made by pas.config); every key is checked so a typo fails loudly.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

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
  // Reads d[key] into out when present; an enum field takes one of rule.choices.
  template <typename T>
  void get(const char* key, T& out, const ParamRule& rule) {
    seen_.insert(key);
    if (!d_.contains(key)) return;
    py::object value = d_[key];
    if constexpr (std::is_enum_v<T>) {
      const std::string name = cast<std::string>(key, value);
      for (int k = 0; k < rule.num_choices; ++k) {
        if (name == rule.choices[k]) {
          out = static_cast<T>(k);
          return;
        }
      }
      throw py::value_error(prefix_ + key + " must be " + rule.text() + ", got '" + name + "'");
    } else {
      out = cast<T>(key, value);
    }
  }
  // d[key] as it is (None when absent), for a field outside the parameter table.
  py::object raw(const char* key) {
    seen_.insert(key);
    return d_.contains(key) ? py::object(d_[key]) : py::object(py::none());
  }
  py::dict sub(const char* key) {
    seen_.insert(key);
    if (!d_.contains(key)) return py::dict();
    return d_[key].cast<py::dict>();
  }
  void finish() const {
    for (auto item : d_) {
      const std::string k = py::str(item.first);
      if (!seen_.count(k)) throw py::value_error("unknown parameter " + prefix_ + k);
    }
  }

 private:
  template <typename T>
  T cast(const char* key, const py::object& value) const {
    try {
      return value.cast<T>();
    } catch (const py::cast_error&) {
      throw py::type_error(prefix_ + key + " has the wrong type: " +
                           std::string(py::str(py::type::handle_of(value).attr("__name__"))));
    }
  }

  py::dict d_;
  std::string prefix_;
  std::set<std::string> seen_;
};

// Reads the fields of one parameter table (for_each_field) from a dict; unknown keys fail.
template <typename Params>
void read_fields(DictReader& r, Params& p) {
  Params::for_each_field(p, [&r](const char* key, auto& field, const ParamRule& rule) {
    r.get(key, field, rule);
  });
}

template <typename Params>
Params section_from(const py::dict& d, const char* prefix) {
  Params p;
  DictReader r(d, prefix);
  read_fields(r, p);
  r.finish();
  p.validate();
  return p;
}

// scenario.obstacles: a sequence of polygons, each a sequence of (x, y) pairs.
std::vector<Polygon> polygons_of(const py::handle& obj) {
  std::vector<Polygon> out;
  if (obj.is_none()) return out;
  const auto fail = [](const std::string& where, const char* what) {
    throw py::type_error("scenario.obstacles" + where + " must be " + what);
  };
  if (!py::isinstance<py::sequence>(obj) || py::isinstance<py::str>(obj))
    fail("", "a list of polygons, each a list of [x, y] vertices");
  const auto polys = py::reinterpret_borrow<py::sequence>(obj);
  for (std::size_t k = 0; k < polys.size(); ++k) {
    const std::string at = "[" + std::to_string(k) + "]";
    py::object poly = polys[k];
    if (!py::isinstance<py::sequence>(poly) || py::isinstance<py::str>(poly))
      fail(at, "a list of [x, y] vertices");
    const auto verts = py::reinterpret_borrow<py::sequence>(poly);
    Polygon p;
    for (std::size_t i = 0; i < verts.size(); ++i) {
      py::object v = verts[i];
      const std::string where = at + "[" + std::to_string(i) + "]";
      if (!py::isinstance<py::sequence>(v) || py::len(v) != 2) fail(where, "a pair [x, y]");
      const auto xy = py::reinterpret_borrow<py::sequence>(v);
      try {
        p.emplace_back(xy[0].cast<double>(), xy[1].cast<double>());
      } catch (const py::cast_error&) {
        fail(where, "a pair of numbers [x, y]");
      }
    }
    out.push_back(std::move(p));
  }
  return out;
}

ScenarioParams scenario_from(const py::dict& d) {
  ScenarioParams p;
  DictReader r(d, "scenario.");
  read_fields(r, p);
  p.obstacles = polygons_of(r.raw("obstacles"));
  r.finish();
  p.validate();
  return p;
}

LaserParams laser_from(const py::dict& d) { return section_from<LaserParams>(d, "laser."); }
GridParams grid_from(const py::dict& d) { return section_from<GridParams>(d, "grid."); }
RobotOrcaParams robot_orca_from(const py::dict& d) {
  return section_from<RobotOrcaParams>(d, "robot_orca.");
}

EnvParams env_from(const py::dict& d) {
  EnvParams p;
  DictReader r(d, "");
  p.scenario = scenario_from(r.sub("scenario"));
  p.laser = laser_from(r.sub("laser"));
  p.grid = grid_from(r.sub("grid"));
  p.detector = section_from<DetectorParams>(r.sub("detector"), "detector.");
  p.tracker = section_from<TrackerParams>(r.sub("tracker"), "tracker.");
  read_fields(r, p);
  r.finish();
  p.validate();
  return p;
}

// {key: (default, lo, hi, lo_open, choices)} of one table: the defaults of the C++ struct and
// the bounds its validation uses (None: no bound / not a choice).
template <typename Params>
void add_spec(py::dict& out) {
  const Params defaults{};
  Params::for_each_field(defaults, [&out](const char* key, const auto& value,
                                          const ParamRule& rule) {
    using T = std::decay_t<decltype(value)>;
    py::object fallback, lo = py::none(), hi = py::none(), choices = py::none();
    if constexpr (std::is_enum_v<T>) {
      fallback = py::str(rule.choices[static_cast<int>(value)]);
      py::tuple names(rule.num_choices);
      for (int k = 0; k < rule.num_choices; ++k) names[k] = py::str(rule.choices[k]);
      choices = names;
    } else {
      fallback = py::cast(value);
      auto bound = [](double v) -> py::object {
        if (std::isinf(v)) return py::none();
        if constexpr (std::is_integral_v<T>) return py::int_(static_cast<long long>(v));
        return py::float_(v);
      };
      lo = bound(rule.lo);
      hi = bound(rule.hi);
    }
    out[key] = py::make_tuple(fallback, lo, hi, rule.lo_open, choices);
  });
}

py::dict env_param_spec() {
  py::dict out, scenario, laser, grid, detector, tracker;
  add_spec<ScenarioParams>(scenario);
  // Outside the table: polygons, none by default.
  scenario["obstacles"] = py::make_tuple(py::tuple(), py::none(), py::none(), false, py::none());
  add_spec<LaserParams>(laser);
  add_spec<GridParams>(grid);
  add_spec<DetectorParams>(detector);
  add_spec<TrackerParams>(tracker);
  out["scenario"] = scenario;
  out["laser"] = laser;
  out["grid"] = grid;
  out["detector"] = detector;
  out["tracker"] = tracker;
  add_spec<EnvParams>(out);
  return out;
}

py::dict robot_orca_param_spec() {
  py::dict out;
  add_spec<RobotOrcaParams>(out);
  return out;
}

// ---- arrays -----------------------------------------------------------------------------------

std::string shape_str(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// (N, 2) float32, C-contiguous: the actions of BatchEnv::step and orca_shield.
void check_actions(const py::array& actions, py::ssize_t n) {
  if (!actions.dtype().is(py::dtype::of<float>()))
    throw py::type_error("actions.dtype should be float32, got " + std::string(py::str(actions.dtype())));
  if (actions.ndim() != 2 || actions.shape(0) != n || actions.shape(1) != 2)
    throw py::value_error("actions.shape should be (" + std::to_string(n) + ", 2), got " + shape_str(actions));
  if (!(actions.flags() & py::array::c_style)) throw py::value_error("actions must be C-contiguous");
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

// ---- output buffers (kBatchBuffers of batch_env.h) --------------------------------------------

const char* type_name(BufferType t) {
  switch (t) {
    case BufferType::kGrid: return "grid";
    case BufferType::kFloat32: return "float32";
    case BufferType::kUint8: return "uint8";
    case BufferType::kInt32: return "int32";
    case BufferType::kUint64: return "uint64";
  }
  throw std::logic_error("unknown BufferType");
}

py::dtype dtype_of(BufferType t) {
  switch (t) {
    case BufferType::kFloat32: return py::dtype::of<float>();
    case BufferType::kUint8: return py::dtype::of<std::uint8_t>();
    case BufferType::kInt32: return py::dtype::of<std::int32_t>();
    case BufferType::kUint64: return py::dtype::of<std::uint64_t>();
    case BufferType::kGrid: break;  // the caller's grid dtype
  }
  throw std::logic_error("the grid dtype is chosen by set_buffers");
}

// Dimension names, as pas.sim.envs.make_buffers resolves them.
py::tuple shape_names(BufferShape s) {
  switch (s) {
    case BufferShape::kObsStack: return py::make_tuple("num_envs", "obs_frames", "size", "size");
    case BufferShape::kGtStack: return py::make_tuple("num_envs", "gt_frames", "size", "size");
    case BufferShape::kState: return py::make_tuple("num_envs", "state_dim");
    case BufferShape::kPerEnv: return py::make_tuple("num_envs");
  }
  throw std::logic_error("unknown BufferShape");
}

std::vector<py::ssize_t> shape_of(BufferShape s, py::ssize_t n, const EnvParams& p) {
  const py::ssize_t g = p.grid.size;
  switch (s) {
    case BufferShape::kObsStack: return {n, p.obs_frames, g, g};
    case BufferShape::kGtStack: return {n, p.gt_frames, g, g};
    case BufferShape::kState: return {n, p.state_dim()};
    case BufferShape::kPerEnv: return {n};
  }
  throw std::logic_error("unknown BufferShape");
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
  m.def("env_param_spec", &env_param_spec,
        "Every env parameter the core reads, nested like the dict it takes: "
        "{key: (default, lo, hi, lo_open, choices)} (None: no bound / not a choice). "
        "Cross-field rules (max >= min) are not listed.");
  m.def("robot_orca_param_spec", &robot_orca_param_spec,
        "The same for the robot ORCA parameters of BatchEnv.orca_actions.");
  py::list buffers;
  for (const BufferSlot& slot : kBatchBuffers)
    buffers.append(py::make_tuple(slot.name, type_name(slot.type), shape_names(slot.shape),
                                  slot.required));
  m.attr("BATCH_BUFFERS") = py::tuple(buffers);  // (name, dtype or "grid", dims, required)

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
            const py::ssize_t n = w.env->num_envs();
            GridDtype dt;
            py::dtype gdt;
            if (grid_dtype == "uint8") {
              dt = GridDtype::kUint8;
              gdt = py::dtype::of<std::uint8_t>();
            } else if (grid_dtype == "float16") {
              dt = GridDtype::kFloat16;
              gdt = py::dtype("float16");
            } else {
              throw py::value_error("grid_dtype must be 'uint8' or 'float16', got '" +
                                    grid_dtype + "'");
            }
            std::set<std::string> known;
            BatchBuffers b;
            for (const BufferSlot& slot : kBatchBuffers) {
              known.insert(slot.name);
              if (!arrays.contains(slot.name) || arrays[slot.name].is_none()) {
                if (slot.required)
                  throw py::value_error(std::string("buffer '") + slot.name + "' is required");
                continue;
              }
              py::array a = arrays[slot.name].cast<py::array>();
              check_buffer(a, slot.type == BufferType::kGrid ? gdt : dtype_of(slot.type),
                           shape_of(slot.shape, n, p), slot.name);
              slot.assign(b, a.mutable_data());
            }
            for (auto item : arrays)
              if (!known.count(py::str(item.first)))
                throw py::value_error("unknown buffer '" + std::string(py::str(item.first)) +
                                      "'");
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
            check_actions(actions, n);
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
          "orca_shield",
          [](PyBatchEnv& w, const py::array& actions, const py::dict& orca) {
            const py::ssize_t n = w.env->num_envs();
            check_actions(actions, n);
            const RobotOrcaParams o = robot_orca_from(orca);
            py::array_t<float> out({n, py::ssize_t(2)});
            float* ptr = out.mutable_data();
            const float* a = static_cast<const float*>(actions.data());
            {
              py::gil_scoped_release release;
              w.env->orca_shield(a, o, ptr);
            }
            return out;
          },
          py::arg("actions"), py::arg("params"),
          "The obs-orca shield of every env's action (holonomic, (N, 2) float32 velocities): the "
          "velocity obs-orca's ORCA step chooses with that action as its preferred velocity.")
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
            const auto& dets = e.detections();
            py::array_t<double> detections({static_cast<py::ssize_t>(dets.size()), py::ssize_t{4}});
            auto dv = detections.mutable_unchecked<2>();
            for (py::ssize_t k = 0; k < dv.shape(0); ++k) {
              dv(k, 0) = dets[k].disk.center.x();
              dv(k, 1) = dets[k].disk.center.y();
              dv(k, 2) = dets[k].disk.radius;
              dv(k, 3) = dets[k].id;
            }
            d["detections"] = detections;
            d["last_seen_step"] = py::array_t<int>(h, e.last_seen_step().data());
            d["scan"] = py::array_t<float>(static_cast<py::ssize_t>(e.scan().size()), e.scan().data());
            d["step"] = e.step_count();
            d["seed"] = e.stats().seed;
            d["robot_visible"] = e.robot_visible();
            d["layout"] = kLayoutNames[static_cast<int>(e.layout())];  // this episode's
            py::list walls;
            for (const Polygon& poly : e.walls().polygons()) {
              py::array_t<double> w({static_cast<py::ssize_t>(poly.size()), py::ssize_t{2}});
              auto wv = w.mutable_unchecked<2>();
              for (py::ssize_t k = 0; k < wv.shape(0); ++k) {
                wv(k, 0) = poly[k].x();
                wv(k, 1) = poly[k].y();
              }
              walls.append(w);
            }
            d["walls"] = walls;
            const auto& wps = e.waypoints();
            py::array_t<double> waypoints({static_cast<py::ssize_t>(wps.size()), py::ssize_t{2}});
            auto pv = waypoints.mutable_unchecked<2>();
            for (py::ssize_t k = 0; k < pv.shape(0); ++k) {
              pv(k, 0) = wps[k].x();
              pv(k, 1) = wps[k].y();
            }
            d["waypoints"] = waypoints;
            const std::vector<std::uint8_t> seen = e.walls_seen();
            d["walls_seen"] = py::array_t<std::uint8_t>(static_cast<py::ssize_t>(seen.size()),
                                                        seen.data());
            const DetectorParams& lv = e.detector_levels();
            py::dict levels;
            levels["miss_prob"] = lv.miss_prob;
            levels["false_positives"] = lv.false_positives;
            levels["position_noise"] = lv.position_noise;
            levels["latency_steps"] = lv.latency_steps;
            d["detector_levels"] = levels;
            return d;
          },
          py::arg("index"), "A copy of env i's state (robot, goal, humans as (H, 5) x y vx vy r, detections of O_t as (D, 4) x y r human (-1: phantom), whether the humans see the robot, the episode's detector levels, the episode's layout (with scenario.layout_mix, the one drawn), its walls as (K, 2) vertex arrays, the route's waypoints (W, 2), walls_seen (per wall: hit by the laser this step), ...).");
}
