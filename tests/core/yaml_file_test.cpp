#include "fingertrack/core/yaml_file.hpp"

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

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

/// The InputError that opening the file throws, or a test failure.
InputError openError(const std::string& path) {
  try {
    YamlMap::openFile(path);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << path << " was opened";
  return InputError("", "", "", "");
}

// Each of these made cv::FileStorage loop forever (found by fuzz_glove and fuzz_calibration,
// minimised; the whole inputs are in tests/fuzz/corpus/*/timeout-opencv-second-document). The
// rule that refuses each is the one that keeps OpenCV's parser away from its second-document loop.
TEST(YamlMap, InputsThatHangOpenCvsParserAreRefusedFirst) {
  struct Case {
    std::string body, key, rule;
  };
  const std::vector<Case> cases{
      {"----j\n%YA-\n0", "line 1", "a document start '---' must stand alone on its line"},
      {" L:0\n\xc1---\n#", "line 1", "the top-level keys must start at column 0"},
      {"a: 1\n...\n-x\n", "line 3", "follows the end of the document ('...' on line 2); one document per file"},
  };
  for (const Case& c : cases) {
    const InputError e = openError(writeTemp("hang", c.body));
    EXPECT_EQ(e.key(), c.key) << e.what();
    EXPECT_EQ(e.rule(), c.rule) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
  }
}

TEST(YamlMap, OneDocumentWithItsMarkersAndTrailingCommentsIsRead) {
  const YamlMap file = YamlMap::openFile(writeTemp("markers", "%YAML:1.0\n--- # start\na: 1\n...\n# the end\n\n"));
  EXPECT_EQ(file.integer("a"), 1);
  const InputError second = openError(writeTemp("second", "a: 1\n---\nb: 2\n"));
  EXPECT_EQ(second.key(), "line 2");
  EXPECT_EQ(second.rule(), "starts a second document; one document per file");
}

TEST(YamlMap, AFileOverTheSizeLimitIsRefusedOneAtTheLimitIsRead) {
  const std::string key = "a: 1\n";
  std::string body = key + std::string(kMaxYamlFileBytes - key.size() - 1, '#') + "\n";
  ASSERT_EQ(body.size(), kMaxYamlFileBytes);
  EXPECT_EQ(YamlMap::openFile(writeTemp("at_limit", body)).integer("a"), 1);
  body += "\n";
  const std::string path = writeTemp("over_limit", body);
  const InputError e = openError(path);
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.key(), "size");
  EXPECT_EQ(e.value(), std::to_string(kMaxYamlFileBytes + 1) + " bytes");
  EXPECT_EQ(e.rule(), "must be at most 1048576 bytes (a YAML file of fingertrack's)");
}

TEST(YamlMap, FlowNestingBeyondTheLimitIsRefusedQuotedBracketsDoNotCount) {
  auto nested = [](int depth) {
    return "a: " + std::string(static_cast<std::size_t>(depth), '[') + "1" +
           std::string(static_cast<std::size_t>(depth), ']') + "\n";
  };
  EXPECT_NO_THROW(YamlMap::openFile(writeTemp("nest_ok", nested(kMaxYamlFlowNesting))));
  const InputError e = openError(writeTemp("nest_deep", "b: 2\n" + nested(kMaxYamlFlowNesting + 1)));
  EXPECT_EQ(e.key(), "line 2");
  EXPECT_EQ(e.rule(), "nests [ ] and { } more than 32 deep");
  const std::string quoted = "a: \"" + std::string(40, '[') + "\"  # " + std::string(40, '{') + "\n";
  EXPECT_EQ(YamlMap::openFile(writeTemp("nest_quoted", quoted)).text("a"), std::string(40, '['));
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
