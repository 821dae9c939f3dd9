// Lens models: one struct per model, one registry (CIRCLEMETRY_LENS_MODELS).
//
// Every model maps a point in the camera frame (x right, y down, z forward, mm) to a pixel in
// OpenCV's convention (centre of the top-left pixel at (0,0)). Parameters are laid out like mrcal's
// intrinsics vector: fx, fy, cx, cy, then the distortion coefficients in OpenCV's order
// (k1, k2, p1, p2, k3[, k4, k5, k6]). So params[4:] is exactly OpenCV's distCoeffs and the whole
// vector is exactly mrcal's LENSMODEL_OPENCV5/8 intrinsics.
//
// `Project` is templated on the scalar so Ceres autodiff differentiates the very code that the rest
// of the toolkit uses. `ProjectWithJacobians` gives the same value with hand-derived derivatives,
// for the bundle adjustment's hot loop; the typed model test holds them to the autodiff of
// `Project`. Adding a model means one struct here (both functions) and one line in the registry and
// in the typed model test (tests/cpp/core_camera_models_test.cc).
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace circlemetry {

enum class LensModelId { kPinhole = 0, kOpenCV5 = 1, kOpenCV8 = 2 };

// Which parameter a solver may hold fixed, by group rather than by index (no FIX_K3-style flags).
enum class ParamGroup { kFocal, kPrincipalPoint, kDistortion };

// OpenCV's radial-tangential(-rational) distortion of normalised coordinates, with the first
// kNumDist coefficients of (k1, k2, p1, p2, k3, k4, k5, k6) and the rest zero.
template <int kNumDist>
struct OpenCVDistortion {
  static_assert(kNumDist == 0 || kNumDist == 5 || kNumDist == 8, "unsupported OpenCV variant");

  template <typename T>
  static void Distort(const T* d, const T& x, const T& y, T* xd, T* yd) {
    if constexpr (kNumDist == 0) {
      *xd = x;
      *yd = y;
    } else {
      const T x2 = x * x, y2 = y * y, xy = x * y;
      const T r2 = x2 + y2;
      const T r4 = r2 * r2;
      const T r6 = r4 * r2;
      T radial = T(1.0) + d[0] * r2 + d[1] * r4 + d[4] * r6;
      if constexpr (kNumDist == 8) {
        radial = radial / (T(1.0) + d[5] * r2 + d[6] * r4 + d[7] * r6);
      }
      *xd = x * radial + T(2.0) * d[2] * xy + d[3] * (r2 + T(2.0) * x2);
      *yd = y * radial + d[2] * (r2 + T(2.0) * y2) + T(2.0) * d[3] * xy;
    }
  }

  // The derivatives of Distort at (x, y): d_dxy = ∂(xd, yd)/∂(x, y) and d_dd = ∂(xd, yd)/∂d
  // (2 × kNumDist), both row-major.
  static void Jacobians(const double* d, double x, double y, double* d_dxy, double* d_dd) {
    if constexpr (kNumDist == 0) {
      d_dxy[0] = 1.0;
      d_dxy[1] = 0.0;
      d_dxy[2] = 0.0;
      d_dxy[3] = 1.0;
    } else {
      const double x2 = x * x, y2 = y * y, xy = x * y;
      const double r2 = x2 + y2;
      const double r4 = r2 * r2;
      const double r6 = r4 * r2;
      const double num = 1.0 + d[0] * r2 + d[1] * r4 + d[4] * r6;
      const double dnum = d[0] + 2.0 * d[1] * r2 + 3.0 * d[4] * r4;  // ∂/∂r2
      double den = 1.0, dden = 0.0;
      if constexpr (kNumDist == 8) {
        den = 1.0 + d[5] * r2 + d[6] * r4 + d[7] * r6;
        dden = d[5] + 2.0 * d[6] * r2 + 3.0 * d[7] * r4;
      }
      const double radial = num / den;
      const double dradial = (dnum - radial * dden) / den;  // ∂radial/∂r2
      d_dxy[0] = radial + 2.0 * x2 * dradial + 2.0 * d[2] * y + 6.0 * d[3] * x;
      d_dxy[1] = 2.0 * xy * dradial + 2.0 * d[2] * x + 2.0 * d[3] * y;
      d_dxy[2] = 2.0 * xy * dradial + 2.0 * d[2] * x + 2.0 * d[3] * y;
      d_dxy[3] = radial + 2.0 * y2 * dradial + 6.0 * d[2] * y + 2.0 * d[3] * x;
      double* gx = d_dd;
      double* gy = d_dd + kNumDist;
      const double r[3] = {r2, r4, r6};
      const int numerator[3] = {0, 1, 4};  // k1, k2, k3
      for (int i = 0; i < 3; ++i) {
        gx[numerator[i]] = x * r[i] / den;
        gy[numerator[i]] = y * r[i] / den;
      }
      gx[2] = 2.0 * xy;
      gy[2] = r2 + 2.0 * y2;
      gx[3] = r2 + 2.0 * x2;
      gy[3] = 2.0 * xy;
      if constexpr (kNumDist == 8) {
        for (int i = 0; i < 3; ++i) {  // k4, k5, k6
          gx[5 + i] = -x * radial * r[i] / den;
          gy[5 + i] = -y * radial * r[i] / den;
        }
      }
    }
  }
};

// Common shape of the perspective models: params = fx, fy, cx, cy, distortion...
template <int kNumDist>
struct PerspectiveModel {
  static constexpr int kNumDistortion = kNumDist;
  static constexpr int kNumParams = 4 + kNumDist;

  // Projects p_cam (3 values) to a pixel. Returns false behind or on the camera plane (z <= 0),
  // where the perspective division has no meaning.
  template <typename T>
  static bool Project(const T* params, const T* p_cam, T* px) {
    T x, y, xd, yd;
    return ProjectSteps(params, p_cam, px, &x, &y, &xd, &yd);
  }

  // Project with its derivatives, derived by hand: the bundle adjustment evaluates them for every
  // circle at every step, where forward-mode autodiff of Project was most of a solve's time.
  // dpx_dparams is 2 × kNumParams and dpx_dp 2 × 3, both row-major; either may be nullptr. px is
  // Project's own value; the autodiff of Project is the test oracle of the derivatives.
  static bool ProjectWithJacobians(const double* params, const double* p_cam, double* px,
                                   double* dpx_dparams, double* dpx_dp) {
    // Project's own steps, so that px is its value bit for bit; x, y, xd, yd are reused below.
    double x, y, xd, yd;
    if (!ProjectSteps(params, p_cam, px, &x, &y, &xd, &yd)) return false;
    if (dpx_dparams == nullptr && dpx_dp == nullptr) return true;
    const double iz = 1.0 / p_cam[2];
    double d_dxy[4], d_dd[2 * (kNumDist > 0 ? kNumDist : 1)];
    OpenCVDistortion<kNumDist>::Jacobians(params + 4, x, y, d_dxy, d_dd);
    const double fx = params[0], fy = params[1];
    if (dpx_dparams != nullptr) {
      double* gx = dpx_dparams;
      double* gy = dpx_dparams + kNumParams;
      gx[0] = xd;
      gx[1] = 0.0;
      gx[2] = 1.0;
      gx[3] = 0.0;
      gy[0] = 0.0;
      gy[1] = yd;
      gy[2] = 0.0;
      gy[3] = 1.0;
      for (int k = 0; k < kNumDist; ++k) {
        gx[4 + k] = fx * d_dd[k];
        gy[4 + k] = fy * d_dd[kNumDist + k];
      }
    }
    if (dpx_dp != nullptr) {
      // (x, y) = (X, Y) / Z: ∂x/∂(X, Y, Z) = (1, 0, −x) / Z, ∂y/∂(X, Y, Z) = (0, 1, −y) / Z.
      const double a[2][2] = {{fx * d_dxy[0], fx * d_dxy[1]}, {fy * d_dxy[2], fy * d_dxy[3]}};
      for (int r = 0; r < 2; ++r) {
        dpx_dp[3 * r + 0] = a[r][0] * iz;
        dpx_dp[3 * r + 1] = a[r][1] * iz;
        dpx_dp[3 * r + 2] = -(a[r][0] * x + a[r][1] * y) * iz;
      }
    }
    return true;
  }

  // Distorts a normalised point (x/z, y/z) to a normalised distorted point.
  template <typename T>
  static void DistortNormalized(const T* params, const T& x, const T& y, T* xd, T* yd) {
    OpenCVDistortion<kNumDist>::Distort(params + 4, x, y, xd, yd);
  }

 private:
  // Project, keeping its intermediate normalised point (x, y) and distorted point (xd, yd).
  template <typename T>
  static bool ProjectSteps(const T* params, const T* p_cam, T* px, T* x, T* y, T* xd, T* yd) {
    if (!(p_cam[2] > T(0.0))) return false;
    *x = p_cam[0] / p_cam[2];
    *y = p_cam[1] / p_cam[2];
    OpenCVDistortion<kNumDist>::Distort(params + 4, *x, *y, xd, yd);
    px[0] = params[0] * *xd + params[2];
    px[1] = params[1] * *yd + params[3];
    return true;
  }
};

struct PinholeModel : PerspectiveModel<0> {
  static constexpr LensModelId kId = LensModelId::kPinhole;
  static constexpr const char* kName = "pinhole";
  static constexpr const char* kMrcalName = "LENSMODEL_PINHOLE";
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy";
};

struct OpenCV5Model : PerspectiveModel<5> {
  static constexpr LensModelId kId = LensModelId::kOpenCV5;
  static constexpr const char* kName = "opencv5";
  static constexpr const char* kMrcalName = "LENSMODEL_OPENCV5";
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, k1, k2, p1, p2, k3";
};

struct OpenCV8Model : PerspectiveModel<8> {
  static constexpr LensModelId kId = LensModelId::kOpenCV8;
  static constexpr const char* kName = "opencv8";
  static constexpr const char* kMrcalName = "LENSMODEL_OPENCV8";
  static constexpr const char* kParamsInfo = "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6";
};

// The registry: X(ModelStruct) once per model. Everything that dispatches on a LensModelId
// (names, parameter counts, projection, the Ceres cost factories, the Python enum) expands this.
#define CIRCLEMETRY_LENS_MODELS(X) \
  X(PinholeModel)                  \
  X(OpenCV5Model)                  \
  X(OpenCV8Model)

// Static description of a model, for code that only knows the id at run time.
struct LensModelInfo {
  LensModelId id;
  const char* name;        // our name, as in camera.json "lens_model"
  const char* mrcal_name;  // mrcal's lensmodel string
  int num_params;          // fx, fy, cx, cy + distortion
  int num_distortion;
  const char* params_info;  // human-readable parameter names, comma separated
};

const LensModelInfo& GetLensModelInfo(LensModelId id);
// All registered models, in registry order.
const std::vector<LensModelInfo>& AllLensModels();
// Accepts our names ("opencv5") and mrcal's ("LENSMODEL_OPENCV5"). Throws std::invalid_argument
// naming the offending string and listing the known models.
LensModelId LensModelFromName(std::string_view name);
// The indices of a parameter group within the params vector of a model.
std::vector<int> ParamGroupIndices(LensModelId id, ParamGroup group);
// Names of the parameters ("fx", "k1", ...), in params order.
std::vector<std::string> ParamNames(LensModelId id);

// Calls f(ModelStruct{}) for the model with this id; the result of f is returned.
template <typename F>
decltype(auto) DispatchLensModel(LensModelId id, F&& f) {
  switch (id) {
#define CIRCLEMETRY_DISPATCH_CASE(M) \
  case M::kId:                       \
    return f(M{});
    CIRCLEMETRY_LENS_MODELS(CIRCLEMETRY_DISPATCH_CASE)
#undef CIRCLEMETRY_DISPATCH_CASE
  }
  return f(PinholeModel{});  // unreachable for valid enums; keeps -Werror=return-type happy
}

}  // namespace circlemetry
