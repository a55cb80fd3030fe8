// policy_consumer POLICY.json PUBLIC_KEY.pem STATES.jsonl: checks POLICY.json's signature
// (POLICY.json.sig) against the public key and refuses the policy when it does not verify (exit
// 2); then for every state (one JSON object a line) prints the decision as `activesense policy act`
// does ({"action", "action_index", "q"}), or {"error": "..."} for a line that is not a state of the
// policy's scenario.
#include <fstream>
#include <iostream>
#include <string>

#include "policy/decision.hpp"
#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: policy_consumer POLICY.json PUBLIC_KEY.pem STATES.jsonl\n";
    return 2;
  }
  auto key = activesense::PolicyPublicKey::read_pem_file(argv[2]);
  if (!key) {
    std::cerr << "policy_consumer: " << key.error() << '\n';
    return 2;
  }
  auto policy = activesense::read_signed_policy_file(argv[1], key.value());
  if (!policy) {
    std::cerr << "policy_consumer: " << policy.error() << '\n';
    return 2;
  }
  std::ifstream states(argv[3]);
  if (!states) {
    std::cerr << "policy_consumer: cannot open " << argv[3] << '\n';
    return 2;
  }
  const activesense::LinearPolicyData& p = policy->policy;
  for (std::string line; std::getline(states, line);) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    auto s = activesense::state_for_basis(p.basis, j);
    if (!s) {
      std::cout << nlohmann::json{{"error", s.error()}}.dump() << '\n';
      continue;
    }
    std::cout << activesense::decision_to_json(activesense::decide(p.basis, p.weights, *s)).dump()
              << '\n';
  }
  return 0;
}
