// The robot side's public key and signed pairs: which public key verifies downloaded policies
// (--public-key, $ACTIVESENSE_PUBLIC_KEY, or the file scripts/run leaves) and how a verified
// policy and its signature replace FILE and FILE.sig.
#pragma once

#include <string>

#include "policy/policy_signature.hpp"
#include "status/result.hpp"

namespace activesense::cli {

// scripts/run writes the cluster's public key here (relative to the working directory).
inline constexpr const char* kDefaultPublicKeyFile = "results/cluster/policy-signing.pub";

// --public-key when given, else $ACTIVESENSE_PUBLIC_KEY when set, else kDefaultPublicKeyFile
// when it exists; none of them: an error saying how to get one (a robot acts only on policies
// it can verify).
Result<PolicyPublicKey> resolve_public_key(const std::string* flag_value);

// FILE, then FILE.sig, each replaced atomically: a reader that finds the signature of other
// bytes than FILE holds reads again (read_signed_policy_file), so the pair is never taken
// inconsistent.
Status write_signed_pair(const std::string& path, const std::string& policy_bytes,
                         const std::string& signature_line);

inline constexpr const char* kPublicKeyHelp =
    "  --public-key FILE  the API's public key (PEM; `activesense-api signing-key show-public`)\n"
    "                     that signed policies verify against (default: $ACTIVESENSE_PUBLIC_KEY,\n"
    "                     else results/cluster/policy-signing.pub, which scripts/run writes)\n";

}  // namespace activesense::cli
