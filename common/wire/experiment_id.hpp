// ExperimentId: the only form in which an experiment's name may become a path component, a DDS key
// or a database key. 1 to 64 characters from [A-Za-z0-9._-], starting with a letter or a digit (so
// never "", ".", "..", a hidden file, an absolute path or anything with a separator, quote or
// wildcard). Parsing is the only way to make one; a made id is valid for good. A plain value type.
// Process ids (a worker's or the learner's name, which becomes a DDS partition and a store column)
// follow the same rule with up to 128 characters (a hostname and a pid fit). Labels are free text.
#pragma once

#include <compare>
#include <string>
#include <string_view>

#include "status/result.hpp"

namespace activesense::wire {

class ExperimentId {
 public:
  static constexpr std::size_t kMaxLength = 64;
  // The error names `field` (e.g. "--id", "experiment_id") and says what is allowed.
  static Result<ExperimentId> parse(std::string_view text,
                                    std::string_view field = "experiment id");
  // The same check without making an id (no allocation: the ingest path checks every episode).
  static Status check(std::string_view text, std::string_view field = "experiment id");
  const std::string& str() const { return id_; }
  const char* c_str() const { return id_.c_str(); }
  auto operator<=>(const ExperimentId&) const = default;

 private:
  explicit ExperimentId(std::string id) : id_(std::move(id)) {}
  std::string id_;
};

inline constexpr std::size_t kMaxProcessIdLength = 128;
// A worker's or learner's id: ExperimentId's character set, 1 to kMaxProcessIdLength characters.
Status check_process_id(std::string_view text, std::string_view field = "process id");

// An experiment's label (the `name` a researcher gives it): shown in listings and tables, never a
// key or a path, so any text of 1 to kMaxExperimentLabelBytes bytes without control characters.
// One rule for the API and the command line, so the CLI refuses what the API would refuse.
inline constexpr std::size_t kMaxExperimentLabelBytes = 200;
Status check_experiment_label(std::string_view text, std::string_view field = "name");

}  // namespace activesense::wire
