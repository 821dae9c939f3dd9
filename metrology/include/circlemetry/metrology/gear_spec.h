// The measured part (gear.yaml, docs/design.md#gear).
//
// Only addendum_diameter_mm and teeth are required: they are all the measurement needs (the
// measured tip circle is the reference). The rest is what a gear drawing gives — module, pressure
// angle, profile shift, addendum coefficient, tip chamfer or round, root diameter — and tells the
// detector the tooth's shape where it needs one (tip-land width, tooth depth), and the synthetic
// generator what to render. The tooth geometry here is that of the standard involute spur gear
// (ISO 21771): it is the spec's, not any renderer's.
#pragma once

#include <string>
#include <vector>

namespace circlemetry {

// A laser-tracker sphere target (SMR) mounted on the part or fixture.
struct SphereTargetSpec {
  std::string name;
  double radius_mm = 19.05;  // 1.5" SMR
};

struct GearSpec {
  double addendum_diameter_mm = 188.8;
  int teeth = 116;
  // Derived when absent (0): module = addendum / (teeth + 2·addendum_coefficient +
  // 2·profile_shift), root = module·(teeth − 2·(addendum_coefficient + 0.25) + 2·profile_shift)
  // (the standard basic rack's 0.25·module clearance).
  double module_mm = 0.0;
  double root_diameter_mm = 0.0;
  double pressure_angle_deg = 20.0;
  // Profile shift coefficient x (the rack moved out by x·module: thicker teeth, narrower gaps)
  // and addendum coefficient h_a* (addendum = h_a*·module; 1 for the standard basic rack; stub
  // teeth ~0.8).
  double profile_shift = 0.0;
  double addendum_coefficient = 1.0;
  double face_width_mm = 20.0;
  double tip_chamfer_mm = 0.0;  // 0 = sharp tip corners
  // Radius of the round joining tip land and flank (tangent to both); 0 = sharp. A tooth tip has
  // either a chamfer or a round, not both.
  double tip_round_mm = 0.0;
  // The upper end face disc (boss) above the teeth; it hides teeth when the axis is tilted.
  double boss_diameter_mm = 0.0;  // 0 = no boss
  double boss_height_mm = 0.0;
  std::vector<SphereTargetSpec> targets;

  double addendum_radius_mm() const { return 0.5 * addendum_diameter_mm; }
  double EffectiveModule() const;
  double EffectiveRootDiameter() const;
  double PitchRadius() const { return 0.5 * EffectiveModule() * teeth; }
  double BaseRadius() const;
  // Half the angular thickness of the involute tooth at radius r (rad, zero backlash):
  // ψ(r) = π/(2z) + 2x·tan α / z + inv α − inv α_r, cos α_r = r_b / r. Below the base circle the
  // involute does not exist and the flank's shape is not specified (a generator or a cutter
  // decides it); the value at the base circle is returned there.
  double ToothHalfAngleAt(double r_mm) const;
  // ψ at the addendum circle: half the angle between the virtual sharp tip corners (a chamfer or
  // round cuts them, the extended tip land and flank still meet there). > 0 for a valid spec.
  double TipHalfAngle() const { return ToothHalfAngleAt(addendum_radius_mm()); }
  // Throws InputError naming `source` and the field.
  void Validate(const std::string& source = "gear") const;
};

GearSpec ReadGearYaml(const std::string& path);
GearSpec ParseGearYaml(const std::string& text, const std::string& source = "gear.yaml");
std::string GearToYaml(const GearSpec& gear);
void WriteGearYaml(const std::string& path, const GearSpec& gear);  // atomic

}  // namespace circlemetry
