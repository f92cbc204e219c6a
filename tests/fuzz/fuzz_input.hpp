#pragma once
// Shared by the fuzz targets: loaders take paths, so each input is written to a file of its own
// name in a per-process directory (rewritten, not created, per input).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace fingertrack::fuzz {

inline const std::filesystem::path& inputDirectory() {
  static const std::filesystem::path directory = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::filesystem::path path = std::filesystem::path(tmp != nullptr ? tmp : "/tmp") /
                                 ("ft_fuzz_" + std::to_string(getpid()));
    std::filesystem::create_directories(path);
    return path;
  }();
  return directory;
}

inline std::string writeInput(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const std::filesystem::path path = inputDirectory() / name;
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path.string();
}

}  // namespace fingertrack::fuzz
