#pragma once
// Reading and writing of YAML files through OpenCV's FileStorage, so that every file fingertrack
// reads can also be read by cv::FileStorage in any application. Reads are strict: a missing
// required key, a value of the wrong type and a key nobody asked for are all errors naming the
// file, the key, the value and the rule.
//
// Before a file reaches cv::FileStorage it must pass checks of our own, each refusal one InputError
// line: OpenCV's parser loops forever on some small inputs (found by fuzzing: a second document
// after the first collection whose start it skips blindly, e.g. "a: 1\n...\n-x"), recurses once
// per nesting level, and reads whatever size it is given. So a file must
//   - be at most kMaxYamlFileBytes long (fingertrack's files are a few kB);
//   - hold one document whose top-level keys start at column 0 (a "---" line, if any, holds
//     nothing else but a comment), with nothing but comments after a "..." line;
//   - nest flow collections ([ ] and { }) at most kMaxYamlFlowNesting deep.
#include <cstddef>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/persistence.hpp>

namespace fingertrack {

inline constexpr std::size_t kMaxYamlFileBytes = 1 << 20;
inline constexpr int kMaxYamlFlowNesting = 32;

/// A map node of a YAML file being read. Keys are reported with their full dotted path.
class YamlMap {
 public:
  /// Opens `path` and returns its top-level map. Throws InputError when the file is missing or
  /// is not a YAML map.
  static YamlMap openFile(const std::string& path);

  const std::string& file() const { return shared_->file; }
  std::string keyPath(const std::string& key) const;
  bool has(const std::string& key) const;

  double number(const std::string& key) const;
  double number(const std::string& key, double fallback) const;
  int integer(const std::string& key) const;
  int integer(const std::string& key, int fallback) const;
  bool boolean(const std::string& key, bool fallback) const;
  std::string text(const std::string& key) const;
  std::string text(const std::string& key, const std::string& fallback) const;
  /// A matrix stored as an OpenCV matrix node (!!opencv-matrix) or as a flat sequence of numbers.
  Eigen::MatrixXd matrix(const std::string& key, int rows, int cols) const;
  std::optional<Eigen::MatrixXd> optionalMatrix(const std::string& key, int rows, int cols) const;
  std::vector<double> numbers(const std::string& key) const;
  /// A vector of `size` numbers: a sequence, or an opencv-matrix of 1×size or size×1.
  Eigen::VectorXd vector(const std::string& key, int size) const;
  YamlMap map(const std::string& key) const;
  std::optional<YamlMap> optionalMap(const std::string& key) const;

  /// Throws for the first key in this map (and every map opened from it) that no accessor read.
  void rejectUnknownKeys() const;

  [[noreturn]] void fail(const std::string& key, const std::string& value,
                         const std::string& rule) const;

 private:
  struct Shared {
    std::string file;
    cv::FileStorage storage;
    std::set<std::string> consumed;
    std::vector<std::pair<std::string, cv::FileNode>> maps;
  };
  YamlMap(std::shared_ptr<Shared> shared, cv::FileNode node, std::string prefix);
  cv::FileNode get(const std::string& key) const;
  cv::FileNode require(const std::string& key) const;

  std::shared_ptr<Shared> shared_;
  cv::FileNode node_;
  std::string prefix_;
};

/// Thin writer so that every file fingertrack writes has the same header and matrix layout.
class YamlWriter {
 public:
  explicit YamlWriter(const std::string& path);
  ~YamlWriter();
  YamlWriter(const YamlWriter&) = delete;
  YamlWriter& operator=(const YamlWriter&) = delete;

  YamlWriter& comment(const std::string& text);
  YamlWriter& number(const std::string& key, double value);
  YamlWriter& integer(const std::string& key, int value);
  YamlWriter& text(const std::string& key, const std::string& value);
  YamlWriter& matrix(const std::string& key, const Eigen::MatrixXd& value);
  YamlWriter& beginMap(const std::string& key);
  YamlWriter& endMap();
  /// Flushes and closes; throws InputError if the file could not be written.
  void close();

 private:
  std::string path_;
  cv::FileStorage storage_;
};

}  // namespace fingertrack
