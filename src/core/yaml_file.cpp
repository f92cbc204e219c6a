#include "fingertrack/core/yaml_file.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string_view>

#include <opencv2/core.hpp>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {
namespace {

std::string describeNode(const cv::FileNode& node) {
  if (node.empty() || node.isNone()) return "(missing)";
  if (node.isInt()) return std::to_string(static_cast<int>(node));
  if (node.isReal()) return formatValue(static_cast<double>(node));
  if (node.isString()) return "'" + static_cast<std::string>(node) + "'";
  if (node.isSeq()) return "(a sequence of " + std::to_string(node.size()) + ")";
  if (node.isMap()) return "(a map)";
  return "(unreadable)";
}

/// The header's rules on structure and nesting, which cv::FileStorage does not keep (it hangs or
/// recurses instead).
void checkBeforeParsing(const std::string& path, const std::string& text) {
  bool content_seen = false;
  int document_end_line = 0;
  int flow_depth = 0;
  int line_number = 0;
  for (std::size_t start = 0; start < text.size();) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + start, end - start);
    start = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    auto fail = [&](const std::string& rule) {
      constexpr std::size_t kShown = 40;
      const std::string shown(line.substr(0, kShown));
      throw InputError(path, "line " + std::to_string(line_number),
                       "'" + shown + (line.size() > kShown ? "...'" : "'"), rule);
    };
    auto blankOrComment = [](std::string_view rest) {
      const std::size_t first = rest.find_first_not_of(' ');
      return first == std::string_view::npos || rest[first] == '#';
    };
    if (blankOrComment(line)) continue;
    if (document_end_line > 0)
      fail("follows the end of the document ('...' on line " + std::to_string(document_end_line) +
           "); one document per file");
    if (line.rfind("---", 0) == 0) {
      if (content_seen) fail("starts a second document; one document per file");
      if (!blankOrComment(line.substr(3))) fail("a document start '---' must stand alone on its line");
      continue;
    }
    if (line.rfind("...", 0) == 0) {
      if (!blankOrComment(line.substr(3))) fail("a document end '...' must stand alone on its line");
      document_end_line = line_number;
      continue;
    }
    if (!content_seen) {
      if (line.front() == '%') continue;  // a directive
      if (line.front() == ' ') fail("the top-level keys must start at column 0");
      content_seen = true;
    }
    // Quoted text holds no nesting; quotes do not span lines here (OpenCV's strings cannot).
    char quote = 0;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (quote != 0) {
        if (c == quote) quote = 0;
      } else if (c == '"' || c == '\'') {
        quote = c;
      } else if (c == '#' && (i == 0 || line[i - 1] == ' ')) {
        break;
      } else if (c == '[' || c == '{') {
        if (++flow_depth > kMaxYamlFlowNesting)
          fail("nests [ ] and { } more than " + std::to_string(kMaxYamlFlowNesting) + " deep");
      } else if ((c == ']' || c == '}') && flow_depth > 0) {
        --flow_depth;
      }
    }
  }
}

bool isOpenCvMatrix(const cv::FileNode& node) {
  return node.isMap() && !node["rows"].empty() && !node["cols"].empty() && !node["data"].empty();
}

}  // namespace

YamlMap::YamlMap(std::shared_ptr<Shared> shared, cv::FileNode node, std::string prefix)
    : shared_(std::move(shared)), node_(node), prefix_(std::move(prefix)) {
  shared_->maps.emplace_back(prefix_, node_);
}

YamlMap YamlMap::openFile(const std::string& path) {
  auto shared = std::make_shared<Shared>();
  shared->file = path;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "", "cannot be opened (missing or unreadable file)");
  // One byte more than the limit is enough to refuse a file without reading all of it.
  std::string text(kMaxYamlFileBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > kMaxYamlFileBytes) {
    std::error_code error;
    const std::uintmax_t size = std::filesystem::file_size(path, error);
    throw InputError(path, "size", (error ? "over " + std::to_string(kMaxYamlFileBytes) : std::to_string(size)) + " bytes",
                     "must be at most " + std::to_string(kMaxYamlFileBytes) + " bytes (a YAML file of fingertrack's)");
  }
  checkBeforeParsing(path, text);
  // OpenCV insists on its "%YAML:1.0" directive; people write plain YAML, so supply it.
  const bool directive_added = text.rfind("%YAML", 0) != 0;
  if (directive_added) text.insert(0, "%YAML:1.0\n");
  try {
    shared->storage.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    // OpenCV's parser reports "(LINE): reason" somewhere inside its message.
    static const std::regex where(R"(\((\d+)\): ([^'\n]+))");
    std::smatch match;
    if (std::regex_search(e.msg, match, where)) {
      const int line = std::stoi(match[1].str()) - (directive_added ? 1 : 0);
      throw InputError(path, "line " + std::to_string(line), "", "is not valid YAML (" + match[2].str() + ")");
    }
    throw InputError(path, "", "", "is not valid YAML (" + e.err + ")");
  } catch (const std::exception& e) {
    // OpenCV's parser also lets standard exceptions through (found by fuzzing).
    throw InputError(path, "", "", std::string("is not valid YAML (") + e.what() + ")");
  }
  if (!shared->storage.isOpened()) throw InputError(path, "", "", "is not valid YAML");
  cv::FileNode root = shared->storage.root();
  if (!root.isMap()) throw InputError(path, "", "", "must be a YAML map of keys");
  return YamlMap(shared, root, "");
}

std::string YamlMap::keyPath(const std::string& key) const {
  return prefix_.empty() ? key : prefix_ + "." + key;
}

bool YamlMap::has(const std::string& key) const {
  cv::FileNode node = node_[key];
  return !node.empty() && !node.isNone();
}

cv::FileNode YamlMap::get(const std::string& key) const {
  shared_->consumed.insert(keyPath(key));
  return node_[key];
}

cv::FileNode YamlMap::require(const std::string& key) const {
  cv::FileNode node = get(key);
  if (node.empty() || node.isNone()) fail(key, "(missing)", "is required");
  return node;
}

void YamlMap::fail(const std::string& key, const std::string& value, const std::string& rule) const {
  throw InputError(shared_->file, keyPath(key), value, rule);
}

double YamlMap::number(const std::string& key) const {
  cv::FileNode node = require(key);
  if (!node.isInt() && !node.isReal()) fail(key, describeNode(node), "must be a number");
  const double value = static_cast<double>(node);
  if (!std::isfinite(value)) fail(key, describeNode(node), "must be a finite number");
  return value;
}

double YamlMap::number(const std::string& key, double fallback) const {
  return has(key) ? number(key) : (get(key), fallback);
}

int YamlMap::integer(const std::string& key) const {
  cv::FileNode node = require(key);
  if (!node.isInt()) fail(key, describeNode(node), "must be an integer");
  return static_cast<int>(node);
}

int YamlMap::integer(const std::string& key, int fallback) const {
  return has(key) ? integer(key) : (get(key), fallback);
}

bool YamlMap::boolean(const std::string& key, bool fallback) const {
  if (!has(key)) return get(key), fallback;
  cv::FileNode node = get(key);
  if (node.isInt()) {
    const int value = static_cast<int>(node);
    if (value == 0 || value == 1) return value == 1;
  } else if (node.isString()) {
    const std::string value = static_cast<std::string>(node);
    if (value == "true") return true;
    if (value == "false") return false;
  }
  fail(key, describeNode(node), "must be true or false");
}

std::string YamlMap::text(const std::string& key) const {
  cv::FileNode node = require(key);
  if (!node.isString()) fail(key, describeNode(node), "must be a string");
  return static_cast<std::string>(node);
}

std::string YamlMap::text(const std::string& key, const std::string& fallback) const {
  return has(key) ? text(key) : (get(key), fallback);
}

std::vector<double> YamlMap::numbers(const std::string& key) const {
  cv::FileNode node = require(key);
  if (!node.isSeq()) fail(key, describeNode(node), "must be a sequence of numbers");
  std::vector<double> values;
  for (const cv::FileNode& item : node) {
    if (!item.isInt() && !item.isReal()) fail(key, describeNode(item), "must hold numbers only");
    const double value = static_cast<double>(item);
    if (!std::isfinite(value)) fail(key, describeNode(item), "must hold finite numbers only");
    values.push_back(value);
  }
  return values;
}

Eigen::VectorXd YamlMap::vector(const std::string& key, int size) const {
  cv::FileNode node = require(key);
  if (isOpenCvMatrix(node) && static_cast<int>(node["rows"]) == size) {
    return matrix(key, size, 1).col(0);
  }
  if (isOpenCvMatrix(node)) return matrix(key, 1, size).row(0).transpose();
  return matrix(key, size, 1).col(0);
}

Eigen::MatrixXd YamlMap::matrix(const std::string& key, int rows, int cols) const {
  cv::FileNode node = require(key);
  const std::string shape = std::to_string(rows) + "x" + std::to_string(cols);
  Eigen::MatrixXd result(rows, cols);
  if (isOpenCvMatrix(node)) {
    // The declared shape first: OpenCV would allocate whatever a (possibly corrupt) file claims.
    const cv::FileNode declared_rows = node["rows"], declared_cols = node["cols"];
    if (!declared_rows.isInt() || !declared_cols.isInt() || static_cast<int>(declared_rows) != rows ||
        static_cast<int>(declared_cols) != cols) {
      fail(key, describeNode(declared_rows) + "x" + describeNode(declared_cols), "must be a " + shape + " matrix");
    }
    cv::Mat mat;
    try {
      node >> mat;
    } catch (const std::exception&) {
      fail(key, describeNode(node), "must be a readable opencv-matrix");
    }
    if (mat.rows != rows || mat.cols != cols || mat.channels() != 1) {
      fail(key, std::to_string(mat.rows) + "x" + std::to_string(mat.cols),
           "must be a " + shape + " matrix");
    }
    mat.convertTo(mat, CV_64F);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) result(r, c) = mat.at<double>(r, c);
  } else if (node.isSeq()) {
    const std::vector<double> values = numbers(key);
    if (values.size() != static_cast<size_t>(rows * cols)) {
      fail(key, "(" + std::to_string(values.size()) + " numbers)",
           "must hold " + std::to_string(rows * cols) + " numbers (" + shape + ", row-major)");
    }
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) result(r, c) = values[static_cast<size_t>(r * cols + c)];
  } else {
    fail(key, describeNode(node), "must be a " + shape + " matrix (opencv-matrix or sequence)");
  }
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      if (!std::isfinite(result(r, c))) {
        fail(key + "[" + std::to_string(r) + "," + std::to_string(c) + "]",
             formatValue(result(r, c)), "must be a finite number");
      }
    }
  }
  return result;
}

std::optional<Eigen::MatrixXd> YamlMap::optionalMatrix(const std::string& key, int rows,
                                                       int cols) const {
  if (!has(key)) return get(key), std::nullopt;
  return matrix(key, rows, cols);
}

YamlMap YamlMap::map(const std::string& key) const {
  cv::FileNode node = require(key);
  if (!node.isMap() || isOpenCvMatrix(node)) fail(key, describeNode(node), "must be a map of keys");
  return YamlMap(shared_, node, keyPath(key));
}

std::optional<YamlMap> YamlMap::optionalMap(const std::string& key) const {
  if (!has(key)) return get(key), std::nullopt;
  return map(key);
}

void YamlMap::rejectUnknownKeys() const {
  for (const auto& [prefix, node] : shared_->maps) {
    for (const std::string& key : node.keys()) {
      const std::string path = prefix.empty() ? key : prefix + "." + key;
      if (!shared_->consumed.count(path)) {
        throw InputError(shared_->file, path, describeNode(node[key]), "is not a known key");
      }
    }
  }
}

YamlWriter::YamlWriter(const std::string& path) : path_(path) {
  bool opened = false;
  try {
    opened = storage_.open(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception&) {
    opened = false;
  }
  if (!opened) throw InputError(path, "", "", "cannot be opened for writing");
}

YamlWriter::~YamlWriter() {
  if (storage_.isOpened()) storage_.release();
}

YamlWriter& YamlWriter::comment(const std::string& text) {
  storage_.writeComment(text);
  return *this;
}

YamlWriter& YamlWriter::number(const std::string& key, double value) {
  storage_.write(key, value);
  return *this;
}

YamlWriter& YamlWriter::integer(const std::string& key, int value) {
  storage_.write(key, value);
  return *this;
}

YamlWriter& YamlWriter::text(const std::string& key, const std::string& value) {
  storage_.write(key, value);
  return *this;
}

YamlWriter& YamlWriter::matrix(const std::string& key, const Eigen::MatrixXd& value) {
  cv::Mat mat(static_cast<int>(value.rows()), static_cast<int>(value.cols()), CV_64F);
  for (int r = 0; r < mat.rows; ++r)
    for (int c = 0; c < mat.cols; ++c) mat.at<double>(r, c) = value(r, c);
  storage_.write(key, mat);
  return *this;
}

YamlWriter& YamlWriter::beginMap(const std::string& key) {
  storage_ << key << "{";
  return *this;
}

YamlWriter& YamlWriter::endMap() {
  storage_ << "}";
  return *this;
}

void YamlWriter::close() {
  try {
    storage_.release();
  } catch (const cv::Exception& e) {
    throw InputError(path_, "", "", "could not be written (" + std::string(e.msg) + ")");
  }
}

}  // namespace fingertrack
