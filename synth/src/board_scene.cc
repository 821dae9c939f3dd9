#include "circlemetry/synth/board_scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <stdexcept>
#include <string>

#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry::synth {
namespace {

constexpr double kDeg = M_PI / 180.0;

double OutlineMargin(const BoardSpec& board, const BoardRenderOptions& options) {
  return options.outline_margin_mm < 0.0 ? board.spacing_mm : options.outline_margin_mm;
}

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
nlohmann::json Points(const std::vector<Eigen::Vector2d>& pts) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : pts) a.push_back({p.x(), p.y()});
  return a;
}

Eigen::Vector3d ReadVec3(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 3) throw InputError(where + ": expected an array of 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number()) throw InputError(where + ": expected an array of 3 numbers");
    v[i] = j[i].get<double>();
    if (!std::isfinite(v[i])) throw InputError(where + ": non-finite number");
  }
  return v;
}

}  // namespace

std::vector<Eigen::Vector3d> BoardOutline(const BoardSpec& board, double margin_mm) {
  const Eigen::Vector2d ext = board.Extent();
  const double x0 = -margin_mm, y0 = -margin_mm;
  const double x1 = ext.x() + margin_mm, y1 = ext.y() + margin_mm;
  return {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
}

BoardViewTruth ComputeBoardTruth(const Camera& camera, const BoardSpec& board,
                                 const RigidPose& pose) {
  BoardViewTruth truth;
  truth.camera_from_board = pose;
  for (const Eigen::Vector3d& c : board.CircleCenters()) {
    const Circle3d circle = CircleOnPlane(pose.R, pose.t, c, board.radius_mm());
    truth.centers_px.push_back(ProjectedCircleCenter(camera, circle));
    truth.ellipse_centers_px.push_back(DistortedImageCenter(camera, circle));
    truth.area_centroids_px.push_back(DistortedImageAreaCentroid(camera, circle));
  }
  return truth;
}

ViewObservations ObservationsFromTruth(const Camera& camera, const BoardViewTruth& truth,
                                       const std::string& source) {
  ViewObservations obs;
  obs.source = source;
  obs.image_width = camera.width();
  obs.image_height = camera.height();
  for (size_t i = 0; i < truth.ellipse_centers_px.size(); ++i) {
    CircleObservation c;
    c.index = static_cast<int>(i);
    c.center_px = truth.ellipse_centers_px[i];
    obs.circles.push_back(c);
  }
  return obs;
}

cv::Mat RenderBoardIdeal(const Camera& camera, const BoardSpec& board, const RigidPose& pose,
                         const BoardRenderOptions& options) {
  board.Validate("board");
  options.Validate();
  const double fs = FullScaleDn(options.imaging.bit_depth);
  const bool dark_circles = board.polarity == Polarity::kDarkOnLight;
  const double plate = dark_circles ? options.levels.light : options.levels.dark;
  const double circles = dark_circles ? options.levels.dark : options.levels.light;

  // Plate outline: four straight 3-D edges, each curved by the distortion.
  const std::vector<Eigen::Vector3d> corners = BoardOutline(board, OutlineMargin(board, options));
  Polygon outline;
  for (size_t i = 0; i < corners.size(); ++i) {
    const Eigen::Vector3d a = pose * corners[i];
    const Eigen::Vector3d b = pose * corners[(i + 1) % corners.size()];
    AppendProjectedCurve(
        camera, [&](double s) { return Eigen::Vector3d(a + s * (b - a)); }, options.sampling,
        &outline);
  }
  CoverageLayer plate_layer{{outline}, (plate - options.levels.background) * fs};
  CoverageLayer circle_layer{{}, (circles - plate) * fs};
  const Eigen::Vector3d normal = pose.R.col(2);
  for (const Eigen::Vector3d& c : board.CircleCenters()) {
    circle_layer.polygons.push_back(
        ProjectCircle3d(camera, pose * c, normal, board.radius_mm(), options.sampling));
  }
  return RasterizeLayers(camera.width(), camera.height(), options.levels.background * fs,
                         {plate_layer, circle_layer}, options.raster);
}

BoardView RenderBoardView(const Camera& camera, const BoardSpec& board, const RigidPose& pose,
                          const BoardRenderOptions& options, int view_index) {
  BoardView view;
  const cv::Mat ideal = RenderBoardIdeal(camera, board, pose, options);
  view.image = FormImage(ideal, options.imaging, static_cast<uint64_t>(view_index));
  view.truth = ComputeBoardTruth(camera, board, pose);
  return view;
}

bool BoardCirclesInside(const Camera& camera, const BoardSpec& board, const RigidPose& pose,
                        double margin_px) {
  constexpr int kSamples = 24;
  try {
    for (const Eigen::Vector3d& c : board.CircleCenters()) {
      const Circle3d circle = CircleOnPlane(pose.R, pose.t, c, board.radius_mm());
      const std::vector<Eigen::Vector2d> pts = SampleCircleImage(camera, circle, kSamples);
      // Between samples the image bulges out by at most r·(1 − cos(π/n)).
      double r = 0.0;
      const Eigen::Vector2d mean =
          std::accumulate(pts.begin(), pts.end(), Eigen::Vector2d(0, 0)) / kSamples;
      for (const auto& p : pts) r = std::max(r, (p - mean).norm());
      const double m = margin_px + r * (1.0 - std::cos(M_PI / kSamples)) + 0.5;
      for (const auto& p : pts) {
        if (p.x() < m || p.y() < m || p.x() > camera.width() - 1 - m ||
            p.y() > camera.height() - 1 - m) {
          return false;
        }
      }
    }
  } catch (const std::invalid_argument&) {
    return false;  // behind the camera
  }
  return true;
}

std::vector<RigidPose> SampleBoardPoses(const Camera& camera, const BoardSpec& board, int n,
                                        uint64_t seed, const BoardPoseSamplingOptions& o) {
  board.Validate("board");
  if (n < 1) throw std::invalid_argument("number of views must be >= 1, got " + std::to_string(n));
  o.Validate();
  const Eigen::Vector2d ext = board.Extent();
  const Eigen::Vector3d center_board(0.5 * ext.x(), 0.5 * ext.y(), 0.0);
  const double plate_w = ext.x() + 2.0 * board.spacing_mm;
  const double plate_h = ext.y() + 2.0 * board.spacing_mm;
  const double d_fit = std::max(camera.fx() * plate_w / (o.fill * camera.width()),
                                camera.fy() * plate_h / (o.fill * camera.height()));

  NormalStream rng(MixKeys(seed, 0xB0A2DF05Eull));
  // Stratified tilts in random order, so every run spans the whole range.
  std::vector<int> strata(n);
  std::iota(strata.begin(), strata.end(), 0);
  for (int i = n - 1; i > 0; --i) {
    std::swap(strata[i], strata[static_cast<int>(rng.Uniform() * (i + 1))]);
  }
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  std::vector<RigidPose> poses;
  for (int i = 0; i < n; ++i) {
    const double tilt =
        (o.min_tilt_deg + (o.max_tilt_deg - o.min_tilt_deg) * (strata[i] + rng.Uniform()) / n) *
        kDeg;
    const double azimuth = i * golden + (rng.Uniform() - 0.5) * 0.3;
    bool found = false;
    for (int attempt = 0; attempt < o.max_attempts_per_view && !found; ++attempt) {
      // Later attempts pull the board towards the centre and further away until it fits.
      const double relax = static_cast<double>(attempt) / o.max_attempts_per_view;
      const double spread = 0.3 * (1.0 - relax);
      const double u = camera.cx() + (rng.Uniform() * 2.0 - 1.0) * spread * camera.width();
      const double v = camera.cy() + (rng.Uniform() * 2.0 - 1.0) * spread * camera.height();
      const double dist =
          d_fit * (1.0 + relax) *
          (o.min_distance_factor + (o.max_distance_factor - o.min_distance_factor) * rng.Uniform());
      const double inplane = (rng.Uniform() * 2.0 - 1.0) * o.max_inplane_deg * kDeg;
      const Eigen::Vector3d axis(std::cos(azimuth), std::sin(azimuth), 0.0);
      RigidPose pose;
      pose.R =
          (Eigen::AngleAxisd(tilt, axis) * Eigen::AngleAxisd(inplane, Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
      const UnprojectResult ray = camera.Unproject({u, v});
      if (!ray.ok()) continue;
      const Eigen::Vector3d target(ray.normalized.x() * dist, ray.normalized.y() * dist, dist);
      pose.t = target - pose.R * center_board;
      if (BoardCirclesInside(camera, board, pose, o.margin_px)) {
        poses.push_back(pose);
        found = true;
      }
    }
    if (!found) {
      throw std::invalid_argument("board pose sampling: could not fit the board in the image at " +
                                  std::to_string(tilt / kDeg) +
                                  " deg tilt; use a smaller board "
                                  "or a lower max tilt");
    }
  }
  return poses;
}

std::vector<RigidPose> ParsePosesJson(const std::string& text, const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(source + ": not valid JSON: " + e.what());
  }
  if (j.is_object()) {
    if (!j.contains("poses")) throw InputError(source + ": missing key 'poses'");
    j = j["poses"];
  }
  if (!j.is_array() || j.empty()) throw InputError(source + ": expected a non-empty list of poses");
  std::vector<RigidPose> poses;
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string where = source + ": poses[" + std::to_string(i) + "]";
    if (!j[i].is_object() || !j[i].contains("rvec") || !j[i].contains("tvec")) {
      throw InputError(where + ": expected an object with 'rvec' and 'tvec'");
    }
    const Eigen::Vector3d rvec = ReadVec3(j[i]["rvec"], where + ".rvec");
    const Eigen::Vector3d tvec = ReadVec3(j[i]["tvec"], where + ".tvec");
    poses.push_back(RigidPose::FromRvecTvec(rvec, tvec));
  }
  return poses;
}

std::vector<RigidPose> ReadPosesJson(const std::string& path) {
  return ParsePosesJson(ReadTextFile(path), path);
}

std::string PosesToJson(const std::vector<RigidPose>& poses) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : poses) a.push_back({{"rvec", Vec(p.Rvec())}, {"tvec", Vec(p.t)}});
  return nlohmann::json{{"format", "circlemetry.poses/1"}, {"poses", a}}.dump(1) + "\n";
}

std::string BoardTruthJson(const std::string& camera_json, const BoardSpec& board,
                           const BoardRenderOptions& options,
                           const std::vector<BoardTruthView>& views) {
  nlohmann::json j;
  j["format"] = "circlemetry.synth_board_truth/1";
  j["camera"] = nlohmann::json::parse(camera_json);
  j["board"] = {{"pattern", ToString(board.pattern)},
                {"rows", board.rows},
                {"cols", board.cols},
                {"spacing_mm", board.spacing_mm},
                {"diameter_mm", board.diameter_mm},
                {"polarity", ToString(board.polarity)}};
  j["render"] = {{"blur_sigma_px", options.imaging.blur_sigma_px},
                 {"read_noise_dn", options.imaging.read_noise_dn},
                 {"electrons_per_dn", options.imaging.electrons_per_dn},
                 {"bit_depth", options.imaging.bit_depth},
                 {"seed", options.imaging.seed},
                 {"outline_margin_mm", OutlineMargin(board, options)},
                 {"levels",
                  {{"background", options.levels.background},
                   {"light", options.levels.light},
                   {"dark", options.levels.dark}}},
                 {"max_chord_error_px", options.sampling.max_chord_error_px},
                 {"subrows_per_pixel", options.raster.subrows_per_pixel}};
  j["views"] = nlohmann::json::array();
  for (const BoardTruthView& v : views) {
    j["views"].push_back({{"file", v.file},
                          {"rvec", Vec(v.truth.camera_from_board.Rvec())},
                          {"tvec", Vec(v.truth.camera_from_board.t)},
                          {"centers_px", Points(v.truth.centers_px)},
                          {"ellipse_centers_px", Points(v.truth.ellipse_centers_px)},
                          {"area_centroids_px", Points(v.truth.area_centroids_px)}});
  }
  return j.dump(1) + "\n";
}

void BoardPoseSamplingOptions::Validate() const {
  const std::string what = "board pose sampling: ";
  if (!(min_tilt_deg >= 0.0 && max_tilt_deg >= min_tilt_deg && max_tilt_deg < 80.0)) {
    throw std::invalid_argument(what + "need 0 <= min_tilt_deg <= max_tilt_deg < 80");
  }
  if (!(max_inplane_deg >= 0.0 && max_inplane_deg <= 180.0)) {
    throw std::invalid_argument(what + "max_inplane_deg must be in [0, 180]");
  }
  if (!(fill > 0.0 && fill <= 1.0)) throw std::invalid_argument(what + "fill must be in (0, 1]");
  if (!(min_distance_factor > 0.0 && max_distance_factor >= min_distance_factor &&
        std::isfinite(max_distance_factor))) {
    throw std::invalid_argument(what +
                                "need 0 < min_distance_factor <= max_distance_factor (finite)");
  }
  // A negative margin lets circles leave the frame (partial views).
  if (std::isnan(margin_px)) throw std::invalid_argument(what + "margin_px must be a number");
  if (max_attempts_per_view < 1) {
    throw std::invalid_argument(what + "max_attempts_per_view must be >= 1");
  }
}

void BoardRenderOptions::Validate() const {
  for (const double v : {levels.background, levels.light, levels.dark}) {
    if (!(v >= 0.0 && v <= 1.0)) {
      throw std::invalid_argument("board render: levels must be in [0, 1], got " +
                                  std::to_string(v));
    }
  }
  if (!std::isfinite(outline_margin_mm)) {
    throw std::invalid_argument("board render: outline_margin_mm must be finite");
  }
  sampling.Validate();
  raster.Validate();
  imaging.Validate();
}

}  // namespace circlemetry::synth
