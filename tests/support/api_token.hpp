// A bearer token for the tests that start activesense-api: made with `activesense-api token
// create` on the database file, as an operator would (no running API needed).
#pragma once

#include <sstream>
#include <string>
#include <vector>

#include "support/child_process.hpp"

namespace activesense::testing_support {

// The new token's text, "" when the command failed. `extra`: more flags (--expires-in ...).
inline std::string make_api_token(const std::string& api_binary, const std::string& db_path,
                                  const std::string& scope,
                                  const std::vector<std::string>& extra = {}) {
  static int made = 0;
  const std::string log = db_path + "." + scope + "-" + std::to_string(++made) + ".token-log";
  std::vector<std::string> args = {"token", "create", "--db", db_path, "--scope", scope};
  args.insert(args.end(), extra.begin(), extra.end());
  ChildProcess p(api_binary, args, log);
  if (p.wait(20.0) != 0) return "";
  std::istringstream in(p.log());
  for (std::string line; std::getline(in, line);)
    if (line.rfind("as_", 0) == 0) return line;
  return "";
}

}  // namespace activesense::testing_support
