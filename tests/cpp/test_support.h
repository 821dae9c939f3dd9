// Helpers shared by the GoogleTest suites.
#pragma once

#include <optional>
#include <string>

namespace circlemetry::testing {

// The real third-party datasets: $CIRCLEMETRY_DATA, else ../shared/datasets beside the checkout.
// nullopt when absent, so tests can GTEST_SKIP() with a message naming where they looked.
std::optional<std::string> DatasetsDir();
std::string DatasetsSearchDescription();

// A fresh, empty scratch directory under the build tree for this test.
std::string ScratchDir(const std::string& name);

}  // namespace circlemetry::testing

#define CIRCLEMETRY_REQUIRE_DATASETS(var)                                                       \
  const auto var##_opt = ::circlemetry::testing::DatasetsDir();                                 \
  if (!var##_opt)                                                                               \
    GTEST_SKIP() << "datasets absent: " << ::circlemetry::testing::DatasetsSearchDescription(); \
  const std::string var = *var##_opt
