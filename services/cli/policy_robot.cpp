// `activesense policy act` and `activesense policy pull`: what runs next to a robot. `act` answers
// the decision of a signed policy file for augmented states (one, or JSON lines on standard input
// for a bridge process); `pull` keeps a local policy file and its signature current from
// activesense-api with If-None-Match, verifying before it replaces them. Bad flags, a bad --state
// and a policy whose signature does not verify exit 2 naming the problem; on standard input a
// bad line is answered with an error line and the loop goes on.

#include <chrono>
#include <cstdio>
#include <iostream>
#include <istream>
#include <optional>
#include <thread>

#include "api_client.hpp"
#include "atomic_file.hpp"
#include "commands.hpp"
#include "flags.hpp"
#include "policy/decision.hpp"
#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"
#include "policy_etag.hpp"
#include "policy_key.hpp"

namespace activesense::cli {
namespace {

using nlohmann::json;

constexpr const char* kActHelp =
    R"(usage: activesense policy act --policy FILE [--public-key KEY] [--state STATE.json]
       activesense policy act --policy FILE --allow-unsigned [--state STATE.json]

Prints what the policy in FILE decides for an augmented state, as one line of JSON:
  {"action": "marker2", "action_index": 3, "q": [the nine Q-values, in the file's action order]}
The action is the greedy one (the largest Q, ties to the lowest index), as the learner's policy
code decides; the file's epsilon (exploration while training) is not applied. Numbers are printed
so that they read back to the same doubles.

  --policy FILE      a policy file (activesense policy / policy pull / train writes one); it is
                     used only when FILE.sig (which policy / policy pull write beside it)
                     verifies against the public key: a changed byte, another key's or another
                     file's signature, or no FILE.sig at all exit 2 naming what is wrong
  --allow-unsigned   act on FILE without a signature check (a policy of your own `train`); says
                     so on stderr
  --state FILE       one state as a JSON object (the "s" objects of `train --save-samples`:
                     ball_distance_cm, ball_bearing_rad, goal_bearing_rad, robot_entropy,
                     ball_entropy, goal_bearing_entropy, pan_rad, target_pan_rad [9], and for an
                     opponent policy ball_speed_cm_s, opponent_distance_cm,
                     opponent_free_distance_cm; ball_held optional). A bad state: exit 2.
  --public-key KEY   the API's public key (PEM, `activesense-api signing-key show-public`;
                     default: $ACTIVESENSE_PUBLIC_KEY, else results/cluster/policy-signing.pub)
  --help             this text

Without --state, reads states as JSON lines on standard input and answers every line with one
line, flushed at once (a robot's bridge process keeps it running). A line that is not a state of
the policy's scenario (not JSON, a missing or non-finite field, an opponent policy's state without
the opponent fields, longer than 64 KiB) is answered {"error": "line N: why"} (also on stderr) and
the loop goes on. At the end of the input the exit code is 2 when a line was refused, else 0.
)";

constexpr const char* kPullHelp =
    R"(usage: activesense policy pull --experiment ID -o FILE [--every S] [--api URL] [--public-key KEY]

Downloads the experiment's latest policy to FILE and, with --every S, keeps it current: every S
seconds it asks again with If-None-Match (the ETag of the file it has), so an unchanged policy
costs a 304 and no write. A new version replaces FILE atomically (a temporary file in FILE's
directory, synced and renamed over FILE: a robot reading FILE sees the old file or the whole new
one, never a part), then its signature FILE.sig likewise (the API's X-Policy-Signature). An
answer is written only when its signature verifies against the public key and it is a policy
file of that experiment. The ETag of an existing FILE (with a FILE.sig that verifies) is computed
from its bytes (the API's ETag is "sha256-<hex>" of the file), so a restarted pull costs a 304.

  --experiment ID    the experiment (any id, also one named act or pull)
  -o, --out FILE     the local policy file
  --every S          poll every S seconds (0.1-86400) until killed; the API unreachable or no
                     policy yet is reported on stderr and asked again next time (FILE stays).
                     Without it: one poll, exit 0 when FILE is current, 1 when the API failed.
)";

// A state is some 600 bytes; a line far beyond that is not a state, and is not kept in memory.
constexpr std::size_t kMaxStateLineBytes = std::size_t{64} << 10;

int usage(const std::string& command, const std::string& message) {
  std::cerr << "activesense policy " << command << ": " << message << '\n';
  return 2;
}

Result<Flags> parse(std::vector<std::string> args, const std::set<std::string>& with_value,
                    std::set<std::string> switches = {}) {
  for (auto& a : args)
    if (a == "-o") a = "--out";
  switches.insert("help");
  return parse_flags(args, with_value, switches);
}

// One line of at most `max` bytes (the rest of a longer line is read and dropped); false at the
// end of the input.
bool read_bounded_line(std::istream& in, std::string& line, bool& too_long, std::size_t max) {
  line.clear();
  too_long = false;
  std::streambuf* buf = in.rdbuf();
  bool any = false;
  for (int c = buf->sbumpc(); c != std::char_traits<char>::eof(); c = buf->sbumpc()) {
    any = true;
    if (c == '\n') return true;
    if (line.size() < max)
      line.push_back(static_cast<char>(c));
    else
      too_long = true;
  }
  return any;
}

Result<AugmentedState> state_of_line(const Basis& basis, const std::string& line) {
  using R = Result<AugmentedState>;
  if (line.find_first_not_of(" \t") == std::string::npos)
    return R::failure("an empty line, not a state", ErrorKind::kInvalidArgument);
  json j;
  try {
    j = json::parse(line);
  } catch (const nlohmann::json::exception& e) {
    return R::failure("not valid JSON: " + printable(json_error_reason(e), 300),
                      ErrorKind::kInvalidArgument);
  }
  return state_for_basis(basis, j);
}

// The ETag the API would give the policy file at `path`, or "" when there is none to offer (no
// file, or one without a signature that verifies: it is fetched and written again).
// The ETag is of the very bytes that verified: a second read could meet a FILE replaced in
// between (by hand, or by another pull) and offer the ETag of bytes whose signature was never
// checked, which the API would confirm with a 304.
std::string etag_of_file(const std::string& path, const PolicyPublicKey& key) {
  auto file = read_signed_policy_bytes(path, key);
  return file ? service::policy_etag(file->bytes) : "";
}

// One poll: 0 when FILE is current afterwards, 1 when it could not be made so. The ETag offered
// is the file's as it is now, not the one last written: a file deleted or damaged since (by
// anyone) is then fetched and written again instead of being reported current.
int poll_once(ApiClient& client, const wire::ExperimentId& id, const std::string& out,
              const PolicyPublicKey& key, std::int64_t& version) {
  const std::string etag = etag_of_file(out, key);
  auto answer = client.request("GET", experiment_path(id, "/policies/latest"), "", etag);
  const auto fail = [&](const std::string& why) {
    std::cerr << "activesense policy pull: " << why << "; " << out << " kept as it is\n";
    return 1;
  };
  if (!answer) return fail(answer.error());
  if (answer->status == 304) {
    std::cerr << "activesense policy pull: " << out << " is current (304 Not Modified"
              << (version > 0 ? ", policy version " + std::to_string(version) : "") << ")\n";
    return 0;
  }
  if (answer->policy_signature.empty())
    return fail("the API's answer has no X-Policy-Signature, and only signed policies are kept");
  auto policy = verify_signed_policy(answer->body, answer->policy_signature, key, "the API's answer");
  if (!policy) return fail(printable(policy.error(), 400));
  if (policy->experiment != id.str())
    return fail("the API answered a policy of experiment '" + printable(policy->experiment, 64) +
                "', not " + id.str());
  // The API's latest only moves forward: an older version, however validly signed, is a replayed
  // answer (anyone on a plain-HTTP path can replay one), and would roll the robot back.
  if (policy->policy_version < version)
    return fail("the API answered policy version " + std::to_string(policy->policy_version) +
                ", older than version " + std::to_string(version) + " that " + out +
                " holds (a replayed answer?); only a newer or the same version replaces it");
  if (Status s = write_signed_pair(out, answer->body, answer->policy_signature); !s)
    return fail(s.error());
  version = policy->policy_version;
  std::cerr << "activesense policy pull: wrote " << out << " (experiment " << id.str()
            << ", policy version " << version << ", ETag " << printable(answer->etag, 80) << ")\n";
  return 0;
}

}  // namespace

int policy_act_command(const std::vector<std::string>& args) {
  auto flags = parse(args, {"policy", "state", "public-key"}, {"allow-unsigned"});
  if (!flags) return usage("act", flags.error());
  if (flags->has("help")) {
    std::cout << kActHelp;
    return 0;
  }
  const auto policy_path = flags->get("policy");
  if (!policy_path) return usage("act", "--policy FILE is required (the policy file to act with)");
  const auto key_path = flags->get("public-key");
  const bool unsigned_ok = flags->has("allow-unsigned");
  if (unsigned_ok && key_path)
    return usage("act", "--allow-unsigned and --public-key exclude each other");
  Result<PolicyFile> policy = Result<PolicyFile>::failure("no policy read", ErrorKind::kInternal);
  if (unsigned_ok) {
    policy = read_policy_file(*policy_path);
    if (policy)
      std::cerr << "activesense policy act: " << *policy_path
                << " is used without a signature check (--allow-unsigned)\n";
  } else {
    auto key = resolve_public_key(key_path ? &*key_path : nullptr);
    if (!key)
      return usage("act", key.error() + "; --allow-unsigned acts on an unsigned file of your own");
    policy = read_signed_policy_file(*policy_path, key.value());
  }
  if (!policy) return usage("act", policy.error());
  const LinearPolicyData& p = policy->policy;
  if (const auto state_path = flags->get("state")) {
    auto j = read_json_file(*state_path, "state");
    if (!j) return usage("act", j.error());
    auto s = state_for_basis(p.basis, j.value());
    if (!s) return usage("act", *state_path + ": " + s.error());
    std::cout << decision_to_json(decide(p.basis, p.weights, *s)).dump() << '\n';
    return std::cout ? 0 : 1;
  }
  bool any_refused = false;
  std::string line;
  bool too_long = false;
  for (long long n = 1; read_bounded_line(std::cin, line, too_long, kMaxStateLineBytes); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    Result<AugmentedState> s =
        too_long
            ? Result<AugmentedState>::failure(
                  "longer than " + std::to_string(kMaxStateLineBytes >> 10) + " KiB, not a state")
            : state_of_line(p.basis, line);
    if (s) {
      std::cout << decision_to_json(decide(p.basis, p.weights, *s)).dump() << std::endl;
    } else {
      any_refused = true;
      const std::string why = "line " + std::to_string(n) + ": " + s.error();
      std::cout << json{{"error", why}}.dump() << std::endl;
      std::cerr << "activesense policy act: " << why << '\n';
    }
    if (!std::cout) return 1;  // the bridge went away
  }
  return any_refused ? 2 : 0;
}

int policy_pull_command(const std::vector<std::string>& args) {
  auto flags = parse(args, {"api", "experiment", "out", "every", "token", "token-file",
                           "public-key", "ca-cert"});
  if (!flags) return usage("pull", flags.error());
  if (flags->has("help")) {
    std::cout << kPullHelp
              << "  --api URL          the API (default: $ACTIVESENSE_API, else "
                 "http://127.0.0.1:8080)\n"
                 "  --token T          a read (or write) token (default: $ACTIVESENSE_TOKEN)\n"
                 "  --token-file F     a file holding it (default: $ACTIVESENSE_TOKEN_FILE, else\n"
                 "                     results/cluster/token)\n"
              << kPublicKeyHelp << kCaCertHelp << "  --help             this text\n";
    return 0;
  }
  const auto id_text = flags->get("experiment");
  if (!id_text) return usage("pull", "--experiment ID is required (whose policy to pull)");
  auto id = wire::ExperimentId::parse(*id_text, "--experiment");
  if (!id) return usage("pull", printable(id.error(), 300));
  const auto out = flags->get("out");
  if (!out) return usage("pull", "-o FILE is required (the local policy file to keep current)");
  if (Status s = check_output_file("out", *out); !s) return usage("pull", s.error());
  std::optional<double> every_s;
  if (const auto every = flags->get("every")) {
    auto s = parse_number<double>("every", *every, 0.1, 86400.0);
    if (!s) return usage("pull", s.error() + " (seconds between polls)");
    every_s = s.value();
  }
  const auto api = flags->get("api");
  auto url = resolve_api_url(api ? &*api : nullptr);
  if (!url) return usage("pull", url.error());
  const auto token = flags->get("token"), token_file = flags->get("token-file");
  auto bearer = resolve_token(token ? &*token : nullptr, token_file ? &*token_file : nullptr);
  if (!bearer) return usage("pull", bearer.error());
  const auto key_path = flags->get("public-key");
  auto key = resolve_public_key(key_path ? &*key_path : nullptr);
  if (!key) return usage("pull", key.error());
  ClientOptions options;
  options.bearer_token = std::move(bearer.value());
  if (auto ca = flags->get("ca-cert")) options.ca_cert_path = *ca;
  if (Status s = check_client_options(url.value(), options); !s) return usage("pull", s.error());
  ApiClient client(url.value(), options);
  std::int64_t version = 0;
  if (auto f = read_signed_policy_file(*out, key.value())) version = f->policy_version;
  // A pull killed mid-write (kill -9, power loss) leaves its temporary files; the next one tidies.
  if (const int n = remove_stale_temporaries(*out, 60.0) +
                    remove_stale_temporaries(signature_path(*out), 60.0);
      n > 0)
    std::cerr << "activesense policy pull: removed " << n
              << " temporary file(s) an interrupted pull left beside " << *out << '\n';
  while (true) {
    const int code = poll_once(client, *id, *out, key.value(), version);
    if (!every_s) return code;
    std::this_thread::sleep_for(std::chrono::duration<double>(*every_s));
  }
}

}  // namespace activesense::cli
