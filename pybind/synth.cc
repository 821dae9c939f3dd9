// The synthetic generators (synth/board_scene.h, synth/gear_scene.h): poses, rendered images with
// their exact truth.
#include "bindings.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/gear_scene.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

using synth::RigidPose;

synth::ImagingOptions Imaging(double blur_px, double noise_dn, int bit_depth, uint64_t seed) {
  if (!(blur_px >= 0.0)) ThrowValueError("blur_px: must be >= 0");
  if (!(noise_dn >= 0.0)) ThrowValueError("noise_dn: must be >= 0");
  if (bit_depth != 8 && bit_depth != 16) ThrowValueError("bit_depth: must be 8 or 16");
  synth::ImagingOptions o;
  o.blur_sigma_px = blur_px;
  o.read_noise_dn = noise_dn;
  o.bit_depth = bit_depth;
  o.seed = seed;
  return o;
}

}  // namespace

void BindSynth(py::module_& m) {
  py::class_<RigidPose> pose(m, "RigidPose", R"doc(
A rigid transform a_from_b: p_a = R p_b + t (t in mm). Synthetic scenes use camera_from_board and
camera_from_gear.

>>> p = RigidPose.from_rvec_tvec([0.0, 0.0, 0.0], [0.0, 0.0, 500.0])
>>> p.apply([[1.0, 2.0, 0.0]])
array([[  1.,   2., 500.]])
)doc");
  pose.def(py::init([](py::object R, py::object t) {
             return RigidPose{ToRotation(R, "R"), ToVector3(t, "t")};
           }),
           py::arg("R"), py::arg("t"));
  pose.def_static(
      "from_rvec_tvec",
      [](py::object rvec, py::object tvec) {
        return RigidPose::FromRvecTvec(ToVector3(rvec, "rvec"), ToVector3(tvec, "tvec"));
      },
      py::arg("rvec"), py::arg("tvec"),
      "From OpenCV's Rodrigues rvec and tvec.\n\n"
      ">>> RigidPose.from_rvec_tvec([0, 0, np.pi / 2], [0, 0, 0]).apply([[1.0, 0, 0]]).round(12) + "
      "0.0\n"
      "array([[0., 1., 0.]])");
  pose.def_property_readonly("R", [](const RigidPose& p) {
    py::array_t<double> out({py::ssize_t{3}, py::ssize_t{3}});
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out.mutable_at(r, c) = p.R(r, c);
    return out;
  });
  pose.def_property_readonly("t", [](const RigidPose& p) { return ToArray(p.t); });
  pose.def_property_readonly("rvec", [](const RigidPose& p) { return ToArray(p.Rvec()); });
  pose.def("inverse", &RigidPose::Inverse,
           "b_from_a of a_from_b.\n\n"
           ">>> RigidPose.from_rvec_tvec([0.1, 0.2, 0.3], [1, 2, 3]).inverse().apply([[1, 2, "
           "3]]).round(12) + 0.0\n"
           "array([[0., 0., 0.]])");
  pose.def(
      "apply",
      [](const RigidPose& p, py::object points) {
        auto pts = ToPoints3(points, "points");
        for (auto& q : pts) q = p * q;
        return FromPoints3(pts);
      },
      py::arg("points"),
      "R p + t for points (N, 3).\n\n"
      ">>> RigidPose(np.eye(3), [0, 0, 10]).apply([[1.0, 2.0, 3.0]])\narray([[ 1.,  2., 13.]])");
  SetFields(pose, {"R", "t"});

  py::class_<synth::BoardViewTruth> bt(m, "BoardViewTruth", R"doc(
Exact truth of a rendered board view: camera_from_board, the distorted images of the true circle
centres (N, 2), the centres of the circles' distorted images (what a contour fit measures) and
their area centroids.
)doc");
  bt.def_readonly("camera_from_board", &synth::BoardViewTruth::camera_from_board)
      .def_property_readonly(
          "centers_px", [](const synth::BoardViewTruth& t) { return FromPoints2(t.centers_px); })
      .def_property_readonly(
          "ellipse_centers_px",
          [](const synth::BoardViewTruth& t) { return FromPoints2(t.ellipse_centers_px); })
      .def_property_readonly("area_centroids_px", [](const synth::BoardViewTruth& t) {
        return FromPoints2(t.area_centroids_px);
      });
  SetFields(bt, {"camera_from_board", "centers_px", "ellipse_centers_px", "area_centroids_px"});

  m.def(
      "sample_board_poses",
      [](const Camera& camera, const BoardSpec& board, int n, uint64_t seed, double max_tilt_deg,
         double fill) {
        if (n < 1) ThrowValueError("n: must be >= 1");
        synth::BoardPoseSamplingOptions o;
        o.max_tilt_deg = ToFinite(max_tilt_deg, "max_tilt_deg");
        o.fill = ToFinite(fill, "fill");
        py::gil_scoped_release release;
        return synth::SampleBoardPoses(camera, board, n, seed, o);
      },
      py::arg("camera"), py::arg("board"), py::arg("n"), py::arg("seed") = 0,
      py::arg("max_tilt_deg") = 45.0, py::arg("fill") = 0.6,
      R"doc(n random board poses (camera_from_board) with every circle inside the image,
deterministic in seed.

>>> cam = preset_camera("paper_mild_quarter")
>>> len(sample_board_poses(cam, BoardSpec(), 3, seed=1))
3
)doc");
  m.def(
      "compute_board_truth",
      [](const Camera& camera, const BoardSpec& board, const RigidPose& pose) {
        py::gil_scoped_release release;
        return synth::ComputeBoardTruth(camera, board, pose);
      },
      py::arg("camera"), py::arg("board"), py::arg("pose"),
      R"doc(The exact truth of a board view without rendering it: images of the true centres and
centres of the distorted images (contour-fit estimator), e.g. to calibrate on ideal detections.

>>> cam = preset_camera("paper_mild_quarter")
>>> board = BoardSpec(rows=4, cols=5, spacing_mm=10.0, diameter_mm=5.0)
>>> t = compute_board_truth(cam, board, sample_board_poses(cam, board, 1)[0])
>>> t.centers_px.shape
(20, 2)
)doc");
  m.def(
      "render_board_view",
      [](const Camera& camera, const BoardSpec& board, const RigidPose& pose, double blur_px,
         double noise_dn, int bit_depth, uint64_t seed, int view_index) {
        synth::BoardRenderOptions o;
        o.imaging = Imaging(blur_px, noise_dn, bit_depth, seed);
        synth::BoardView view;
        {
          py::gil_scoped_release release;
          view = synth::RenderBoardView(camera, board, pose, o, view_index);
        }
        return py::make_tuple(MatToArray(view.image), view.truth);
      },
      py::arg("camera"), py::arg("board"), py::arg("pose"), py::arg("blur_px") = 0.7,
      py::arg("noise_dn") = 0.0, py::arg("bit_depth") = 8, py::arg("seed") = 0,
      py::arg("view_index") = 0,
      R"doc(Render a board view (exact area coverage, blur, noise, quantisation) and its truth:
returns (image H×W uint8/uint16, BoardViewTruth).

>>> cam = preset_camera("paper_mild_quarter").rescaled(0.25)
>>> board = BoardSpec(rows=4, cols=5, spacing_mm=10.0, diameter_mm=5.0)
>>> image, truth = render_board_view(cam, board, sample_board_poses(cam, board, 1)[0])
>>> image.shape, image.dtype, truth.centers_px.shape
((438, 576), dtype('uint8'), (20, 2))
)doc");

  py::class_<synth::GearOccluder> occ(
      m, "GearOccluder",
      "A plate hiding a fraction of the gear's rim (synth).\n\n"
      ">>> GearOccluder(fraction=0.2, start_deg=30.0).fraction\n0.2");
  DefKeywordInit(
      occ,
      [](const synth::GearOccluder& o) {
        if (!(o.fraction >= 0.0 && o.fraction < 1.0))
          ThrowValueError("GearOccluder: fraction must be in [0, 1)");
      },
      "GearOccluder(fraction=, start_deg=, ...)");
  occ.def_readwrite("fraction", &synth::GearOccluder::fraction)
      .def_readwrite("start_deg", &synth::GearOccluder::start_deg)
      .def_readwrite("inner_radius_factor", &synth::GearOccluder::inner_radius_factor)
      .def_readwrite("outer_margin_mm", &synth::GearOccluder::outer_margin_mm)
      .def_readwrite("gap_mm", &synth::GearOccluder::gap_mm);
  SetFields(occ, {"fraction", "start_deg", "inner_radius_factor", "outer_margin_mm", "gap_mm"});

  py::class_<synth::GearFrameTruth> gt(m, "GearFrameTruth", R"doc(
Exact truth of a rendered gear frame: camera_from_gear, addendum-circle centre (mm) and axis
(n_z > 0) in the camera frame, the distorted image of the true centre, the tip corners and their
visibility, the addendum conic/ellipse in ideal pixels, the tilt.
)doc");
  gt.def_readonly("camera_from_gear", &synth::GearFrameTruth::camera_from_gear)
      .def_property_readonly("center_mm",
                             [](const synth::GearFrameTruth& t) { return ToArray(t.center_mm); })
      .def_property_readonly("normal",
                             [](const synth::GearFrameTruth& t) { return ToArray(t.normal); })
      .def_property_readonly("center_px",
                             [](const synth::GearFrameTruth& t) { return ToArray(t.center_px); })
      .def_property_readonly(
          "tip_corners_px",
          [](const synth::GearFrameTruth& t) { return FromPoints2(t.tip_corners_px); })
      .def_property_readonly(
          "tip_corner_visible",
          [](const synth::GearFrameTruth& t) {
            py::array_t<bool> out(static_cast<py::ssize_t>(t.tip_corner_visible.size()));
            for (size_t i = 0; i < t.tip_corner_visible.size(); ++i)
              out.mutable_data()[i] = t.tip_corner_visible[i];
            return out;
          })
      .def_readonly("addendum_conic_ideal", &synth::GearFrameTruth::addendum_conic_ideal)
      .def_readonly("addendum_ellipse_ideal", &synth::GearFrameTruth::addendum_ellipse_ideal)
      .def_readonly("tilt_deg", &synth::GearFrameTruth::tilt_deg);
  SetFields(gt, {"camera_from_gear", "center_mm", "normal", "center_px", "tip_corners_px",
                 "tip_corner_visible", "addendum_ellipse_ideal", "tilt_deg"});

  m.def(
      "sample_gear_poses",
      [](const Camera& camera, const GearSpec& gear, int n, uint64_t seed, double distance_mm,
         double tilt_deg, double tilt_jitter_deg) {
        if (n < 1) ThrowValueError("n: must be >= 1");
        synth::GearPoseSamplingOptions o;
        o.distance_mm = ToFinite(distance_mm, "distance_mm");
        o.tilt_deg = ToFinite(tilt_deg, "tilt_deg");
        o.tilt_jitter_deg = ToFinite(tilt_jitter_deg, "tilt_jitter_deg");
        py::gil_scoped_release release;
        return synth::SampleGearPoses(camera, gear, n, seed, o);
      },
      py::arg("camera"), py::arg("gear"), py::arg("n"), py::arg("seed") = 0,
      py::arg("distance_mm") = 800.0, py::arg("tilt_deg") = 0.0, py::arg("tilt_jitter_deg") = 0.0,
      R"doc(n random gear poses (camera_from_gear) with the gear inside the image.

>>> len(sample_gear_poses(preset_camera("paper_mild_quarter"), GearSpec(), 2, seed=3))
2
)doc");
  m.def(
      "gear_pose",
      [](double tilt_deg, double azimuth_deg, double phase_deg, py::object center_mm) {
        return synth::GearPose(tilt_deg, azimuth_deg, phase_deg, ToVector3(center_mm, "center_mm"));
      },
      py::arg("tilt_deg"), py::arg("azimuth_deg"), py::arg("phase_deg"), py::arg("center_mm"),
      "camera_from_gear with the axis tilted by tilt_deg towards azimuth_deg, the teeth turned by "
      "phase_deg and the addendum centre at center_mm.\n\n"
      ">>> gear_pose(10.0, 0.0, 0.0, [0.0, 0.0, 800.0]).t.shape\n(3,)");
  m.def(
      "render_gear_frame",
      [](const Camera& camera, const GearSpec& gear, const RigidPose& pose,
         const synth::GearOccluder& occluder, double blur_px, double noise_dn, int bit_depth,
         uint64_t seed, int frame_index) {
        synth::GearRenderOptions o;
        o.imaging = Imaging(blur_px, noise_dn, bit_depth, seed);
        synth::GearFrame frame;
        {
          py::gil_scoped_release release;
          frame = synth::RenderGearFrame(camera, gear, pose, occluder, o, frame_index);
        }
        return py::make_tuple(MatToArray(frame.image), frame.truth);
      },
      py::arg("camera"), py::arg("gear"), py::arg("pose"),
      py::arg("occluder") = synth::GearOccluder{}, py::arg("blur_px") = 0.7,
      py::arg("noise_dn") = 0.0, py::arg("bit_depth") = 8, py::arg("seed") = 0,
      py::arg("frame_index") = 0,
      R"doc(Render a backlit gear frame and its truth: returns (image H×W, GearFrameTruth).

>>> cam = preset_camera("paper_mild_quarter")
>>> image, truth = render_gear_frame(cam, GearSpec(), gear_pose(5.0, 0.0, 0.0, [0, 0, 800]))  # doctest: +SKIP
)doc");
}

}  // namespace circlemetry::python
