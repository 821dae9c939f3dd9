// The measured part (gear.yaml, DESIGN.md "File formats").
//
// Only addendum_diameter_mm and teeth are required: they are all the measurement needs. The rest
// describes the part well enough for the synthetic generator to render it (involute spur gear with
// an end-face boss above the teeth) and for the detector to bound its search (root circle).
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
  // Derived when absent: module = addendum / (teeth + 2), root = module·(teeth − 2.5).
  double module_mm = 0.0;
  double root_diameter_mm = 0.0;
  double pressure_angle_deg = 20.0;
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
  // Throws InputError naming `source` and the field.
  void Validate(const std::string& source = "gear") const;
};

GearSpec ReadGearYaml(const std::string& path);
GearSpec ParseGearYaml(const std::string& text, const std::string& source = "gear.yaml");
std::string GearToYaml(const GearSpec& gear);
void WriteGearYaml(const std::string& path, const GearSpec& gear);  // atomic

}  // namespace circlemetry
