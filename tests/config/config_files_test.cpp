// Every file shipped in config/ must load with the project's own loader: a file nobody can load
// is a broken promise to users who copy it.
#include <filesystem>
#include <functional>
#include <map>

#include <gtest/gtest.h>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/daemon/config.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack {
namespace {

TEST(ConfigFiles, EveryShippedFileLoads) {
  const std::map<std::string, std::function<void(const std::string&)>> loaders = {
      {"glove.yaml", [](const std::string& path) { loadGlove(path); }},
      {"fingertrackd.yaml", [](const std::string& path) { loadDaemonConfig(path); }},
  };
  int loaded = 0;
  for (const auto& entry : std::filesystem::directory_iterator(FT_SOURCE_DIR "/config")) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() != ".yaml") continue;
    const auto loader = loaders.find(name);
    ASSERT_NE(loader, loaders.end()) << "config/" << name << " has no loader in this test";
    EXPECT_NO_THROW(loader->second(entry.path().string())) << name;
    ++loaded;
  }
  EXPECT_GE(loaded, 1);
}

}  // namespace
}  // namespace fingertrack
