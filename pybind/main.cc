// The one extension module, circlemetry._core. The package circlemetry re-exports it; see
// circlemetry/__init__.py and docs/python.md.
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "circlemetry/core/errors.h"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "circlemetry C++ core (bindings); import circlemetry instead.";
  m.attr("__version__") = CIRCLEMETRY_VERSION;
  // InputError is a std::invalid_argument; give Python a ValueError subclass with its name so
  // callers may catch either.
  py::register_exception<circlemetry::InputError>(m, "InputError", PyExc_ValueError);

  using namespace circlemetry::python;
  BindCamera(m);
  BindCameraIo(m);
  BindCameraExports(m);
  BindBoard(m);
  BindConic(m);
  BindEllipseFit(m);
  BindCircleImage(m);
  BindObservations(m);
  BindCalibrate(m);
  BindCirclePose(m);
  BindGearSpec(m);
  BindGearMeasurement(m);
  BindPresets(m);
  BindSynth(m);
  BindParallel(m);
  BindImageIo(m);
}
