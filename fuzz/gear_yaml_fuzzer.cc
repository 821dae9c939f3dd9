// gear.yaml (ParseGearYaml, GearSpec::Validate): any bytes. An accepted gear must write back
// (GearToYaml) to text that reads again and writes the same, and have a tooth (tip land > 0).
#include <cmath>

#include "circlemetry/metrology/gear_spec.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  GearSpec gear;
  try {
    gear = ParseGearYaml(text, "fuzz.yaml");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) {
    std::fprintf(stderr, "accepted: %d teeth, addendum %g mm\n", gear.teeth,
                 gear.addendum_diameter_mm);
  }
  fuzz::CheckRoundTrip(
      "gear.yaml", [&] { return GearToYaml(gear); },
      [](const std::string& s) { return GearToYaml(ParseGearYaml(s, "written.yaml")); });
  const double module = gear.EffectiveModule(), root = gear.EffectiveRootDiameter();
  fuzz::CheckOrDie(std::isfinite(module) && module > 0 && std::isfinite(root) && root > 0 &&
                       gear.TipHalfAngle() > 0,
                   "gear.yaml: a valid gear has a positive module, root diameter and tip land");
  return 0;
}
