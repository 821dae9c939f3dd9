// circlemetry.GearSpec (gear.yaml) and SphereTargetSpec.
#include "circlemetry/metrology/gear_spec.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindGearSpec(py::module_& m) {
  py::class_<SphereTargetSpec> target(m, "SphereTargetSpec",
                                      "A laser-tracker sphere target (SMR) on the part.\n\n"
                                      ">>> SphereTargetSpec(name='A', radius_mm=19.05).name\n'A'");
  DefKeywordInit(
      target, [](const SphereTargetSpec&) {}, "SphereTargetSpec(name=..., radius_mm=...)");
  target.def_readwrite("name", &SphereTargetSpec::name)
      .def_readwrite("radius_mm", &SphereTargetSpec::radius_mm);
  SetFields(target, {"name", "radius_mm"});

  py::class_<GearSpec> gear(m, "GearSpec", R"doc(
The measured gear, as in gear.yaml. Only addendum_diameter_mm and teeth are needed to measure; the
rest lets the synthetic generator render the part. module_mm and root_diameter_mm = 0 mean derived.

>>> gear = GearSpec(addendum_diameter_mm=188.8, teeth=116)
>>> round(gear.effective_module(), 4)
1.6
)doc");
  DefKeywordInit(
      gear, [](const GearSpec& g) { g.Validate("GearSpec"); },
      "GearSpec(**fields): the defaults of gear_spec.h, overridden by keyword; validated.");
  gear.def_readwrite("addendum_diameter_mm", &GearSpec::addendum_diameter_mm)
      .def_readwrite("teeth", &GearSpec::teeth)
      .def_readwrite("module_mm", &GearSpec::module_mm)
      .def_readwrite("root_diameter_mm", &GearSpec::root_diameter_mm)
      .def_readwrite("pressure_angle_deg", &GearSpec::pressure_angle_deg)
      .def_readwrite("profile_shift", &GearSpec::profile_shift)
      .def_readwrite("addendum_coefficient", &GearSpec::addendum_coefficient)
      .def_readwrite("face_width_mm", &GearSpec::face_width_mm)
      .def_readwrite("tip_chamfer_mm", &GearSpec::tip_chamfer_mm)
      .def_readwrite("tip_round_mm", &GearSpec::tip_round_mm)
      .def_readwrite("boss_diameter_mm", &GearSpec::boss_diameter_mm)
      .def_readwrite("boss_height_mm", &GearSpec::boss_height_mm)
      .def_readwrite("targets", &GearSpec::targets,
                     "List of SphereTargetSpec (a copy: assign a new list to change it).");
  gear.def_property_readonly("addendum_radius_mm", &GearSpec::addendum_radius_mm);
  gear.def("effective_module", &GearSpec::EffectiveModule,
           "module_mm, or addendum / (teeth + 2·addendum_coefficient + 2·profile_shift) when "
           "0.\n\n>>> GearSpec().effective_module()\n1.6");
  gear.def("effective_root_diameter", &GearSpec::EffectiveRootDiameter,
           "root_diameter_mm, or module·(teeth − 2·addendum_coefficient − 0.5 + 2·profile_shift) "
           "when 0.\n\n"
           ">>> round(GearSpec().effective_root_diameter(), 3)\n181.6");
  gear.def(
      "validate", [](const GearSpec& g) { g.Validate("GearSpec"); },
      "Raise ValueError naming the field when the spec is unusable.\n\n>>> GearSpec().validate()");
  gear.def_static("load", &ReadGearYaml, py::arg("path"),
                  "Read gear.yaml.\n\n>>> gear = GearSpec.load('gear.yaml')  # doctest: +SKIP");
  gear.def_static("from_yaml", &ParseGearYaml, py::arg("text"), py::arg("source") = "gear.yaml",
                  "Parse gear.yaml text.\n\n"
                  ">>> GearSpec.from_yaml('addendum_diameter_mm: 100\\nteeth: 48').teeth\n48");
  gear.def(
      "to_yaml", [](const GearSpec& g) { return GearToYaml(g); },
      "gear.yaml text.\n\n>>> 'teeth: 116' in GearSpec().to_yaml()\nTrue");
  gear.def(
      "save", [](const GearSpec& g, const std::string& path) { WriteGearYaml(path, g); },
      py::arg("path"),
      "Write gear.yaml atomically.\n\n>>> GearSpec().save('gear.yaml')  # doctest: +SKIP");
  SetFields(gear,
            {"addendum_diameter_mm", "teeth", "module_mm", "root_diameter_mm", "pressure_angle_deg",
             "profile_shift", "addendum_coefficient", "face_width_mm", "tip_chamfer_mm",
             "tip_round_mm", "boss_diameter_mm", "boss_height_mm", "targets"});
}

}  // namespace circlemetry::python
