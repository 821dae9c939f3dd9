// Small file helpers shared by every reader and writer.
#pragma once

#include <string>

namespace circlemetry {

// Whole file as a string; throws InputError naming the path when it cannot be read.
std::string ReadTextFile(const std::string& path);
// Writes to a temporary file beside `path`, then renames it over `path`, so a crash or an error
// never leaves a half-written output. Throws std::runtime_error naming the path on failure.
void WriteFileAtomic(const std::string& path, const std::string& contents);

}  // namespace circlemetry
