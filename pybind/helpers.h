// Conversions shared by the binding files: numpy ⇄ points, images as cv::Mat views, argument checks
// that raise ValueError naming the argument, and the plain-data ("dataclass-like") protocol.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <cctype>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/enum_names.h"

namespace circlemetry::python {

namespace py = pybind11;

// A float64 C-contiguous view of `obj` (no copy when it already is one) with shape (N, k), or (k,)
// when allow_single; raises ValueError naming `name` otherwise. *single tells which one it was.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
DoubleArray PointArray(py::handle obj, int k, const char* name, bool* single = nullptr);

// A 1-D float64 sequence of finite values.
std::vector<double> ToDoubleVector(py::handle obj, const char* name);
std::vector<Eigen::Vector2d> ToPoints2(py::handle obj, const char* name);
std::vector<Eigen::Vector3d> ToPoints3(py::handle obj, const char* name);
py::array_t<double> FromPoints2(const std::vector<Eigen::Vector2d>& points);
py::array_t<double> FromPoints3(const std::vector<Eigen::Vector3d>& points);

Eigen::Matrix3d ToMatrix3(py::handle obj, const char* name);
Eigen::Vector3d ToVector3(py::handle obj, const char* name);
Eigen::Vector2d ToVector2(py::handle obj, const char* name);
// Rotation from a 3x3 matrix or a Rodrigues vector (3,), checked to be orthonormal.
Eigen::Matrix3d ToRotation(py::handle obj, const char* name);

// A grayscale uint8 / uint16 H×W numpy image as a cv::Mat that shares its memory (rows may be
// strided; a copy is made only when pixels within a row are not contiguous). The returned holder
// keeps the array alive; the Mat is valid while it lives.
struct ImageView {
  py::array array;  // the (possibly copied) array the Mat points into
  cv::Mat mat;
};
ImageView ImageAsMat(py::handle image, const char* name);
// A cv::Mat (CV_8U/CV_16U/CV_64F, one channel) as a numpy array that owns a copy.
py::array MatToArray(const cv::Mat& mat);
// The same without the copy: the array keeps `mat`'s pixels alive and is their only user from then
// on (for a frame just decoded, where a copy would be a second 64 MB).
py::array AdoptMatAsArray(cv::Mat&& mat);

// Adds every value of the enum's name table (core/enum_names.h) to a py::enum_, its Python name
// the table's name in upper case ("dark_on_light" -> DARK_ON_LIGHT): one spelling in C++, the
// files, the CLIs and Python.
template <typename Enum>
void BindEnumFromNames(py::enum_<Enum>& binding) {
  for (const auto& entry : EnumNameTable<Enum>::kNames) {
    std::string upper(entry.second);
    for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    binding.value(upper.c_str(), entry.first);  // pybind11 copies the name into a Python str
  }
}

[[noreturn]] void ThrowValueError(const std::string& message);
double ToFinite(double value, const char* name);
// A `threads=` argument: 0 (the set_threads default) .. kMaxThreads, else ValueError naming it.
int ToThreads(int threads, const char* name = "threads");

// Plain-data protocol: the Python package turns classes with `_fields` into dataclass-like types
// (to_dict, __repr__, __eq__); see circlemetry/_plain_data.py.
template <typename T, typename... Options>
void SetFields(py::class_<T, Options...>& cls, std::initializer_list<const char*> fields) {
  py::tuple t(fields.size());
  size_t i = 0;
  for (const char* f : fields) t[i++] = py::str(f);
  cls.attr("_fields") = t;
}

// Keyword construction for spec and options structs: T() with each keyword set as an attribute
// (unknown names raise TypeError, as a dataclass would), then `validate(value)`.
template <typename T, typename Validate>
void DefKeywordInit(py::class_<T>& cls, Validate validate, const char* doc) {
  cls.def(py::init([validate](const py::kwargs& kwargs) {
            auto value = std::make_unique<T>();
            py::object self = py::cast(value.get(), py::return_value_policy::reference);
            for (auto item : kwargs) {
              const std::string key = py::str(item.first);
              if (!py::hasattr(self, key.c_str()) || key.rfind('_', 0) == 0) {
                throw py::type_error(std::string(py::str(self.get_type().attr("__name__"))) +
                                     "() got an unexpected keyword argument '" + key + "'");
              }
              self.attr(key.c_str()) = item.second;
            }
            validate(*value);
            return value;
          }),
          doc);
}

// A fixed-size Eigen vector member as a property: read as a new float64 array, assigned from any
// array-like of the right size (ValueError naming the field otherwise).
template <typename C, typename Vec, typename... Options>
void DefVectorField(py::class_<C, Options...>& cls, const char* name, Vec C::*member,
                    const char* doc = "") {
  cls.def_property(
      name,
      [member](const C& self) {
        const Vec& v = self.*member;
        return py::array_t<double>(static_cast<py::ssize_t>(v.size()), v.data());
      },
      [member, name](C& self, py::handle value) {
        if constexpr (Vec::RowsAtCompileTime == 3) {
          self.*member = ToVector3(value, name);
        } else {
          self.*member = ToVector2(value, name);
        }
      },
      doc);
}

// A read-only vector or matrix-valued property computed from the object, as a new array.
inline py::array_t<double> ToArray(const Eigen::Vector2d& v) {
  return py::array_t<double>(py::ssize_t{2}, v.data());
}
inline py::array_t<double> ToArray(const Eigen::Vector3d& v) {
  return py::array_t<double>(py::ssize_t{3}, v.data());
}

}  // namespace circlemetry::python
