// The process-wide thread count of circlemetry's parallel stages (core/parallel.h).
#include "circlemetry/core/parallel.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindParallel(py::module_& m) {
  m.def(
      "set_threads", [](int n) { SetDefaultThreadCount(ToThreads(n, "n")); }, py::arg("n"),
      R"doc(Set how many threads circlemetry's parallel stages use when a call does not say
(``threads=0``, the default of measure_gear, calibrate_views and calibrate; rendering always):
``n`` ≥ 1, or 0 for all hardware threads (the initial setting). Process-wide, like the CLIs'
``--threads``. Results do not depend on it; set 1 when you run calls in parallel Python threads
yourself. OpenCV's own threads (cv2.setNumThreads) are not affected.

>>> set_threads(1); get_threads()
1
>>> set_threads(0)  # back to all hardware threads
)doc");
  m.def("get_threads", &DefaultThreadCount,
        R"doc(The threads a parallel stage uses when a call does not say: the set_threads value, or
the number of hardware threads this process may use.

>>> get_threads() >= 1
True
)doc");
}

}  // namespace circlemetry::python
