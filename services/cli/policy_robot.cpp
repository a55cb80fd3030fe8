// `activesense policy act` and `activesense policy pull`: what runs next to a robot. `act` answers
// the decision of a policy file for augmented states (one, or JSON lines on standard input for a
// bridge process); `pull` keeps a local policy file current from activesense-api with
// If-None-Match, replacing it atomically. Bad flags and a bad --state exit 2 naming the problem;
// on standard input a bad line is answered with an error line and the loop goes on.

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
#include "policy_etag.hpp"

namespace activesense::cli {
namespace {

using nlohmann::json;

constexpr const char* kActHelp = R"(usage: activesense policy act --policy FILE [--state STATE.json]

Prints what the policy in FILE decides for an augmented state, as one line of JSON:
  {"action": "marker2", "action_index": 3, "q": [the nine Q-values, in the file's action order]}
The action is the greedy one (the largest Q, ties to the lowest index), as the learner's policy
code decides; the file's epsilon (exploration while training) is not applied. Numbers are printed
so that they read back to the same doubles.

  --policy FILE      a policy file (activesense policy / policy pull / train writes one)
  --state FILE       one state as a JSON object (the "s" objects of `train --save-samples`:
                     ball_distance_cm, ball_bearing_rad, goal_bearing_rad, robot_entropy,
                     ball_entropy, goal_bearing_entropy, pan_rad, target_pan_rad [9], and for an
                     opponent policy ball_speed_cm_s, opponent_distance_cm,
                     opponent_free_distance_cm; ball_held optional). A bad state: exit 2.
  --help             this text

Without --state, reads states as JSON lines on standard input and answers every line with one
line, flushed at once (a robot's bridge process keeps it running). A line that is not a state of
the policy's scenario (not JSON, a missing or non-finite field, an opponent policy's state without
the opponent fields, longer than 64 KiB) is answered {"error": "line N: why"} (also on stderr) and
the loop goes on. At the end of the input the exit code is 2 when a line was refused, else 0.
)";

constexpr const char* kPullHelp =
    R"(usage: activesense policy pull --experiment ID -o FILE [--every S] [--api URL]

Downloads the experiment's latest policy to FILE and, with --every S, keeps it current: every S
seconds it asks again with If-None-Match (the ETag of the file it has), so an unchanged policy
costs a 304 and no write. A new version replaces FILE atomically (a temporary file in FILE's
directory, synced and renamed over FILE: a robot reading FILE sees the old file or the whole new
one, never a part). An answer is written only when it is a policy file of that experiment. The
ETag of an existing FILE is computed from its bytes (the API's ETag is "sha256-<hex>" of the
file), so a restarted pull costs a 304 too.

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

Result<Flags> parse(std::vector<std::string> args, const std::set<std::string>& with_value) {
  for (auto& a : args)
    if (a == "-o") a = "--out";
  return parse_flags(args, with_value, {"help"});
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

// The ETag the API would give the policy file at `path`, or "" when there is none to offer.
std::string etag_of_file(const std::string& path) {
  auto j = read_json_file(path, "policy");
  if (!j || !policy_from_json(j.value())) return "";
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return "";
  std::string bytes;
  char chunk[1 << 16];
  for (std::size_t n; (n = std::fread(chunk, 1, sizeof chunk, f)) > 0;) bytes.append(chunk, n);
  std::fclose(f);
  return service::policy_etag(bytes);
}

// One poll: 0 when FILE is current afterwards, 1 when it could not be made so. The ETag offered
// is the file's as it is now, not the one last written: a file deleted or damaged since (by
// anyone) is then fetched and written again instead of being reported current.
int poll_once(ApiClient& client, const wire::ExperimentId& id, const std::string& out,
              std::int64_t& version) {
  const std::string etag = etag_of_file(out);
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
  const auto j = json::parse(answer->body, nullptr, false);
  if (j.is_discarded()) return fail("the API's answer is not JSON, so not a policy file");
  auto policy = policy_from_json(j);
  if (!policy) return fail("the API's answer is not a policy file (" + policy.error() + ")");
  if (policy->experiment != id.str())
    return fail("the API answered a policy of experiment '" + printable(policy->experiment, 64) +
                "', not " + id.str());
  if (Status s = write_atomically(out, answer->body); !s) return fail(s.error());
  version = policy->policy_version;
  std::cerr << "activesense policy pull: wrote " << out << " (experiment " << id.str()
            << ", policy version " << version << ", ETag " << printable(answer->etag, 80) << ")\n";
  return 0;
}

}  // namespace

int policy_act_command(const std::vector<std::string>& args) {
  auto flags = parse(args, {"policy", "state"});
  if (!flags) return usage("act", flags.error());
  if (flags->has("help")) {
    std::cout << kActHelp;
    return 0;
  }
  const auto policy_path = flags->get("policy");
  if (!policy_path) return usage("act", "--policy FILE is required (the policy file to act with)");
  auto policy = read_policy_file(*policy_path);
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
  auto flags = parse(args, {"api", "experiment", "out", "every", "token", "token-file"});
  if (!flags) return usage("pull", flags.error());
  if (flags->has("help")) {
    std::cout << kPullHelp
              << "  --api URL          the API (default: $ACTIVESENSE_API, else "
                 "http://127.0.0.1:8080)\n"
                 "  --token T          a read (or write) token (default: $ACTIVESENSE_TOKEN)\n"
                 "  --token-file F     a file holding it (default: $ACTIVESENSE_TOKEN_FILE, else\n"
                 "                     results/cluster/token)\n"
                 "  --help             this text\n";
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
  ClientOptions options;
  options.bearer_token = std::move(bearer.value());
  ApiClient client(url.value(), options);
  std::int64_t version = 0;
  if (auto f = read_policy_file(*out)) version = f->policy_version;
  // A pull killed mid-write (kill -9, power loss) leaves its temporary file; the next one tidies.
  if (const int n = remove_stale_temporaries(*out, 60.0); n > 0)
    std::cerr << "activesense policy pull: removed " << n
              << " temporary file(s) an interrupted pull left beside " << *out << '\n';
  while (true) {
    const int code = poll_once(client, *id, *out, version);
    if (!every_s) return code;
    std::this_thread::sleep_for(std::chrono::duration<double>(*every_s));
  }
}

}  // namespace activesense::cli
