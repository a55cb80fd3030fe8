// The policy package as a robot uses it: `cmake --install --component policy` into a fresh prefix
// installs exactly the policy room (headers, static library, activesenseConfig.cmake + version
// file); tests/policy_consumer, configured and built out of tree against that prefix, reads a
// policy downloaded from a running activesense-api (a learner and a worker on loopback DDS),
// verifies its signature with the API's public key (and refuses it with a byte changed), and
// decides on augmented states recorded by the same episodes (`train --save-samples`, whose weights
// equal the service's); its actions and Q-values equal the learner's policy code's bit for bit,
// and `activesense policy act` on the same states prints the same lines.
#include <cstring>
#include <set>

#include "policy/policy_file.hpp"
#include "policy/sensing_policy.hpp"
#include "policy/state_json.hpp"
#include "robot_harness.hpp"

namespace activesense::robot_test {
namespace {

std::uint64_t bits_of(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

std::set<std::string> files_under(const fs::path& root) {
  std::set<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file()) out.insert(fs::relative(e.path(), root).string());
  return out;
}

TEST(PolicyPackage, AnOutOfTreeConsumerDecidesAsTheLearnerBitForBit) {
  Cluster cl("robot-install", 197);
  ASSERT_TRUE(cl.api->up());

  // Install into a fresh prefix: only the policy room.
  const fs::path prefix = cl.dir / "prefix";
  ASSERT_EQ(shell(quoted(ACTIVESENSE_CMAKE) + " --install " + quoted(ACTIVESENSE_BUILD_DIR) +
                  " --component policy --prefix " + quoted(prefix.string()) + " > " +
                  quoted((cl.dir / "install.log").string()) + " 2>&1"),
            0)
      << read_text(cl.dir / "install.log");
  const std::set<std::string> expected_files = {
      "include/activesense/policy/augmented_state.hpp",
      "include/activesense/policy/basis.hpp",
      "include/activesense/policy/decision.hpp",
      "include/activesense/policy/policy_file.hpp",
      "include/activesense/policy/policy_signature.hpp",
      "include/activesense/policy/sensing_policy.hpp",
      "include/activesense/policy/state_json.hpp",
      "include/activesense/random/rng.hpp",
      "include/activesense/status/result.hpp",
      "lib/libactivesense_policy.a",
      "lib/cmake/activesense/activesenseConfig.cmake",
      "lib/cmake/activesense/activesenseConfigVersion.cmake",
      "lib/cmake/activesense/activesenseTargets.cmake",
      "lib/cmake/activesense/activesenseTargets-" + std::string(ACTIVESENSE_BUILD_TYPE_LOWER) +
          ".cmake"};
  EXPECT_EQ(files_under(prefix), expected_files);
  // The package names nothing of the simulator, the filter, DDS or SQLite.
  const std::string targets = read_text(prefix / "lib/cmake/activesense/activesenseTargets.cmake");
  for (const char* word : {"ddsc", "CycloneDDS", "SQLite", "Eigen", "as_sim", "as_wire"})
    EXPECT_EQ(targets.find(word), std::string::npos) << word << " in\n" << targets;

  // The consumer, configured and built against the prefix alone.
  const fs::path consumer = cl.dir / "consumer";
  const std::string configure =
      quoted(ACTIVESENSE_CMAKE) + " -S " + quoted(ACTIVESENSE_CONSUMER_DIR) + " -B " +
      quoted(consumer.string()) +
      " -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=" + quoted(prefix.string()) +
      " -DCMAKE_CXX_COMPILER=" + quoted(ACTIVESENSE_CXX_COMPILER);
  const std::string build_log = (cl.dir / "consumer-build.log").string();
  ASSERT_EQ(shell(configure + " > " + quoted(build_log) + " 2>&1 && " + quoted(ACTIVESENSE_CMAKE) +
                  " --build " + quoted(consumer.string()) + " >> " + quoted(build_log) + " 2>&1"),
            0)
      << read_text(build_log);

  // An experiment run by the service; its policy downloaded with the CLI.
  const Json config = run_config(2);
  const std::string id = submit_ok(*cl.api->client(), Json{{"config", config}});
  ASSERT_FALSE(id.empty());
  cl.worker("w1");
  const std::string path = "/api/v1/experiments/" + id;
  ASSERT_TRUE(eventually([&] { return cl.get(path)["state"] == "SUCCEEDED"; }))
      << cl.get(path).dump() << cl.logs();
  const fs::path policy_path = cl.dir / "policy.json";
  ASSERT_EQ(shell(quoted(ACTIVESENSE_CLI) + " policy " + id + " -o " +
                  quoted(policy_path.string()) + " --api " + cl.url() + " 2>/dev/null"),
            0);

  // The states of the same episodes: `train` with the configuration learns the service's weights.
  std::ofstream(cl.dir / "config.json") << config.dump();
  ASSERT_EQ(shell(quoted(ACTIVESENSE_CLI) + " train --save-samples --out " +
                  quoted((cl.dir / "train").string()) + " --config " +
                  quoted((cl.dir / "config.json").string()) + " > /dev/null 2>&1"),
            0);
  auto policy = read_policy_file(policy_path.string());
  ASSERT_TRUE(policy) << policy.error();
  auto trained = read_policy_file((cl.dir / "train" / "policy.json").string());
  ASSERT_TRUE(trained) << trained.error();
  ASSERT_EQ(policy->policy.weights, trained->policy.weights);
  const fs::path states_path = cl.dir / "states.jsonl";
  std::vector<AugmentedState> states;
  {
    std::ifstream samples(cl.dir / "train" / "samples.jsonl");
    std::ofstream out(states_path);
    for (std::string line; std::getline(samples, line);) {
      const Json sample = Json::parse(line);
      auto s = state_from_json(sample["s"]);
      ASSERT_TRUE(s) << s.error();
      states.push_back(*s);
      out << sample["s"].dump() << '\n';
    }
  }
  ASSERT_GT(states.size(), 50u);

  // The learner's policy code on the same file: its choice and the basis's Q-values.
  LinearPolicyData greedy = policy->policy;
  greedy.epsilon = 0.0;
  auto learner_policy = make_linear_policy(greedy);
  Rng rng(1);

  const fs::path consumer_out = cl.dir / "consumer.out", act_out = cl.dir / "act.out";
  const std::string& public_key = cl.public_key_path;
  ASSERT_EQ(
      shell(quoted((consumer / "policy_consumer").string()) + " " + quoted(policy_path.string()) +
            " " + quoted(public_key) + " " + quoted(states_path.string()) + " > " +
            quoted(consumer_out.string())),
      0);
  // The consumer refuses the same policy with one byte changed (its signature no longer fits).
  {
    std::string changed = read_text(policy_path);
    changed[changed.find("\"weights\"") + 12] ^= 1;
    const fs::path tampered = cl.dir / "tampered.json";
    std::ofstream(tampered, std::ios::binary) << changed;
    fs::copy_file(policy_path.string() + ".sig", tampered.string() + ".sig");
    const std::string err = (cl.dir / "tampered.err").string();
    EXPECT_EQ(shell(quoted((consumer / "policy_consumer").string()) + " " +
                    quoted(tampered.string()) + " " + quoted(public_key) + " " +
                    quoted(states_path.string()) + " > /dev/null 2> " + quoted(err)),
              2);
    EXPECT_NE(read_text(err).find("the signature is of other bytes"), std::string::npos)
        << read_text(err);
  }
  ASSERT_EQ(shell(quoted(ACTIVESENSE_CLI) + " policy act --policy " + quoted(policy_path.string()) +
                  " < " + quoted(states_path.string()) + " > " + quoted(act_out.string())),
            0);
  const auto consumer_lines = lines_of(read_text(consumer_out));
  const auto act_lines = lines_of(read_text(act_out));
  ASSERT_EQ(consumer_lines.size(), states.size());
  EXPECT_EQ(act_lines, consumer_lines);
  std::set<std::string> actions_seen;
  for (std::size_t i = 0; i < states.size(); ++i) {
    const Json answer = Json::parse(consumer_lines[i]);
    const SensingAction expected = learner_policy->choose(states[i], rng);
    EXPECT_EQ(answer["action"], std::string(name_of(expected))) << "state " << i;
    EXPECT_EQ(answer["action_index"], index_of(expected)) << "state " << i;
    const auto q = policy->policy.basis.q_values(states[i], policy->policy.weights.data());
    ASSERT_EQ(answer["q"].size(), q.size());
    for (int a = 0; a < kSensingActionCount; ++a)
      EXPECT_EQ(bits_of(answer["q"][a].get<double>()), bits_of(q[a]))
          << "state " << i << " action " << a;
    actions_seen.insert(answer["action"].get<std::string>());
  }
  // Not a policy that answers one action for everything.
  EXPECT_GT(actions_seen.size(), 1u);
}

}  // namespace
}  // namespace activesense::robot_test
