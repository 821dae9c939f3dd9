#include "circlemetry/metrology/gear_spec.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <sstream>
#include <utility>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/limits.h"
#include "circlemetry/core/math_constants.h"

namespace circlemetry {

namespace {
double Involute(double a) { return std::tan(a) - a; }

// A double-quoted YAML scalar, escaped by yaml-cpp, so that any name reads back as itself
// (names with ": ", "#", "}", quotes or leading spaces included).
std::string YamlQuoted(const std::string& s) {
  YAML::Emitter e;
  e << YAML::DoubleQuoted << s;
  return e.c_str();
}
}  // namespace

double GearSpec::EffectiveModule() const {
  return module_mm > 0.0
             ? module_mm
             : addendum_diameter_mm / (teeth + 2.0 * addendum_coefficient + 2.0 * profile_shift);
}

double GearSpec::EffectiveRootDiameter() const {
  return root_diameter_mm > 0.0 ? root_diameter_mm
                                : EffectiveModule() * (teeth - 2.0 * (addendum_coefficient + 0.25) +
                                                       2.0 * profile_shift);
}

double GearSpec::BaseRadius() const {
  return PitchRadius() * std::cos(pressure_angle_deg * kPi / 180.0);
}

double GearSpec::ToothHalfAngleAt(double r_mm) const {
  const double alpha = pressure_angle_deg * kPi / 180.0;
  const double r_base = BaseRadius();
  const double alpha_r = std::acos(std::min(1.0, r_base / std::max(r_mm, r_base)));
  return kPi / (2.0 * teeth) + 2.0 * profile_shift * std::tan(alpha) / teeth + Involute(alpha) -
         Involute(alpha_r);
}

void GearSpec::Validate(const std::string& source) const {
  auto fail = [&](const std::string& what) { throw InputError(source + ": " + what); };
  // YAML reads .inf and .nan as numbers; none of them is a size or a coefficient.
  const std::pair<const char*, double> numbers[] = {{"addendum_diameter_mm", addendum_diameter_mm},
                                                    {"module_mm", module_mm},
                                                    {"root_diameter_mm", root_diameter_mm},
                                                    {"pressure_angle_deg", pressure_angle_deg},
                                                    {"profile_shift", profile_shift},
                                                    {"addendum_coefficient", addendum_coefficient},
                                                    {"face_width_mm", face_width_mm},
                                                    {"tip_chamfer_mm", tip_chamfer_mm},
                                                    {"tip_round_mm", tip_round_mm},
                                                    {"boss_diameter_mm", boss_diameter_mm},
                                                    {"boss_height_mm", boss_height_mm}};
  for (const auto& [name, value] : numbers) {
    if (!std::isfinite(value)) fail(std::string(name) + " must be a finite number");
  }
  if (!(addendum_diameter_mm > 0.0) || !std::isfinite(addendum_diameter_mm))
    fail("addendum_diameter_mm must be positive");
  if (teeth < 6) fail("teeth must be >= 6, got " + std::to_string(teeth));
  if (teeth > limits::kMaxTeeth) {
    fail("teeth " + std::to_string(teeth) + " exceeds " + std::to_string(limits::kMaxTeeth));
  }
  if (module_mm < 0.0 || !std::isfinite(module_mm)) fail("module_mm must be >= 0");
  if (module_mm > 0.0) {
    // The drawing's module fixes the tip diameter, m·(z + 2·(ha + x)); a module that disagrees
    // with addendum_diameter_mm by more than a tip shortening would is a typo, and the tooth
    // shape taken from it would be wrong.
    const double implied = module_mm * (teeth + 2.0 * (addendum_coefficient + profile_shift));
    if (std::abs(implied - addendum_diameter_mm) > 0.1 * addendum_diameter_mm) {
      std::ostringstream s;
      s << "module_mm " << module_mm << " with " << teeth << " teeth gives an addendum diameter of "
        << implied << " mm (m·(z + 2·(ha + x))), but addendum_diameter_mm is "
        << addendum_diameter_mm << ": check module_mm, teeth, profile_shift";
      fail(s.str());
    }
  }
  const double root = EffectiveRootDiameter();
  if (!(root > 0.0) || root >= addendum_diameter_mm)
    fail("root_diameter_mm " + std::to_string(root) + " must be in (0, addendum_diameter_mm)");
  if (!(pressure_angle_deg > 5.0 && pressure_angle_deg < 35.0))
    fail("pressure_angle_deg must be in (5, 35)");
  if (!(profile_shift >= -1.0 && profile_shift <= 1.5))
    fail("profile_shift must be in [-1, 1.5], got " + std::to_string(profile_shift));
  if (!(addendum_coefficient >= 0.5 && addendum_coefficient <= 1.5))
    fail("addendum_coefficient must be in [0.5, 1.5], got " + std::to_string(addendum_coefficient));
  if (!(TipHalfAngle() > 0.0))
    fail(
        "the teeth come to a point below the addendum circle (no tip land): check "
        "pressure_angle_deg, profile_shift and module_mm");
  if (!(face_width_mm >= 0.0)) fail("face_width_mm must be >= 0");
  if (tip_chamfer_mm < 0.0 || tip_chamfer_mm > EffectiveModule())
    fail("tip_chamfer_mm must be in [0, module]");
  if (!(tip_round_mm >= 0.0 && tip_round_mm <= EffectiveModule()))
    fail("tip_round_mm must be in [0, module], got " + std::to_string(tip_round_mm));
  if (tip_chamfer_mm > 0.0 && tip_round_mm > 0.0)
    fail("tip_chamfer_mm and tip_round_mm are both set; a tooth tip has one or the other");
  if (boss_diameter_mm < 0.0 || boss_diameter_mm >= root)
    fail("boss_diameter_mm must be in [0, root diameter)");
  if (boss_height_mm < 0.0) fail("boss_height_mm must be >= 0");
  for (const auto& t : targets) {
    if (!(t.radius_mm > 0.0) || !std::isfinite(t.radius_mm))
      fail("target '" + t.name + "': radius_mm must be positive");
  }
}

GearSpec ParseGearYaml(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": malformed YAML: " + e.what());
  }
  if (!root.IsMap()) throw InputError(source + ": expected a YAML mapping of gear fields");
  GearSpec g;
  try {
    if (!root["addendum_diameter_mm"]) throw InputError("missing field 'addendum_diameter_mm'");
    if (!root["teeth"]) throw InputError("missing field 'teeth'");
    g.addendum_diameter_mm = root["addendum_diameter_mm"].as<double>();
    g.teeth = root["teeth"].as<int>();
    auto opt = [&](const char* key, double* v) {
      if (root[key]) *v = root[key].as<double>();
    };
    opt("module_mm", &g.module_mm);
    opt("root_diameter_mm", &g.root_diameter_mm);
    opt("pressure_angle_deg", &g.pressure_angle_deg);
    opt("profile_shift", &g.profile_shift);
    opt("addendum_coefficient", &g.addendum_coefficient);
    opt("face_width_mm", &g.face_width_mm);
    opt("tip_chamfer_mm", &g.tip_chamfer_mm);
    opt("tip_round_mm", &g.tip_round_mm);
    opt("boss_diameter_mm", &g.boss_diameter_mm);
    opt("boss_height_mm", &g.boss_height_mm);
    if (const YAML::Node t = root["targets"]) {
      if (!t.IsSequence()) throw InputError("'targets' must be a list");
      for (const auto& e : t) {
        SphereTargetSpec s;
        s.name = e["name"] ? e["name"].as<std::string>() : "T" + std::to_string(g.targets.size());
        if (!e["radius_mm"]) throw InputError("target '" + s.name + "': missing radius_mm");
        s.radius_mm = e["radius_mm"].as<double>();
        g.targets.push_back(s);
      }
    }
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": bad field value: " + e.what());
  } catch (const InputError& e) {
    throw InputError(source + ": " + e.what());
  }
  g.Validate(source);
  return g;
}

GearSpec ReadGearYaml(const std::string& path) { return ParseGearYaml(ReadTextFile(path), path); }

std::string GearToYaml(const GearSpec& g) {
  std::ostringstream s;
  s.precision(17);
  s << "addendum_diameter_mm: " << g.addendum_diameter_mm << "\nteeth: " << g.teeth
    << "\nmodule_mm: " << g.EffectiveModule() << "\nroot_diameter_mm: " << g.EffectiveRootDiameter()
    << "\npressure_angle_deg: " << g.pressure_angle_deg << "\nprofile_shift: " << g.profile_shift
    << "\naddendum_coefficient: " << g.addendum_coefficient
    << "\nface_width_mm: " << g.face_width_mm << "\ntip_chamfer_mm: " << g.tip_chamfer_mm
    << "\ntip_round_mm: " << g.tip_round_mm << "\nboss_diameter_mm: " << g.boss_diameter_mm
    << "\nboss_height_mm: " << g.boss_height_mm << "\n";
  if (!g.targets.empty()) {
    s << "targets:\n";
    for (const auto& t : g.targets)
      s << "  - {name: " << YamlQuoted(t.name) << ", radius_mm: " << t.radius_mm << "}\n";
  }
  return s.str();
}

void WriteGearYaml(const std::string& path, const GearSpec& g) {
  WriteFileAtomic(path, GearToYaml(g));
}

}  // namespace circlemetry
