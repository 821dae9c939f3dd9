// One Bind* function per C++ header area; main.cc calls them in dependency order.
#pragma once

#include <pybind11/pybind11.h>

namespace circlemetry::python {

void BindCamera(pybind11::module_& m);           // camera_models.h, camera.h
void BindBoard(pybind11::module_& m);            // board.h
void BindConic(pybind11::module_& m);            // conic.h
void BindEllipseFit(pybind11::module_& m);       // ellipse_fit.h
void BindCircleImage(pybind11::module_& m);      // circle_image.h
void BindCirclePose(pybind11::module_& m);       // metrology/circle_pose.h
void BindCameraIo(pybind11::module_& m);         // camera_io.h (adds to Camera)
void BindCameraExports(pybind11::module_& m);    // camera_exports.h (adds to Camera)
void BindObservations(pybind11::module_& m);     // observations.h, circle_grid_detector.h
void BindCalibrate(pybind11::module_& m);        // calibrate.h, uncertainty.h
void BindGearSpec(pybind11::module_& m);         // metrology/gear_spec.h
void BindGearMeasurement(pybind11::module_& m);  // metrology/gear_measurement.h, tracker_link.h
void BindPresets(pybind11::module_& m);          // synth/presets.h
void BindSynth(pybind11::module_& m);            // synth/board_scene.h, gear_scene.h
void BindParallel(pybind11::module_& m);         // core/parallel.h
void BindImageIo(pybind11::module_& m);          // core/image_io.h

}  // namespace circlemetry::python
