#include "fingertrack/core/yaml_file.hpp"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

std::string writeTemp(const std::string& name, const std::string& body) {
  const auto path = std::filesystem::temp_directory_path() / ("ft_yaml_" + name + ".yaml");
  std::ofstream(path) << body;
  return path.string();
}

TEST(YamlMap, ReadsTypedValuesAndNestedMaps) {
  const std::string path = writeTemp("ok", "%YAML:1.0\n---\na: 1.5\nb: 3\nname: x\nlist: [1, 2, 3]\n"
                                           "inner:\n  c: 2\n");
  const YamlMap file = YamlMap::openFile(path);
  EXPECT_DOUBLE_EQ(file.number("a"), 1.5);
  EXPECT_EQ(file.integer("b"), 3);
  EXPECT_EQ(file.text("name"), "x");
  EXPECT_EQ(file.vector("list", 3), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(file.map("inner").integer("c"), 2);
  EXPECT_DOUBLE_EQ(file.number("absent", 7.0), 7.0);
  EXPECT_NO_THROW(file.rejectUnknownKeys());
}

TEST(YamlMap, UnknownKeyIsNamedWithItsPath) {
  const std::string path = writeTemp("unknown", "%YAML:1.0\n---\na: 1\ninner:\n  c: 2\n  typo: 3\n");
  const YamlMap file = YamlMap::openFile(path);
  file.number("a");
  file.map("inner").integer("c");
  try {
    file.rejectUnknownKeys();
    FAIL() << "unknown key accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.key(), "inner.typo");
    EXPECT_EQ(e.value(), "3");
    EXPECT_EQ(e.rule(), "is not a known key");
  }
}

TEST(YamlMap, WrongTypeMissingKeyAndBrokenFileAreErrors) {
  const std::string path = writeTemp("types", "%YAML:1.0\n---\na: hello\nm: [1, 2]\n");
  const YamlMap file = YamlMap::openFile(path);
  EXPECT_THROW(file.number("a"), InputError);
  EXPECT_THROW(file.number("missing"), InputError);
  EXPECT_THROW(file.matrix("m", 3, 3), InputError);
  EXPECT_THROW(YamlMap::openFile("/nonexistent/file.yaml"), InputError);
  EXPECT_THROW(YamlMap::openFile(writeTemp("broken", "%YAML:1.0\n---\na: [1, 2\n")), InputError);
}

TEST(YamlMap, ReadsPlainYamlWithoutOpenCvsDirective) {
  const YamlMap file = YamlMap::openFile(writeTemp("plain", "# a comment\na: 2.5\nsub:\n  b: 7\n"));
  EXPECT_DOUBLE_EQ(file.number("a"), 2.5);
  EXPECT_DOUBLE_EQ(file.map("sub").number("b"), 7.0);
}

TEST(YamlMap, NamesTheLineOfASyntaxErrorInTheUsersOwnNumbering) {
  for (const std::string& directive : {std::string(""), std::string("%YAML:1.0\n")}) {
    const std::string path = writeTemp("badindent", directive + "a: 1\nb:\n  c: 1\n d: 2\n");
    const int expected_line = directive.empty() ? 4 : 5;
    try {
      YamlMap::openFile(path);
      ADD_FAILURE() << "accepted broken YAML";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.key(), "line " + std::to_string(expected_line)) << e.what();
      EXPECT_NE(std::string(e.what()).find("is not valid YAML"), std::string::npos) << e.what();
    }
  }
}

TEST(YamlWriter, RoundTripsMatrices) {
  const auto path = (std::filesystem::temp_directory_path() / "ft_yaml_written.yaml").string();
  Eigen::MatrixXd m(2, 3);
  m << 1, 2, 3, 4, 5, 6.25;
  {
    YamlWriter out(path);
    out.matrix("M", m).number("x", 0.1).close();
  }
  const YamlMap file = YamlMap::openFile(path);
  EXPECT_EQ(file.matrix("M", 2, 3), m);
  EXPECT_DOUBLE_EQ(file.number("x"), 0.1);
}

}  // namespace
}  // namespace fingertrack
