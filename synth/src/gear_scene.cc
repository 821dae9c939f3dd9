#include "circlemetry/synth/gear_scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "circlemetry/core/errors.h"

namespace circlemetry::synth {
namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Vector2d Polar(double r, double angle) { return {r * std::cos(angle), r * std::sin(angle)}; }

// Wraps an angle to (−π, π].
double Wrap(double a) { return std::remainder(a, 2.0 * M_PI); }

nlohmann::json Vec3(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// Annular sector [a0, a1] × [r_in, r_out] as a CCW profile.
Profile2d SectorProfile(double a0, double a1, double r_in, double r_out) {
  Profile2d p;
  p.pieces.push_back([=](double s) { return Polar(r_out, a0 + s * (a1 - a0)); });
  p.pieces.push_back([=](double s) { return Polar(r_out + s * (r_in - r_out), a1); });
  p.pieces.push_back([=](double s) { return Polar(r_in, a1 + s * (a0 - a1)); });
  p.pieces.push_back([=](double s) { return Polar(r_in + s * (r_out - r_in), a0); });
  return p;
}

Profile2d DiscProfile(double r) {
  Profile2d p;
  constexpr int kArcs = 16;  // arcs short enough for the adaptive sampler's initial grid
  for (int k = 0; k < kArcs; ++k) {
    const double a0 = 2.0 * M_PI * k / kArcs, a1 = 2.0 * M_PI * (k + 1) / kArcs;
    p.pieces.push_back([=](double s) { return Polar(r, a0 + s * (a1 - a0)); });
  }
  return p;
}

bool InsideSector(const GearOccluder& o, const GearGeometry& g, const Eigen::Vector2d& p,
                  double margin) {
  if (o.fraction <= 0.0) return false;
  const double r = p.norm();
  const double r_in = o.inner_radius_factor * g.root_radius;
  const double r_out = g.addendum_radius + o.outer_margin_mm;
  if (r < r_in + margin || r > r_out - margin) return false;
  const double span = 2.0 * M_PI * std::min(1.0, o.fraction);
  double rel = std::fmod(std::atan2(p.y(), p.x()) - o.start_deg * kDeg, 2.0 * M_PI);
  if (rel < 0) rel += 2.0 * M_PI;
  const double m = margin / std::max(r, 1e-9);
  return rel > m && rel < span - m;
}

double OccluderZ(const GearGeometry& g, const GearOccluder& o) { return -g.boss_height - o.gap_mm; }

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Ends of the straight upper flank of tooth 0: the involute's root point and tip corner.
Eigen::Vector2d StraightFlankRoot(const GearGeometry& g) {
  return Polar(g.root_radius, g.ToothHalfAngle(g.root_radius));
}
Eigen::Vector2d StraightFlankTip(const GearGeometry& g) {
  return Polar(g.addendum_radius, g.ToothHalfAngle(g.addendum_radius));
}

// Upper flank of tooth 0 (angle +ψ(r)) at r ≥ base radius, and its unit normal pointing out of
// the material. The involute's tangent leans back from the radial direction by the local
// pressure angle α_r (dψ/dr = −tan α_r / r), so the outward normal is
// sin α_r e_r + cos α_r e_θ. A straight flank's normal is its direction turned by +90°.
Eigen::Vector2d UpperFlank(const GearGeometry& g, double r) {
  return Polar(r, g.FlankHalfAngle(r));
}
Eigen::Vector2d UpperFlankOutwardNormal(const GearGeometry& g, double r) {
  if (g.flank_shape == FlankShape::kStraight) {
    const Eigen::Vector2d d = (StraightFlankTip(g) - StraightFlankRoot(g)).normalized();
    return {-d.y(), d.x()};
  }
  const double alpha = std::acos(std::min(1.0, g.base_radius / r));
  const double theta = g.ToothHalfAngle(r);
  const Eigen::Vector2d e_r(std::cos(theta), std::sin(theta));
  const Eigen::Vector2d e_t(-std::sin(theta), std::cos(theta));
  return std::sin(alpha) * e_r + std::cos(alpha) * e_t;
}

// Radius of the tangent point on the upper flank of a round of radius rho that is also tangent
// (internally) to the tip circle: its centre F − ρ·n lies at addendum − ρ from the gear
// centre.
// g(r) = |F(r) − ρ n(r)| − (r_a − ρ) grows with r (> 0 at the tip, since sin α_a < 1), so
// bisection on [r_lo, r_a] converges to the unique root; throws when it is below r_lo.
double SolveRoundTangentRadius(const GearGeometry& g, double rho, double r_lo) {
  const double r_centre = g.addendum_radius - rho;
  auto gap = [&](double r) {
    return (UpperFlank(g, r) - rho * UpperFlankOutwardNormal(g, r)).norm() - r_centre;
  };
  double lo = r_lo, hi = g.addendum_radius;
  if (!(gap(lo) < 0.0)) {
    throw InputError("gear: tip_round_mm " + std::to_string(rho) +
                     " is too large: its tangent point would lie below the involute flank");
  }
  for (int i = 0; i < 200 && hi - lo > 1e-14 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (gap(mid) < 0.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// p rotated into tooth 0 and mirrored onto its upper (+angle) side.
Eigen::Vector2d ToUpperCornerFrame(const GearGeometry& g, const Eigen::Vector2d& p) {
  const double phi = std::atan2(p.y(), p.x());
  const double rel = Wrap(phi - std::round(phi / g.PitchAngle()) * g.PitchAngle());
  return Polar(p.norm(), std::abs(rel));
}

}  // namespace

double GearGeometry::PitchAngle() const { return 2.0 * M_PI / teeth; }

double GearGeometry::ToothHalfAngle(double r) const { return spec.ToothHalfAngleAt(r); }

double GearGeometry::FlankHalfAngle(double r) const {
  if (flank_shape == FlankShape::kInvolute) return ToothHalfAngle(r);
  // The point of the segment root → tip at distance r from the centre: |A + s·D| = r, the larger
  // root of the quadratic in s (|A + s·D| grows along the segment, checked in MakeGearGeometry).
  const Eigen::Vector2d a = StraightFlankRoot(*this), d = StraightFlankTip(*this) - a;
  const double rr = std::clamp(r, root_radius, addendum_radius);
  const double b = a.dot(d), dd = d.squaredNorm();
  const double s = (-b + std::sqrt(std::max(0.0, b * b - dd * (a.squaredNorm() - rr * rr)))) / dd;
  const Eigen::Vector2d p = a + std::clamp(s, 0.0, 1.0) * d;
  return std::atan2(p.y(), p.x());
}

std::string FlankShapeName(FlankShape shape) { return EnumName(shape); }

FlankShape FlankShapeFromName(const std::string& name) { return EnumFromName<FlankShape>(name); }

GearGeometry MakeGearGeometry(const GearSpec& spec, FlankShape flank_shape) {
  spec.Validate("gear");
  GearGeometry g;
  g.spec = spec;
  g.flank_shape = flank_shape;
  g.teeth = spec.teeth;
  g.module_mm = spec.EffectiveModule();
  g.pressure_angle = spec.pressure_angle_deg * kDeg;
  g.pitch_radius = spec.PitchRadius();
  g.base_radius = spec.BaseRadius();
  g.addendum_radius = spec.addendum_radius_mm();
  g.root_radius = 0.5 * spec.EffectiveRootDiameter();
  g.tip_chamfer = spec.tip_chamfer_mm;
  g.tip_round = spec.tip_round_mm;
  g.face_width = spec.face_width_mm;
  g.boss_radius = 0.5 * spec.boss_diameter_mm;
  g.boss_height = spec.boss_diameter_mm > 0.0 ? spec.boss_height_mm : 0.0;
  if (!(g.pressure_angle > 0.0 && g.pressure_angle < 45.0 * kDeg)) {
    throw InputError("gear: pressure_angle_deg must be in (0, 45)");
  }
  // A profile shift moves the pitch circle towards either end, so only the involute's own limit
  // is checked: it must exist at the tip.
  if (!(g.addendum_radius > g.base_radius)) {
    throw InputError(
        "gear: the addendum circle must lie outside the base circle (module·teeth·"
        "cos(pressure angle)/2); check module_mm, addendum_diameter_mm and "
        "profile_shift");
  }
  if (flank_shape == FlankShape::kStraight) {
    const Eigen::Vector2d a = StraightFlankRoot(g), d = StraightFlankTip(g) - a;
    if (!(a.dot(d) > 0.0)) {
      throw InputError(
          "gear: a straight flank from the root point to the tip corner would pass "
          "inside the root circle; use the involute flank for this gear");
    }
  }
  g.sharp_tip_half_angle = g.ToothHalfAngle(g.addendum_radius);
  if (g.tip_round > 0.0) {
    const double r_flank_lo = flank_shape == FlankShape::kStraight
                                  ? g.root_radius
                                  : std::max(g.base_radius, g.root_radius);
    const double r_lo = std::max(r_flank_lo, g.addendum_radius - 2.0 * g.tip_round);
    g.flank_end_radius = SolveRoundTangentRadius(g, g.tip_round, r_lo);
    const Eigen::Vector2d centre = UpperFlank(g, g.flank_end_radius) -
                                   g.tip_round * UpperFlankOutwardNormal(g, g.flank_end_radius);
    g.tip_half_angle = std::atan2(centre.y(), centre.x());  // the land's tangent point is radial
    if (!(g.tip_half_angle > 0.0)) {
      throw InputError("gear: tip_round_mm " + std::to_string(g.tip_round) +
                       " leaves no tip land (the rounds of a tooth meet); reduce tip_round_mm");
    }
  } else {
    g.flank_end_radius = g.addendum_radius - g.tip_chamfer;
    g.tip_half_angle = g.sharp_tip_half_angle - g.tip_chamfer / g.addendum_radius;
  }
  if (!(g.tip_half_angle > 0.0)) {
    throw InputError(
        "gear: the teeth come to a point before the addendum circle (no tip land); "
        "reduce addendum_diameter_mm or tip_chamfer_mm");
  }
  if (!(g.ToothHalfAngle(g.root_radius) < 0.5 * g.PitchAngle())) {
    throw InputError("gear: neighbouring teeth overlap at the root circle");
  }
  if (!(g.face_width > 0.0)) throw InputError("gear: face_width_mm must be positive");
  return g;
}

Profile2d GearProfile(const GearGeometry& g) {
  Profile2d p;
  const double r_flank_end = g.flank_end_radius;
  const double r_root = g.root_radius;
  // Involute flanks are radial below the base circle; a straight flank runs from the root circle.
  const bool radial_foot = g.flank_shape == FlankShape::kInvolute && r_root < g.base_radius;
  const double r_inv_start = radial_foot ? g.base_radius : r_root;
  const double psi_root = g.ToothHalfAngle(r_root);
  const std::vector<TipCornerEnds> ends = TipCornerEndsLocal(g);
  // A round as a circular-arc piece from `from` to `to` about `centre`, turning CCW (the corner is
  // convex and the profile CCW) by less than π.
  auto round_piece = [&](const Eigen::Vector2d& centre, const Eigen::Vector2d& from,
                         const Eigen::Vector2d& to) {
    const Eigen::Vector2d u = from - centre, v = to - centre;
    const double a0 = std::atan2(u.y(), u.x());
    const double sweep = std::atan2(Cross(u, v), u.dot(v));
    const double rho = g.tip_round;
    return [=](double s) { return Eigen::Vector2d(centre + Polar(rho, a0 + s * sweep)); };
  };
  for (int k = 0; k < g.teeth; ++k) {
    const double c = k * g.PitchAngle();
    const double c_next = (k + 1) * g.PitchAngle();
    // Flank at the lower angle, outwards: radial below the base circle, involute above.
    if (radial_foot) {
      p.pieces.push_back([=](double s) {
        const double r = r_root + s * (g.base_radius - r_root);
        return Polar(r, c - g.ToothHalfAngle(r));
      });
    }
    p.pieces.push_back([=](double s) {
      const double r = r_inv_start + s * (r_flank_end - r_inv_start);
      return Polar(r, c - g.FlankHalfAngle(r));
    });
    if (g.tip_chamfer > 0.0) {
      const Eigen::Vector2d a = Polar(r_flank_end, c - g.FlankHalfAngle(r_flank_end));
      const Eigen::Vector2d b = Polar(g.addendum_radius, c - g.tip_half_angle);
      p.pieces.push_back([=](double s) { return Eigen::Vector2d(a + s * (b - a)); });
    }
    if (g.tip_round > 0.0) {
      const TipCornerEnds& e = ends[2 * k];
      p.pieces.push_back(round_piece(e.round_center, e.flank, e.land));
    }
    p.pieces.push_back([=](double s) {
      return Polar(g.addendum_radius, c - g.tip_half_angle + s * 2.0 * g.tip_half_angle);
    });
    if (g.tip_round > 0.0) {
      const TipCornerEnds& e = ends[2 * k + 1];
      p.pieces.push_back(round_piece(e.round_center, e.land, e.flank));
    }
    if (g.tip_chamfer > 0.0) {
      const Eigen::Vector2d a = Polar(g.addendum_radius, c + g.tip_half_angle);
      const Eigen::Vector2d b = Polar(r_flank_end, c + g.FlankHalfAngle(r_flank_end));
      p.pieces.push_back([=](double s) { return Eigen::Vector2d(a + s * (b - a)); });
    }
    p.pieces.push_back([=](double s) {
      const double r = r_flank_end + s * (r_inv_start - r_flank_end);
      return Polar(r, c + g.FlankHalfAngle(r));
    });
    if (radial_foot) {
      p.pieces.push_back([=](double s) {
        const double r = g.base_radius + s * (r_root - g.base_radius);
        return Polar(r, c + g.ToothHalfAngle(r));
      });
    }
    p.pieces.push_back([=](double s) {
      const double a0 = c + psi_root, a1 = c_next - psi_root;
      return Polar(r_root, a0 + s * (a1 - a0));
    });
  }
  return p;
}

std::vector<Eigen::Vector2d> TipCornersLocal(const GearGeometry& g) {
  std::vector<Eigen::Vector2d> corners;
  for (int k = 0; k < g.teeth; ++k) {
    const double c = k * g.PitchAngle();
    corners.push_back(Polar(g.addendum_radius, c - g.sharp_tip_half_angle));
    corners.push_back(Polar(g.addendum_radius, c + g.sharp_tip_half_angle));
  }
  return corners;
}

std::vector<TipCornerEnds> TipCornerEndsLocal(const GearGeometry& g) {
  std::vector<TipCornerEnds> ends;
  const double r_f = g.flank_end_radius;
  for (int k = 0; k < g.teeth; ++k) {
    const double c = k * g.PitchAngle();
    for (double side : {-1.0, 1.0}) {
      TipCornerEnds e;
      e.land = Polar(g.addendum_radius, c + side * g.tip_half_angle);
      e.flank = Polar(r_f, c + side * g.FlankHalfAngle(r_f));
      e.round_center = Polar(g.addendum_radius - g.tip_round, c + side * g.tip_half_angle);
      ends.push_back(e);
    }
  }
  return ends;
}

bool InsideGearProfile(const GearGeometry& g, const Eigen::Vector2d& p, double margin) {
  const double r = p.norm();
  if (r >= g.addendum_radius - margin) return false;
  if (r <= g.root_radius - margin) return true;
  const double phi = std::atan2(p.y(), p.x());
  const double rel = Wrap(phi - std::round(phi / g.PitchAngle()) * g.PitchAngle());
  if (!(std::abs(rel) < g.FlankHalfAngle(r) - margin / r)) return false;
  if (g.tip_chamfer <= 0.0 && g.tip_round <= 0.0) return true;
  // Inside the sharp tooth: take out the cut-away corner, seen in tooth 0's upper corner.
  const Eigen::Vector2d q = ToUpperCornerFrame(g, p);
  const Eigen::Vector2d land = Polar(g.addendum_radius, g.tip_half_angle);
  const Eigen::Vector2d flank = UpperFlank(g, g.flank_end_radius);
  if (g.tip_chamfer > 0.0) {
    // The profile runs land → flank here, CCW: material lies left of the chamfer.
    return Cross(flank - land, q - land) / (flank - land).norm() > margin;
  }
  // The cut-away corner is the part of the sharp tooth in the round's sector (between the rays
  // from its centre to the two tangent points, towards the virtual corner) outside the round.
  const Eigen::Vector2d centre = Polar(g.addendum_radius - g.tip_round, g.tip_half_angle);
  const bool in_sector =
      Cross(land - centre, q - centre) >= 0.0 && Cross(q - centre, flank - centre) >= 0.0;
  return !(in_sector && (q - centre).norm() > g.tip_round - margin);
}

int GearFrameTruth::visible_corners() const {
  return static_cast<int>(std::count(tip_corner_visible.begin(), tip_corner_visible.end(), true));
}

RigidPose GearPose(double tilt_deg, double azimuth_deg, double phase_deg,
                   const Eigen::Vector3d& center_mm) {
  const double az = azimuth_deg * kDeg;
  // Rotating about (−sin az, cos az, 0) tips the axis from +z towards (cos az, sin az, 0).
  const Eigen::Vector3d axis(-std::sin(az), std::cos(az), 0.0);
  RigidPose pose;
  pose.R = (Eigen::AngleAxisd(tilt_deg * kDeg, axis) *
            Eigen::AngleAxisd(phase_deg * kDeg, Eigen::Vector3d::UnitZ()))
               .toRotationMatrix();
  pose.t = center_mm;
  return pose;
}

namespace {

// Distance from p to the rectangle of f (0 inside).
double DistanceToFixture(const DarkFixture& f, const Eigen::Vector2d& p) {
  const double dx = std::max({f.x0 - p.x(), 0.0, p.x() - f.x1});
  const double dy = std::max({f.y0 - p.y(), 0.0, p.y() - f.y1});
  return std::hypot(dx, dy);
}

bool UnderAFixture(const std::vector<DarkFixture>& fixtures, const Eigen::Vector2d& px,
                   double margin_px) {
  for (const DarkFixture& f : fixtures) {
    if (DistanceToFixture(f, px) <= margin_px) return true;
  }
  return false;
}

GearFrameTruth ComputeTruth(const Camera& camera, const GearSpec& spec, const RigidPose& pose,
                            const GearOccluder& occluder, double visibility_margin_px,
                            FlankShape flank_shape, const std::vector<DarkFixture>& fixtures) {
  const GearGeometry g = MakeGearGeometry(spec, flank_shape);
  GearFrameTruth truth;
  truth.camera_from_gear = pose;
  truth.center_mm = pose.t;
  truth.normal = pose.R.col(2);
  truth.tilt_deg = std::acos(std::clamp(truth.normal.z(), -1.0, 1.0)) / kDeg;
  truth.center_px = ProjectPoint(camera, pose.t, "gear centre");
  const Eigen::Matrix3d H = PlaneHomography(camera.K(), pose.R, pose.t);
  truth.addendum_conic_ideal = ImageOfCircle(H, g.addendum_radius);
  truth.addendum_conic_ideal /= truth.addendum_conic_ideal.norm();
  const EllipseFromConicResult e = EllipseFromConic(truth.addendum_conic_ideal);
  if (e.ellipse) truth.addendum_ellipse_ideal = *e.ellipse;

  const Eigen::Vector3d camera_local = pose.Inverse().t;
  const double margin_mm = visibility_margin_px * pose.t.z() / camera.fx();
  const double z_occ = OccluderZ(g, occluder);
  constexpr int kSteps = 128;
  // True when the viewing ray through local point q (z = 0) meets no material: neither the body
  // behind it, nor the boss or the occluder in front of it.
  auto ray_is_clear = [&](const Eigen::Vector2d& q) {
    const Eigen::Vector3d q3(q.x(), q.y(), 0.0);
    const Eigen::Vector3d d = q3 - camera_local;
    auto on_ray = [&](double z) -> Eigen::Vector2d { return (q3 + d * (z / d.z())).head<2>(); };
    for (int k = 1; k <= kSteps; ++k) {
      if (InsideGearProfile(g, on_ray(g.face_width * k / kSteps), margin_mm)) return false;
    }
    for (int k = 0; k < kSteps && g.boss_radius > 0.0; ++k) {
      if (on_ray(-g.boss_height * (kSteps - k) / kSteps).norm() < g.boss_radius - margin_mm) {
        return false;
      }
    }
    return !InsideSector(occluder, g, on_ray(z_occ), margin_mm);
  };
  const std::vector<Eigen::Vector2d> corners = TipCornersLocal(g);
  const std::vector<TipCornerEnds> ends = TipCornerEndsLocal(g);
  const bool cut = g.tip_chamfer > 0.0 || g.tip_round > 0.0;
  auto project_local = [&](const Eigen::Vector2d& q, const char* what) {
    return ProjectPoint(camera, pose * Eigen::Vector3d(q.x(), q.y(), 0.0), what);
  };
  // Probe distance along the two edges that meet at a corner: 3 px, at most half the tip land.
  const double probe_mm =
      std::min(3.0 * pose.t.z() / camera.fx(), 0.5 * g.tip_half_angle * g.addendum_radius);
  for (size_t i = 0; i < corners.size(); ++i) {
    const Eigen::Vector2d& c = corners[i];
    const Eigen::Vector2d px = project_local(c, "tip corner");
    truth.tip_corners_px.push_back(px);
    truth.tip_land_ends_px.push_back(cut ? project_local(ends[i].land, "tip land end") : px);
    truth.tip_flank_ends_px.push_back(cut ? project_local(ends[i].flank, "tip flank end") : px);
    const double m = visibility_margin_px + 1.0;
    bool visible = px.x() >= m && px.y() >= m && px.x() <= camera.width() - 1 - m &&
                   px.y() <= camera.height() - 1 - m;
    // A tip corner shows as such only if it and both edges meeting there (tip land and flank,
    // probed beyond a chamfer or round) are on the silhouette; where a tilt sweeps the far face
    // past it, the corner may still touch the outline but no longer looks like a tooth-tip corner.
    const double side = (i % 2 == 0) ? 1.0 : -1.0;  // towards the tooth centre along the land
    const double a = std::atan2(c.y(), c.x());
    const double tooth = std::round(a / g.PitchAngle()) * g.PitchAngle();
    const double a_land = std::atan2(ends[i].land.y(), ends[i].land.x());
    const Eigen::Vector2d on_land =
        Polar(g.addendum_radius, a_land + side * probe_mm / g.addendum_radius);
    const double r_flank = g.flank_end_radius - probe_mm;
    const Eigen::Vector2d on_flank = Polar(r_flank, tooth - side * g.FlankHalfAngle(r_flank));
    visible = visible && ray_is_clear(c) && ray_is_clear(on_land) && ray_is_clear(on_flank);
    if (cut) visible = visible && ray_is_clear(ends[i].land) && ray_is_clear(ends[i].flank);
    // An image-plane fixture hides the corner when it covers the corner or either probed edge.
    if (visible && !fixtures.empty()) {
      for (const Eigen::Vector2d& q : {c, on_land, on_flank, ends[i].land, ends[i].flank}) {
        if (UnderAFixture(fixtures, project_local(q, "tip corner probe"), visibility_margin_px)) {
          visible = false;
          break;
        }
      }
    }
    truth.tip_corner_visible.push_back(visible);
  }
  return truth;
}

}  // namespace

GearFrameTruth ComputeGearTruth(const Camera& camera, const GearSpec& spec, const RigidPose& pose,
                                const GearOccluder& occluder, double visibility_margin_px) {
  return ComputeTruth(camera, spec, pose, occluder, visibility_margin_px, FlankShape::kInvolute,
                      {});
}

GearFrameTruth ComputeGearTruth(const Camera& camera, const GearSpec& spec, const RigidPose& pose,
                                const GearOccluder& occluder, const GearRenderOptions& options) {
  return ComputeTruth(camera, spec, pose, occluder, options.visibility_margin_px,
                      options.flank_shape, options.fixtures);
}

std::vector<Polygon> GearSilhouettePolygons(const Camera& camera, const GearSpec& spec,
                                            const RigidPose& pose, const GearOccluder& occluder,
                                            const CurveSamplingOptions& sampling,
                                            FlankShape flank_shape) {
  const GearGeometry g = MakeGearGeometry(spec, flank_shape);
  std::vector<Polygon> polygons =
      ProjectPrism(camera, pose, GearProfile(g), 0.0, g.face_width, sampling);
  if (g.boss_radius > 0.0 && g.boss_height > 0.0) {
    auto boss =
        ProjectPrism(camera, pose, DiscProfile(g.boss_radius), -g.boss_height, 0.0, sampling);
    polygons.insert(polygons.end(), boss.begin(), boss.end());
  }
  if (occluder.fraction > 0.0) {
    const double a0 = occluder.start_deg * kDeg;
    const double a1 = a0 + 2.0 * M_PI * std::min(occluder.fraction, 0.999);
    const Profile2d sector = SectorProfile(a0, a1, occluder.inner_radius_factor * g.root_radius,
                                           g.addendum_radius + occluder.outer_margin_mm);
    const double z = OccluderZ(g, occluder);
    auto plate = ProjectPrism(camera, pose, sector, z, z, sampling);
    polygons.insert(polygons.end(), plate.begin(), plate.end());
  }
  return polygons;
}

std::vector<DarkFixture> FixtureBands(int width, int height, double band_px, double level) {
  const double x0 = -0.5, x1 = width - 0.5;
  return {{x0, -0.5, x1, -0.5 + band_px, level},
          {x0, height - 0.5 - band_px, x1, height - 0.5, level}};
}

std::vector<DarkFixture> FrameSurround(int width, int height, double border_px, double level) {
  std::vector<DarkFixture> f = FixtureBands(width, height, border_px, level);
  f.push_back({-0.5, -0.5, -0.5 + border_px, height - 0.5, level});
  f.push_back({width - 0.5 - border_px, -0.5, width - 0.5, height - 0.5, level});
  return f;
}

void GearRenderOptions::Validate() const {
  const GearRenderOptions& o = *this;
  auto in_unit = [](double v, const std::string& name) {
    if (!(v >= 0.0 && v <= 1.0)) {
      throw InputError(name + " must be in [0, 1], got " + std::to_string(v));
    }
  };
  in_unit(o.background_level, "background_level");
  in_unit(o.part_level, "part_level");
  if (!(std::abs(o.backlight_ramp) < 2.0)) {
    throw InputError("backlight_ramp must be in (-2, 2), got " + std::to_string(o.backlight_ramp));
  }
  if (!std::isfinite(o.backlight_ramp_angle_deg)) {
    throw InputError("backlight_ramp_angle_deg must be finite");
  }
  if (!(o.vignetting >= 0.0 && o.vignetting < 1.0)) {
    throw InputError("vignetting must be in [0, 1), got " + std::to_string(o.vignetting));
  }
  in_unit(o.glints.fraction, "glints.fraction");
  in_unit(o.glints.level, "glints.level");
  if (!(o.glints.radius_px > 0.0 && o.glints.radius_px <= 50.0)) {
    throw InputError("glints.radius_px must be in (0, 50], got " +
                     std::to_string(o.glints.radius_px));
  }
  if (!(o.glints.inset_px >= 0.0 && std::isfinite(o.glints.inset_px))) {
    throw InputError("glints.inset_px must be finite and >= 0");
  }
  for (size_t i = 0; i < o.fixtures.size(); ++i) {
    const DarkFixture& f = o.fixtures[i];
    const std::string name = "fixtures[" + std::to_string(i) + "]";
    if (!(f.x1 > f.x0 && f.y1 > f.y0) || !std::isfinite(f.x0 + f.x1 + f.y0 + f.y1)) {
      throw InputError(name + ": the rectangle needs x0 < x1 and y0 < y1 (finite pixels)");
    }
    in_unit(f.level, name + ".level");
  }
  if (o.file_format != "png" && o.file_format != "jpeg") {
    throw InputError("file_format must be png or jpeg, got '" + o.file_format + "'");
  }
  if (o.file_format == "jpeg" && ContainerBits(o.imaging) != 8) {
    throw InputError("file_format jpeg needs 8-bit output (bit_depth 8 in an 8-bit container)");
  }
  if (!(o.jpeg_quality >= 1 && o.jpeg_quality <= 100)) {
    throw InputError("jpeg_quality must be in [1, 100], got " + std::to_string(o.jpeg_quality));
  }
  try {
    o.imaging.Validate();
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("imaging: ") + e.what());
  }
}

std::vector<int> GlintTeeth(const GearFrameTruth& truth, const GearRenderOptions& options,
                            int frame_index) {
  std::vector<int> teeth;
  if (options.glints.fraction <= 0.0) return teeth;
  const int n = static_cast<int>(truth.tip_corner_visible.size() / 2);
  for (int k = 0; k < n; ++k) {
    if (!truth.tip_corner_visible[2 * k] || !truth.tip_corner_visible[2 * k + 1]) continue;
    NormalStream draw(MixKeys(options.imaging.seed, 0x611A7ull + static_cast<uint64_t>(frame_index),
                              static_cast<uint64_t>(k)));
    if (draw.Uniform() < options.glints.fraction) teeth.push_back(k);
  }
  return teeth;
}

namespace {

// Image-plane discs of the glints: centred on the tooth's axis, `inset_px` plus their radius
// inside the tip circle (converted at the addendum centre's scale).
std::vector<Polygon> GlintPolygons(const Camera& camera, const GearGeometry& g,
                                   const RigidPose& pose, const GearGlints& glints,
                                   const std::vector<int>& teeth) {
  constexpr int kVertices = 96;  // chord error r·(1 − cos(π/96)) < 1e-3 px for r ≤ 2 px
  const double mm_per_px = pose.t.z() / camera.fx();
  const double r_local = g.addendum_radius - (glints.inset_px + glints.radius_px) * mm_per_px;
  std::vector<Polygon> polygons;
  for (int k : teeth) {
    const Eigen::Vector2d q = Polar(r_local, k * g.PitchAngle());
    const Eigen::Vector2d c =
        ProjectPoint(camera, pose * Eigen::Vector3d(q.x(), q.y(), 0.0), "glint");
    Polygon disc;
    for (int i = 0; i < kVertices; ++i)
      disc.push_back(c + Polar(glints.radius_px, 2.0 * M_PI * i / kVertices));
    polygons.push_back(disc);
  }
  return polygons;
}

Polygon FixtureRectangle(const DarkFixture& f) {
  return {{f.x0, f.y0}, {f.x1, f.y0}, {f.x1, f.y1}, {f.x0, f.y1}};
}

// image ← image·(1 − F) + level·F for each fixture's coverage F, in order.
void CompositeFixtures(const std::vector<cv::Mat>& coverages,
                       const std::vector<DarkFixture>& fixtures, double full_scale,
                       cv::Mat* image) {
  for (size_t i = 0; i < fixtures.size(); ++i) {
    const cv::Mat& f = coverages[i];
    *image = *image - image->mul(f) + f * (fixtures[i].level * full_scale);
  }
}

// The frame's ideal irradiance and, in `structure`, the same scene without the smooth
// illumination fields (ramp, vignetting): FormImage's edge map. `structure` is left empty when
// there are no such fields (the irradiance is its own edge map).
cv::Mat RenderIrradiance(const Camera& camera, const GearSpec& spec, const RigidPose& pose,
                         const GearOccluder& occluder, const GearRenderOptions& o,
                         const std::vector<int>& glint_teeth, cv::Mat* structure) {
  o.Validate();
  const double fs = FullScaleDn(o.imaging.bit_depth);
  const int w = camera.width(), h = camera.height();
  const std::vector<Polygon> silhouette =
      GearSilhouettePolygons(camera, spec, pose, occluder, o.sampling, o.flank_shape);
  std::vector<CoverageLayer> layers = {{silhouette, (o.part_level - o.background_level) * fs}};
  if (!glint_teeth.empty()) {
    // The discs lie inside the part's silhouette, so they add (glint − part) to it.
    const GearGeometry g = MakeGearGeometry(spec, o.flank_shape);
    layers.push_back({GlintPolygons(camera, g, pose, o.glints, glint_teeth),
                      (o.glints.level - o.part_level) * fs});
  }
  cv::Mat image = RasterizeLayers(w, h, o.background_level * fs, layers, o.raster);
  std::vector<cv::Mat> fixture_cover;
  for (const DarkFixture& f : o.fixtures) {
    fixture_cover.push_back(RasterizeCoverage(w, h, {FixtureRectangle(f)}, o.raster));
  }
  const bool lit = o.backlight_ramp != 0.0 || o.vignetting > 0.0;
  if (lit) {
    *structure = image.clone();
    CompositeFixtures(fixture_cover, o.fixtures, fs, structure);
  }
  if (o.backlight_ramp != 0.0) {
    // The backlight seen around the part: (ramp − 1)·background·(1 − part coverage).
    const cv::Mat part = RasterizeCoverage(w, h, silhouette, o.raster);
    cv::Mat ramp = BacklightRampField(w, h, o.backlight_ramp, o.backlight_ramp_angle_deg) - 1.0;
    image += (ramp * (o.background_level * fs)).mul(1.0 - part);
  }
  CompositeFixtures(fixture_cover, o.fixtures, fs, &image);
  if (o.vignetting > 0.0) image = image.mul(VignettingField(w, h, o.vignetting));
  return image;
}

}  // namespace

cv::Mat RenderGearIdeal(const Camera& camera, const GearSpec& spec, const RigidPose& pose,
                        const GearOccluder& occluder, const GearRenderOptions& options,
                        int frame_index) {
  std::vector<int> glint_teeth;
  if (options.glints.fraction > 0.0) {
    glint_teeth =
        GlintTeeth(ComputeGearTruth(camera, spec, pose, occluder, options), options, frame_index);
  }
  cv::Mat structure;
  return RenderIrradiance(camera, spec, pose, occluder, options, glint_teeth, &structure);
}

GearFrame RenderGearFrame(const Camera& camera, const GearSpec& spec, const RigidPose& pose,
                          const GearOccluder& occluder, const GearRenderOptions& options,
                          int frame_index) {
  GearFrame frame;
  frame.truth = ComputeGearTruth(camera, spec, pose, occluder, options);
  frame.truth.glint_teeth = GlintTeeth(frame.truth, options, frame_index);
  cv::Mat structure;
  const cv::Mat ideal =
      RenderIrradiance(camera, spec, pose, occluder, options, frame.truth.glint_teeth, &structure);
  frame.image = FormImage(ideal, options.imaging, static_cast<uint64_t>(frame_index), structure);
  return frame;
}

std::vector<RigidPose> SampleGearPoses(const Camera& camera, const GearSpec& spec, int n,
                                       uint64_t seed, const GearPoseSamplingOptions& o) {
  if (n < 1) throw std::invalid_argument("number of frames must be >= 1, got " + std::to_string(n));
  o.Validate();
  const GearGeometry g = MakeGearGeometry(spec);
  NormalStream rng(MixKeys(seed, 0x6EA2F2A3Eull));
  // Outermost circles of the solid: tips at both end faces and the boss top.
  std::vector<std::pair<double, double>> rims = {{g.addendum_radius, 0.0},
                                                 {g.addendum_radius, g.face_width}};
  if (g.boss_radius > 0.0) rims.emplace_back(g.boss_radius, -g.boss_height);
  std::vector<RigidPose> poses;
  for (int i = 0; i < n; ++i) {
    bool found = false;
    for (int attempt = 0; attempt < 200 && !found; ++attempt) {
      const double shrink = 1.0 - attempt / 200.0;
      const double tilt = o.tilt_deg + o.tilt_jitter_deg * rng.Uniform();
      const double azimuth = 360.0 * rng.Uniform();
      const double phase = 360.0 * rng.Uniform();
      const Eigen::Vector3d c((2.0 * rng.Uniform() - 1.0) * o.lateral_jitter_mm * shrink,
                              (2.0 * rng.Uniform() - 1.0) * o.lateral_jitter_mm * shrink,
                              o.distance_mm + o.depth_jitter_mm * rng.Uniform());
      const RigidPose pose = GearPose(tilt, azimuth, phase, c);
      bool inside = true;
      for (const auto& [radius, z] : rims) {
        for (int k = 0; k < 180 && inside; ++k) {
          const Eigen::Vector3d p(radius * std::cos(k * 2 * kDeg), radius * std::sin(k * 2 * kDeg),
                                  z);
          const auto px = camera.Project(pose * p);
          inside = px && px->x() >= o.margin_px && px->y() >= o.margin_px &&
                   px->x() <= camera.width() - 1 - o.margin_px &&
                   px->y() <= camera.height() - 1 - o.margin_px;
        }
      }
      if (inside) {
        poses.push_back(pose);
        found = true;
      }
    }
    if (!found) {
      throw std::invalid_argument("gear pose sampling: the part does not fit the image at " +
                                  std::to_string(o.distance_mm) + " mm; increase the distance");
    }
  }
  return poses;
}

namespace {

nlohmann::json RenderOptionsJson(const GearRenderOptions& o) {
  const ImagingOptions& im = o.imaging;
  nlohmann::json fixtures = nlohmann::json::array();
  for (const DarkFixture& f : o.fixtures) {
    fixtures.push_back(
        {{"x0", f.x0}, {"y0", f.y0}, {"x1", f.x1}, {"y1", f.y1}, {"level", f.level}});
  }
  return {{"psf", PsfKindName(im.psf)},
          {"blur_sigma_px", im.blur_sigma_px},
          {"blur_radius_sigmas", im.blur_radius_sigmas},
          {"disc_radius_px", im.disc_radius_px},
          {"motion_length_px", im.motion_length_px},
          {"motion_angle_deg", im.motion_angle_deg},
          {"read_noise_dn", im.read_noise_dn},
          {"electrons_per_dn", im.electrons_per_dn},
          {"bit_depth", im.bit_depth},
          {"container_bits", ContainerBits(im)},
          {"align", BitAlignName(im.align)},
          {"seed", im.seed},
          {"file_format", o.file_format},
          {"jpeg_quality", o.jpeg_quality},
          {"background_level", o.background_level},
          {"part_level", o.part_level},
          {"flank_shape", FlankShapeName(o.flank_shape)},
          {"backlight_ramp", o.backlight_ramp},
          {"backlight_ramp_angle_deg", o.backlight_ramp_angle_deg},
          {"vignetting", o.vignetting},
          {"glints",
           {{"fraction", o.glints.fraction},
            {"level", o.glints.level},
            {"radius_px", o.glints.radius_px},
            {"inset_px", o.glints.inset_px}}},
          {"fixtures", fixtures},
          {"visibility_margin_px", o.visibility_margin_px},
          {"max_chord_error_px", o.sampling.max_chord_error_px},
          {"subrows_per_pixel", o.raster.subrows_per_pixel}};
}

}  // namespace

std::string GearTruthJson(const std::string& camera_json, const GearSpec& spec,
                          const GearRenderOptions& options,
                          const std::vector<GearTruthFrame>& frames) {
  nlohmann::json j;
  j["format"] = "circlemetry.synth_gear_truth/1";
  j["camera"] = nlohmann::json::parse(camera_json);
  j["gear"] = {{"addendum_diameter_mm", spec.addendum_diameter_mm},
               {"teeth", spec.teeth},
               {"module_mm", spec.EffectiveModule()},
               {"root_diameter_mm", spec.EffectiveRootDiameter()},
               {"pressure_angle_deg", spec.pressure_angle_deg},
               {"face_width_mm", spec.face_width_mm},
               {"tip_chamfer_mm", spec.tip_chamfer_mm},
               {"tip_round_mm", spec.tip_round_mm},
               {"boss_diameter_mm", spec.boss_diameter_mm},
               {"boss_height_mm", spec.boss_height_mm}};
  j["gear"]["profile_shift"] = spec.profile_shift;
  j["gear"]["addendum_coefficient"] = spec.addendum_coefficient;
  j["render"] = RenderOptionsJson(options);
  j["frames"] = nlohmann::json::array();
  for (const GearTruthFrame& f : frames) {
    const GearFrameTruth& t = f.truth;
    nlohmann::json corners = nlohmann::json::array(), visible = nlohmann::json::array();
    nlohmann::json land_ends = nlohmann::json::array(), flank_ends = nlohmann::json::array();
    for (size_t i = 0; i < t.tip_corners_px.size(); ++i) {
      corners.push_back({t.tip_corners_px[i].x(), t.tip_corners_px[i].y()});
      visible.push_back(static_cast<bool>(t.tip_corner_visible[i]));
    }
    for (size_t i = 0; i < t.tip_land_ends_px.size() && i < t.tip_flank_ends_px.size(); ++i) {
      land_ends.push_back({t.tip_land_ends_px[i].x(), t.tip_land_ends_px[i].y()});
      flank_ends.push_back({t.tip_flank_ends_px[i].x(), t.tip_flank_ends_px[i].y()});
    }
    nlohmann::json conic = nlohmann::json::array();
    for (int r = 0; r < 3; ++r) {
      conic.push_back({t.addendum_conic_ideal(r, 0), t.addendum_conic_ideal(r, 1),
                       t.addendum_conic_ideal(r, 2)});
    }
    const EllipseParams& e = t.addendum_ellipse_ideal;
    nlohmann::json frame = {
        {"file", f.file},
        {"center_mm", Vec3(t.center_mm)},
        {"normal", Vec3(t.normal)},
        {"center_px", {t.center_px.x(), t.center_px.y()}},
        {"tip_corners_px", corners},
        {"tip_corner_visible", visible},
        {"tip_land_ends_px", land_ends},
        {"tip_flank_ends_px", flank_ends},
        {"visible_corners", t.visible_corners()},
        {"rvec", Vec3(t.camera_from_gear.Rvec())},
        {"tvec", Vec3(t.camera_from_gear.t)},
        {"tilt_deg", t.tilt_deg},
        {"addendum_ellipse_ideal",
         {{"cx", e.cx}, {"cy", e.cy}, {"a", e.a}, {"b", e.b}, {"angle_deg", e.angle_rad / kDeg}}},
        {"addendum_conic_ideal", conic},
        {"occluder", {{"fraction", f.occluder.fraction}, {"start_deg", f.occluder.start_deg}}},
        {"glint_teeth", t.glint_teeth}};
    if (!f.extra_json.empty()) frame.update(nlohmann::json::parse(f.extra_json));
    j["frames"].push_back(frame);
  }
  return j.dump(1) + "\n";
}

void GearPoseSamplingOptions::Validate() const {
  const std::string what = "gear pose sampling: ";
  if (!(distance_mm > 0.0 && std::isfinite(distance_mm))) {
    throw std::invalid_argument(what + "distance_mm must be a positive number");
  }
  if (!(depth_jitter_mm >= 0.0 && lateral_jitter_mm >= 0.0 &&
        std::isfinite(depth_jitter_mm + lateral_jitter_mm))) {
    throw std::invalid_argument(what + "depth_jitter_mm and lateral_jitter_mm must be >= 0");
  }
  // A negative margin lets the gear leave the frame (frames cut by the border).
  if (std::isnan(margin_px)) throw std::invalid_argument(what + "margin_px must be a number");
  if (!(tilt_deg >= 0.0 && tilt_jitter_deg >= 0.0 && tilt_deg + tilt_jitter_deg < 60.0)) {
    throw std::invalid_argument(what + "tilt_deg + tilt_jitter_deg must be in [0, 60) deg");
  }
}

}  // namespace circlemetry::synth
