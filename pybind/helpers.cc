#include "helpers.h"

#include <Eigen/Dense>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <sstream>

#include "circlemetry/core/parallel.h"

namespace circlemetry::python {
namespace {

std::string ShapeString(const py::array& a) {
  std::ostringstream s;
  s << '(';
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

DoubleArray AsDoubles(py::handle obj, const char* name) {
  if (obj.is_none()) ThrowValueError(std::string(name) + ": expected an array, got None");
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) {
    PyErr_Clear();
    ThrowValueError(std::string(name) + ": cannot be converted to a float64 array");
  }
  return a;
}

void CheckFinite(const DoubleArray& a, const char* name) {
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(d[i])) {
      ThrowValueError(std::string(name) + ": contains NaN or infinity (flat index " +
                      std::to_string(i) + ")");
    }
  }
}

}  // namespace

void ThrowValueError(const std::string& message) { throw py::value_error(message); }

double ToFinite(double value, const char* name) {
  if (!std::isfinite(value)) ThrowValueError(std::string(name) + ": must be finite");
  return value;
}

int ToThreads(int threads, const char* name) {
  if (threads < 0 || threads > kMaxThreads) {
    ThrowValueError(std::string(name) + ": must be in 0.." + std::to_string(kMaxThreads) +
                    " (0 = get_threads()), got " + std::to_string(threads));
  }
  return threads;
}

DoubleArray PointArray(py::handle obj, int k, const char* name, bool* single) {
  DoubleArray a = AsDoubles(obj, name);
  const bool is_single = a.ndim() == 1 && a.shape(0) == k;
  if (!is_single && !(a.ndim() == 2 && a.shape(1) == k)) {
    ThrowValueError(std::string(name) + ": expected shape (N, " + std::to_string(k) + ")" +
                    (single ? " or (" + std::to_string(k) + ",)" : std::string()) + ", got " +
                    ShapeString(a));
  }
  if (is_single && !single) {
    ThrowValueError(std::string(name) + ": expected shape (N, " + std::to_string(k) + "), got " +
                    ShapeString(a));
  }
  CheckFinite(a, name);
  if (single) *single = is_single;
  return a;
}

std::vector<double> ToDoubleVector(py::handle obj, const char* name) {
  const DoubleArray a = AsDoubles(obj, name);
  if (a.ndim() != 1) {
    ThrowValueError(std::string(name) + ": expected a 1-D sequence, got shape " + ShapeString(a));
  }
  CheckFinite(a, name);
  return std::vector<double>(a.data(), a.data() + a.size());
}

std::vector<Eigen::Vector2d> ToPoints2(py::handle obj, const char* name) {
  const DoubleArray a = PointArray(obj, 2, name);
  std::vector<Eigen::Vector2d> out(a.shape(0));
  const double* d = a.data();
  for (size_t i = 0; i < out.size(); ++i) out[i] = {d[2 * i], d[2 * i + 1]};
  return out;
}

std::vector<Eigen::Vector3d> ToPoints3(py::handle obj, const char* name) {
  const DoubleArray a = PointArray(obj, 3, name);
  std::vector<Eigen::Vector3d> out(a.shape(0));
  const double* d = a.data();
  for (size_t i = 0; i < out.size(); ++i) out[i] = {d[3 * i], d[3 * i + 1], d[3 * i + 2]};
  return out;
}

py::array_t<double> FromPoints2(const std::vector<Eigen::Vector2d>& points) {
  py::array_t<double> out({static_cast<py::ssize_t>(points.size()), py::ssize_t{2}});
  double* d = out.mutable_data();
  for (size_t i = 0; i < points.size(); ++i) {
    d[2 * i] = points[i].x();
    d[2 * i + 1] = points[i].y();
  }
  return out;
}

py::array_t<double> FromPoints3(const std::vector<Eigen::Vector3d>& points) {
  py::array_t<double> out({static_cast<py::ssize_t>(points.size()), py::ssize_t{3}});
  double* d = out.mutable_data();
  for (size_t i = 0; i < points.size(); ++i) {
    for (int j = 0; j < 3; ++j) d[3 * i + j] = points[i][j];
  }
  return out;
}

Eigen::Matrix3d ToMatrix3(py::handle obj, const char* name) {
  const DoubleArray a = AsDoubles(obj, name);
  if (a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) {
    ThrowValueError(std::string(name) + ": expected shape (3, 3), got " + ShapeString(a));
  }
  CheckFinite(a, name);
  Eigen::Matrix3d M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M(r, c) = a.at(r, c);
  return M;
}

Eigen::Vector3d ToVector3(py::handle obj, const char* name) {
  const DoubleArray a = AsDoubles(obj, name);
  if (a.size() != 3 || a.ndim() > 2) {
    ThrowValueError(std::string(name) + ": expected 3 values, got shape " + ShapeString(a));
  }
  CheckFinite(a, name);
  return {a.data()[0], a.data()[1], a.data()[2]};
}

Eigen::Vector2d ToVector2(py::handle obj, const char* name) {
  const DoubleArray a = AsDoubles(obj, name);
  if (a.size() != 2 || a.ndim() > 2) {
    ThrowValueError(std::string(name) + ": expected 2 values, got shape " + ShapeString(a));
  }
  CheckFinite(a, name);
  return {a.data()[0], a.data()[1]};
}

Eigen::Matrix3d ToRotation(py::handle obj, const char* name) {
  const DoubleArray a = AsDoubles(obj, name);
  Eigen::Matrix3d R;
  if (a.size() == 3) {
    CheckFinite(a, name);
    cv::Mat rvec(3, 1, CV_64F, const_cast<double*>(a.data())), Rm;
    cv::Rodrigues(rvec, Rm);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = Rm.at<double>(r, c);
    return R;
  }
  R = ToMatrix3(obj, name);
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-9 || R.determinant() < 0) {
    ThrowValueError(std::string(name) + ": is not a rotation matrix (orthonormal, det +1)");
  }
  return R;
}

ImageView ImageAsMat(py::handle image, const char* name) {
  if (!py::isinstance<py::array>(image)) {
    ThrowValueError(std::string(name) + ": expected a numpy array (H×W uint8 or uint16), got " +
                    std::string(py::str(image.get_type().attr("__name__"))));
  }
  py::array a = py::reinterpret_borrow<py::array>(image);
  int type;
  if (a.dtype().is(py::dtype::of<uint8_t>())) {
    type = CV_8UC1;
  } else if (a.dtype().is(py::dtype::of<uint16_t>())) {
    type = CV_16UC1;
  } else {
    ThrowValueError(std::string(name) + ": expected dtype uint8 or uint16, got " +
                    std::string(py::str(a.dtype())));
  }
  if (a.ndim() != 2) {
    ThrowValueError(std::string(name) + ": expected a grayscale H×W image, got shape " +
                    ShapeString(a));
  }
  if (a.shape(0) < 1 || a.shape(1) < 1) ThrowValueError(std::string(name) + ": image is empty");
  // cv::Mat can stride rows but not pixels: copy only when a row itself is not contiguous.
  if (a.strides(1) != a.itemsize() || a.strides(0) < a.shape(1) * a.itemsize()) {
    a = py::array::ensure(a, py::array::c_style);
  }
  ImageView view;
  view.mat = cv::Mat(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), type,
                     const_cast<void*>(a.data()), static_cast<size_t>(a.strides(0)));
  view.array = std::move(a);
  return view;
}

py::array AdoptMatAsArray(cv::Mat&& mat) {
  if (mat.channels() != 1 || (mat.depth() != CV_8U && mat.depth() != CV_16U)) {
    throw std::invalid_argument("AdoptMatAsArray: one 8- or 16-bit channel expected");
  }
  auto* owner = new cv::Mat(mat.isContinuous() ? std::move(mat) : mat.clone());
  py::capsule base(owner, [](void* p) { delete static_cast<cv::Mat*>(p); });
  const py::dtype dtype =
      owner->depth() == CV_8U ? py::dtype::of<uint8_t>() : py::dtype::of<uint16_t>();
  const auto elem = static_cast<py::ssize_t>(owner->elemSize());
  return py::array(dtype, {py::ssize_t{owner->rows}, py::ssize_t{owner->cols}},
                   {elem * owner->cols, elem}, owner->data, base);
}

py::array MatToArray(const cv::Mat& mat) {
  if (mat.channels() != 1) throw std::invalid_argument("MatToArray: one channel expected");
  cv::Mat m = mat.isContinuous() ? mat : mat.clone();
  std::vector<py::ssize_t> shape = {m.rows, m.cols};
  switch (m.depth()) {
    case CV_8U:
      return py::array_t<uint8_t>(shape, m.ptr<uint8_t>());
    case CV_16U:
      return py::array_t<uint16_t>(shape, m.ptr<uint16_t>());
    case CV_32F:
      return py::array_t<float>(shape, m.ptr<float>());
    case CV_64F:
      return py::array_t<double>(shape, m.ptr<double>());
    default:
      throw std::invalid_argument("MatToArray: unsupported depth");
  }
}

}  // namespace circlemetry::python
