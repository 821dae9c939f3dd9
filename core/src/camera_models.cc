#include "circlemetry/core/camera_models.h"

#include <sstream>
#include <stdexcept>

namespace circlemetry {

const std::vector<LensModelInfo>& AllLensModels() {
  static const std::vector<LensModelInfo> models = {
#define CIRCLEMETRY_INFO_ENTRY(M) \
  {M::kId, M::kName, M::kMrcalName, M::kNumParams, M::kNumDistortion, M::kParamsInfo},
      CIRCLEMETRY_LENS_MODELS(CIRCLEMETRY_INFO_ENTRY)
#undef CIRCLEMETRY_INFO_ENTRY
  };
  return models;
}

const LensModelInfo& GetLensModelInfo(LensModelId id) {
  for (const auto& m : AllLensModels()) {
    if (m.id == id) return m;
  }
  throw std::invalid_argument("unknown lens model id " + std::to_string(static_cast<int>(id)));
}

LensModelId LensModelFromName(std::string_view name) {
  for (const auto& m : AllLensModels()) {
    if (name == m.name || name == m.mrcal_name) return m.id;
  }
  std::ostringstream msg;
  msg << "unknown lens model '" << name << "'; known models:";
  for (const auto& m : AllLensModels()) msg << ' ' << m.name << " (" << m.mrcal_name << ')';
  throw std::invalid_argument(msg.str());
}

std::vector<int> ParamGroupIndices(LensModelId id, ParamGroup group) {
  const LensModelInfo& info = GetLensModelInfo(id);
  switch (group) {
    case ParamGroup::kFocal:
      return {0, 1};
    case ParamGroup::kPrincipalPoint:
      return {2, 3};
    case ParamGroup::kDistortion: {
      std::vector<int> idx;
      for (int i = 4; i < info.num_params; ++i) idx.push_back(i);
      return idx;
    }
  }
  return {};
}

std::vector<std::string> ParamNames(LensModelId id) {
  std::vector<std::string> names;
  std::stringstream ss(GetLensModelInfo(id).params_info);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(' ');
    names.push_back(item.substr(b));
  }
  return names;
}

}  // namespace circlemetry
