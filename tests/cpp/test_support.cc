#include "test_support.h"

#include <cstdlib>
#include <filesystem>

namespace fs = std::filesystem;

namespace circlemetry::testing {

std::optional<std::string> DatasetsDir() {
  if (const char* env = std::getenv("CIRCLEMETRY_DATA"); env && fs::is_directory(env)) {
    return std::string(env);
  }
  const fs::path beside = fs::path(CIRCLEMETRY_SOURCE_DIR) / ".." / "shared" / "datasets";
  if (fs::is_directory(beside)) return fs::canonical(beside).string();
  return std::nullopt;
}

std::string DatasetsSearchDescription() {
  return "set CIRCLEMETRY_DATA or place shared/datasets beside the checkout (looked in " +
         (fs::path(CIRCLEMETRY_SOURCE_DIR) / ".." / "shared" / "datasets").string() + ")";
}

std::string ScratchDir(const std::string& name) {
  const fs::path dir = fs::path(CIRCLEMETRY_BINARY_DIR) / "test_scratch" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

}  // namespace circlemetry::testing
