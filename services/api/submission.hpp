// A submission (the body of POST /experiments) parsed and validated in full before anything is
// stored: the request JSON (duplicate keys refused), its fields (unknown ones refused), the whole
// experiment configuration through config_from_json, and the canonical form whose hash is the
// request's fingerprint (a repeated submission_id with the same fingerprint is the same
// submission). Messages name the field and the allowed values; errors are kInvalidArgument.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "status/result.hpp"

namespace activesense::api {

inline constexpr int kDefaultMaxAttempts = 3;
inline constexpr int kMaxMaxAttempts = 100;

struct WarmStartFrom {
  std::string experiment_id;
  std::optional<std::int64_t> policy_version;
};

struct Submission {
  std::optional<std::string> submission_id;
  std::string name;         // the request's, else the configuration's
  std::string config_json;  // the full configuration, every default written out
  std::int64_t batches_total = 0;
  std::optional<WarmStartFrom> warm_start_from;
  std::int64_t max_attempts = kDefaultMaxAttempts;
  std::string fingerprint;  // sha256 of the canonical request (submission_id excluded)
};

// JSON text as a value; duplicate keys at any depth and invalid UTF-8 are errors. `what` names
// the text in messages ("request body").
Result<nlohmann::json> parse_json_strictly(std::string_view text, const std::string& what);
Result<Submission> parse_submission(const nlohmann::json& body);

}  // namespace activesense::api
