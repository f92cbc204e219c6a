#pragma once
// A fresh, empty directory for one test under TMPDIR (ctest points it into the build tree),
// named after the test and the process so parallel runs do not meet.
#include <unistd.h>

#include <filesystem>
#include <string>

namespace fingertrack::test {

inline std::filesystem::path freshDir(const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace fingertrack::test
