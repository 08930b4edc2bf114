// pas._core: the private compiled module. Thin bindings only; see python/pas for the API.
#include <pybind11/pybind11.h>

void init_orca(pybind11::module_& m);
void init_env(pybind11::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "pas compiled core: ORCA, laser, occupancy grids and the batched crowd env";
  init_orca(m);
  init_env(m);
}
