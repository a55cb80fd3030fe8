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
