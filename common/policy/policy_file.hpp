// The versioned policy file a robot downloads: format version, experiment, policy version, action
// names, the basis definition (tilings, feature order and scales) and the weights. The same code
// reads it in workers and on robots, so a file that parses here acts identically everywhere.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "policy/sensing_policy.hpp"
#include "status/result.hpp"

namespace activesense {

inline constexpr int kPolicyFormatVersion = 1;

// Reads a whole JSON file (a configuration, policy, warm-start or tune file, named by `what`):
// every way a path can be wrong (missing, a directory, unreadable, empty, larger than
// kMaxJsonFileBytes, not JSON, numbers beyond double's range) is an error naming the path, never
// an exception. Here because every room that reads JSON files depends on this one.
inline constexpr std::uintmax_t kMaxJsonFileBytes = std::uintmax_t{64} << 20;
Result<nlohmann::json> read_json_file(const std::string& path, const std::string& what);
// nlohmann's message without its "[json.exception.parse_error.101] " tag, every byte outside
// printable ASCII replaced by '?' (a parse error echoes the bytes it last read, binary included).
std::string json_error_reason(const nlohmann::json::exception& e);

struct PolicyFile {
  std::string experiment;
  std::int64_t policy_version = 0;
  LinearPolicyData policy;
};

nlohmann::json policy_to_json(const PolicyFile& file);
Result<PolicyFile> policy_from_json(const nlohmann::json& j);
Result<PolicyFile> read_policy_file(const std::string& path);
Status write_policy_file(const std::string& path, const PolicyFile& file);

}  // namespace activesense
