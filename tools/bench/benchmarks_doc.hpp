#pragma once
// docs/benchmarks.md is written by more than one subcommand: each replaces only its own
// sections and keeps the others, so `accuracy` and `latency` compose in either order.
#include <string>
#include <vector>

namespace fingertrack::bench {

struct DocSection {
  /// The heading without "## ".
  std::string title;
  std::string body;
};

/// Rewrites the document at `path` (created when missing): the common header, then every
/// section, those given replacing any of the same title, in the benchmark's order (unknown
/// sections last, as they were). Throws InputError when the file cannot be written.
void writeBenchmarksDoc(const std::string& path, const std::string& machine,
                        const std::vector<DocSection>& sections);

}  // namespace fingertrack::bench
