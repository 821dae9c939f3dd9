// Detections handed to calibration (observations.h) and the circle-grid detector
// (circle_grid_detector.h).
#include "circlemetry/calib/observations.h"

#include "bindings.h"
#include "circlemetry/calib/circle_grid_detector.h"
#include "helpers.h"

namespace circlemetry::python {

void BindObservations(py::module_& m) {
  py::class_<CircleObservation> circle(m, "CircleObservation",
                                       "One detected circle: board index (row·cols + col), "
                                       "measured centre px, fitted ellipse, fit RMS, and its "
                                       "weight (mrcal's convention: σ = σ_unit / weight).");
  circle.def_readonly("index", &CircleObservation::index)
      .def_property_readonly("center_px",
                             [](const CircleObservation& c) { return ToArray(c.center_px); })
      .def_readonly("ellipse", &CircleObservation::ellipse)
      .def_readonly("fit_rms_px", &CircleObservation::fit_rms_px)
      .def_readonly("num_edge_points", &CircleObservation::num_edge_points)
      .def_readonly("weight", &CircleObservation::weight);
  SetFields(circle, {"index", "center_px", "ellipse", "fit_rms_px", "num_edge_points", "weight"});

  py::class_<ViewObservations> view(m, "ViewObservations", R"doc(
The circles found in one view: board indices (N,) and measured centres (N, 2) px, sorted by index.
Build one from any detector's output to calibrate with it. ``weights`` (N,), optional, scale each
observation's residual as mrcal does (σ_i = σ / w_i; e.g. 0.5 per decimation level of a corner
detector); finite and > 0. The zhang method ignores them.

>>> v = ViewObservations([0, 1, 2], [[10.0, 20.0], [30.0, 20.0], [50.0, 20.0]], (640, 480), "a.png")
>>> v.indices, v.centers_px.shape
(array([0, 1, 2]), (3, 2))
)doc");
  view.def(py::init([](py::object indices, py::object centers, std::pair<int, int> image_size,
                       const std::string& source, py::object weights) {
             const auto pts = ToPoints2(centers, "centers_px");
             const auto idx =
                 py::array_t<int, py::array::c_style | py::array::forcecast>::ensure(indices);
             if (!idx || idx.ndim() != 1) ThrowValueError("indices: expected a 1-D integer array");
             if (static_cast<size_t>(idx.size()) != pts.size()) {
               ThrowValueError("indices: " + std::to_string(idx.size()) + " indices for " +
                               std::to_string(pts.size()) + " centers_px");
             }
             if (image_size.first <= 0 || image_size.second <= 0) {
               ThrowValueError("image_size: must be positive (width, height)");
             }
             std::vector<double> w;
             if (!weights.is_none()) {
               w = ToDoubleVector(weights, "weights");
               if (w.size() != pts.size()) {
                 ThrowValueError("weights: " + std::to_string(w.size()) + " weights for " +
                                 std::to_string(pts.size()) + " centers_px");
               }
               for (size_t i = 0; i < w.size(); ++i) {
                 if (!(w[i] > 0.0) || !std::isfinite(w[i])) {
                   ThrowValueError("weights: weight " + std::to_string(i) +
                                   " must be finite and > 0 (leave an outlier out instead)");
                 }
               }
             }
             ViewObservations v;
             v.source = source;
             v.image_width = image_size.first;
             v.image_height = image_size.second;
             for (size_t i = 0; i < pts.size(); ++i) {
               CircleObservation c;
               c.index = idx.data()[i];
               if (c.index < 0)
                 ThrowValueError("indices: negative index " + std::to_string(c.index));
               if (i > 0 && c.index <= v.circles.back().index) {
                 ThrowValueError("indices: must be strictly increasing");
               }
               c.center_px = pts[i];
               if (!w.empty()) c.weight = w[i];
               v.circles.push_back(c);
             }
             return v;
           }),
           py::arg("indices"), py::arg("centers_px"), py::arg("image_size"),
           py::arg("source") = "view", py::arg("weights") = py::none());
  view.def_readonly("source", &ViewObservations::source)
      .def_property_readonly(
          "image_size",
          [](const ViewObservations& v) { return py::make_tuple(v.image_width, v.image_height); })
      .def_readonly("circles", &ViewObservations::circles)
      .def_property_readonly("indices",
                             [](const ViewObservations& v) {
                               py::array_t<int64_t> out(static_cast<py::ssize_t>(v.circles.size()));
                               for (size_t i = 0; i < v.circles.size(); ++i)
                                 out.mutable_data()[i] = v.circles[i].index;
                               return out;
                             })
      .def_property_readonly("centers_px",
                             [](const ViewObservations& v) {
                               std::vector<Eigen::Vector2d> pts;
                               for (const auto& c : v.circles) pts.push_back(c.center_px);
                               return FromPoints2(pts);
                             })
      .def_property_readonly("weights", [](const ViewObservations& v) {
        py::array_t<double> out(static_cast<py::ssize_t>(v.circles.size()));
        for (size_t i = 0; i < v.circles.size(); ++i) out.mutable_data()[i] = v.circles[i].weight;
        return out;
      });
  view.def("__len__", [](const ViewObservations& v) { return v.circles.size(); });
  SetFields(view, {"source", "image_size", "indices", "centers_px", "weights"});

  py::class_<DetectionResult> det(m, "Detection", R"doc(
Result of detect_circle_grid. ``status``: "ok", "not_found", "partial", "ambiguous_ordering" or
"board_mismatch"; ``message`` names the view and the reason; ``observations`` holds the labelled
circles (ok and partial).
)doc");
  det.def_property_readonly("status", [](const DetectionResult& d) { return ToString(d.status); })
      .def_readonly("message", &DetectionResult::message)
      .def_readonly("observations", &DetectionResult::observations)
      .def_readonly("orientation_by_rule", &DetectionResult::orientation_by_rule)
      .def_property_readonly(
          "circles_recovered", [](const DetectionResult& d) { return d.stats.circles_recovered; },
          "Circles the coarse stage missed and the lattice prediction found (docs/detection.md).")
      .def_property_readonly("time_ms",
                             [](const DetectionResult& d) { return d.stats.time_total_ms; })
      .def_property_readonly("ok", &DetectionResult::ok);
  SetFields(det, {"status", "message", "observations", "orientation_by_rule", "circles_recovered"});

  auto options_from = [](int downscale, bool parallel) {
    if (downscale < 0) ThrowValueError("downscale: must be >= 0 (0 = automatic)");
    DetectorOptions options;
    options.blobs.downscale = downscale;
    options.parallel = parallel;
    return options;
  };
  m.def(
      "detect_circle_grid",
      [options_from](py::object image, const BoardSpec& board, const std::string& source,
                     int downscale, bool parallel) {
        const ImageView view = ImageAsMat(image, "image");
        const DetectorOptions options = options_from(downscale, parallel);
        py::gil_scoped_release release;
        return DetectCircleGrid(view.mat, board, options, source);
      },
      py::arg("image"), py::arg("board"), py::arg("source") = "image", py::arg("downscale") = 0,
      py::arg("parallel") = true,
      R"doc(Find and label the board's circles in a grayscale uint8/uint16 H×W image (no copy).

Each centre is the fitted ellipse centre of the circle's sub-pixel edge, in OpenCV pixels.
Failure is a status with a message; a bad image raises ValueError.

>>> board = BoardSpec(rows=4, cols=5, spacing_mm=10.0, diameter_mm=5.0)
>>> det = detect_circle_grid(np.full((100, 100), 200, np.uint8), board)
>>> det.ok, det.status
(False, 'not_found')
)doc");
  m.def(
      "detect_circle_grids",
      [options_from](const std::vector<py::object>& images, const BoardSpec& board,
                     std::vector<std::string> sources, int downscale, bool parallel) {
        std::vector<ImageView> views;
        for (size_t i = 0; i < images.size(); ++i) {
          views.push_back(ImageAsMat(images[i], ("images[" + std::to_string(i) + "]").c_str()));
        }
        if (sources.empty()) {
          for (size_t i = 0; i < images.size(); ++i)
            sources.push_back("image " + std::to_string(i));
        }
        if (sources.size() != images.size()) ThrowValueError("sources: one name per image");
        const DetectorOptions options = options_from(downscale, parallel);
        std::vector<DetectionResult> out(views.size());
        py::gil_scoped_release release;
        for (size_t i = 0; i < views.size(); ++i) {
          out[i] = DetectCircleGrid(views[i].mat, board, options, sources[i]);
        }
        return out;
      },
      py::arg("images"), py::arg("board"), py::arg("sources") = std::vector<std::string>{},
      py::arg("downscale") = 0, py::arg("parallel") = true,
      "detect_circle_grid on each image, in one call without the GIL.\n\n"
      ">>> [d.status for d in detect_circle_grids([np.zeros((50, 50), np.uint8)], BoardSpec())]\n"
      "['not_found']");
}

}  // namespace circlemetry::python
