// The commands that talk to activesense-api over HTTP: submit (and follow with --wait), list,
// status, results, policy, stop, delete. Local input (flags, ids, the configuration, the output
// file) is checked before any request: exit 2 with a message. What the API refuses is printed as
// "activesense: ERROR_CODE: message", exit 1. Ids are parsed as wire::ExperimentId before they
// become part of a URL, also the ids the API hands back.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <random>
#include <thread>

#include "api_client.hpp"
#include "atomic_file.hpp"
#include "commands.hpp"
#include "config/experiment_config.hpp"
#include "flags.hpp"
#include "policy/policy_file.hpp"
#include "policy/policy_signature.hpp"
#include "policy_key.hpp"
#include "progress.hpp"
#include "results_tables.hpp"

namespace activesense::cli {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr const char* kApiHelp =
    "  --api URL          the API (default: $ACTIVESENSE_API, else http://127.0.0.1:8080)\n"
    "  --token T          the bearer token (default: $ACTIVESENSE_TOKEN)\n"
    "  --token-file F     a file holding it (default: $ACTIVESENSE_TOKEN_FILE, else\n"
    "                     results/cluster/token, the write token scripts/run leaves)\n"
    "  --ca-cert PEM      for an https:// API: the CA certificate its certificate is verified\n"
    "                     against (default: $ACTIVESENSE_CA_CERT, else the system's CAs)\n"
    "  --help             this text\n";

constexpr const char* kSubmitHelp = R"(usage: activesense submit CONFIG.json [FLAGS]

Submits the experiment in CONFIG.json (the `activesense train` configuration, with its
"evaluation" section) to activesense-api and prints the experiment id the API minted. The
configuration is checked here first (exit 2 naming the field). With --wait, follows it through
training, tuning and evaluation with a progress bar on stderr, then prints the results tables.

  --name N           a label for the experiment (default: the API's)
  --submission-id S  makes retries idempotent: the same id and body answer the same experiment
                     (default: a random one per call, so this call's own retries are safe);
                     1-128 of [A-Za-z0-9._-], starting with a letter or a digit
  --max-attempts N   learners that may try it before it FAILED (1-100; default: the API's, 3)
  --wait             follow the experiment to its end; exit 0 when it SUCCEEDED, else 1
  --poll-s S         with --wait: seconds between status reads (default 0.5)
  --unreachable-s S  with --wait: give up (exit 1) when the API cannot be reached for S s
                     (default 60; an API restart within that is waited out)
)";

constexpr const char* kListHelp = R"(usage: activesense list [FLAGS]

Lists the experiments, oldest first, following the API's pages to the end.

  --state S          only PENDING, RUNNING, SUCCEEDED, FAILED or STOPPED experiments
  --max-results N    at most N experiments (1-1000000000; default: all)
  --page-size N      experiments per request (1-1000; default 1000)
  --json             the experiments as a JSON array
)";

constexpr const char* kStatusHelp = R"(usage: activesense status ID [FLAGS]

Prints an experiment's state, phase, progress, attempts, timestamps and error.

  --json             the API's experiment JSON
)";

constexpr const char* kResultsHelp = R"(usage: activesense results ID [FLAGS]

Prints an experiment's learning curve (one row per batch) and, once evaluated, the tuning of the
baselines, the Table-1 comparison with 95 % intervals and the paired differences.

  --json             everything as JSON: {"experiment", "batches", "evaluations"}
)";

constexpr const char* kPolicyHelp = R"(usage: activesense policy ID -o FILE [FLAGS]
       activesense policy pull --experiment ID -o FILE [--every S]   (see policy pull --help)
       activesense policy act --policy FILE [--public-key KEY] ...   (see policy act --help)

Downloads a policy file of an experiment (what a robot runs) and writes it to FILE atomically
(a temporary file renamed over FILE, so FILE is the old file or the whole new one), and its
signature to FILE.sig likewise. The answer's signature (X-Policy-Signature) is verified against
the public key and the answer checked to be a policy file of that experiment before anything is
written. `act` and `pull` are subcommands, not experiment ids (the API's ids are exp-<12 hex>;
fetch an experiment named act or pull with `policy pull --experiment act -o FILE`).

  -o, --out FILE     where to write it (required)
  --version V        a policy version (1, 2, ...; see GET .../policies) or latest (default)
)";

constexpr const char* kStopHelp = R"(usage: activesense stop ID [FLAGS]

Stops a PENDING or RUNNING experiment (its learner ends the run; the state becomes STOPPED).
)";

constexpr const char* kDeleteHelp = R"(usage: activesense delete ID [FLAGS]

Deletes a finished (SUCCEEDED, FAILED or STOPPED) experiment and its results.
)";

// How one command reports: usage errors exit 2 naming the command, API errors exit 1.
struct Reporter {
  std::string command;
  int usage(const std::string& message) const {
    std::cerr << "activesense " << command << ": " << message << '\n';
    return 2;
  }
  int api(const std::string& message) const {
    std::cerr << "activesense: " << message << '\n';
    return 1;
  }
};

// The positional arguments (values of flags in `with_value` skipped over) and the flags.
struct Parsed {
  std::vector<std::string> positional;
  Flags flags;
};

Result<Parsed> parse_command(std::vector<std::string> args, std::set<std::string> with_value,
                             std::set<std::string> switches) {
  with_value.insert({"api", "token", "token-file", "ca-cert"});
  switches.insert("help");
  Parsed p;
  std::vector<std::string> rest;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string a = args[i];
    if (a == "-o") a = "--out";
    if (a.rfind("--", 0) == 0 && a.size() > 2) {
      rest.push_back(a);
      if (a.find('=') == std::string::npos && with_value.count(a.substr(2)) && i + 1 < args.size())
        rest.push_back(args[++i]);
    } else if (a.size() > 1 && a[0] == '-') {
      return Result<Parsed>::failure("unknown flag " + printable(a, 80) + " (see --help)");
    } else {
      p.positional.push_back(a);
    }
  }
  auto flags = parse_flags(rest, with_value, switches);
  if (!flags) return flags.error_value();
  p.flags = std::move(flags.value());
  return p;
}

Result<ApiClient> client_from(const Flags& flags) {
  const auto api = flags.get("api");
  auto url = resolve_api_url(api ? &*api : nullptr);
  if (!url) return url.error_value();
  const auto token = flags.get("token"), token_file = flags.get("token-file");
  auto bearer = resolve_token(token ? &*token : nullptr, token_file ? &*token_file : nullptr);
  if (!bearer) return bearer.error_value();
  ClientOptions options;
  options.bearer_token = std::move(bearer.value());
  if (auto ca = flags.get("ca-cert")) options.ca_cert_path = *ca;
  if (Status s = check_client_options(url.value(), options); !s) return s.error_value();
  return ApiClient(url.value(), options);
}

// The one ID a command takes, parsed before it goes near a URL.
Result<wire::ExperimentId> one_id(const Parsed& p) {
  if (p.positional.empty())
    return Result<wire::ExperimentId>::failure("which experiment? (an ID; see --help)");
  if (p.positional.size() > 1)
    return Result<wire::ExperimentId>::failure("one experiment ID, got " +
                                               std::to_string(p.positional.size()) + " arguments");
  return wire::ExperimentId::parse(p.positional[0], "the experiment ID");
}

std::string random_submission_id() {
  std::random_device rd;
  std::uniform_int_distribution<int> hex(0, 15);
  std::string id = "cli-";
  for (int i = 0; i < 20; ++i) id += "0123456789abcdef"[hex(rd)];
  return id;
}

std::string string_field(const json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : "";
}

bool is_final_state(const std::string& s) {
  return s == "SUCCEEDED" || s == "FAILED" || s == "STOPPED";
}

std::uint64_t count_field(const json& e, const char* key) {
  if (!e.is_object() || !e.contains("progress") || !e["progress"].is_object()) return 0;
  const json& p = e["progress"];
  if (!p.contains(key) || !p[key].is_number()) return 0;
  const double v = p[key].get<double>();
  return v > 0 && v < 1e15 ? static_cast<std::uint64_t>(v) : 0;
}

// Follows an experiment until it ends, a progress bar per phase on stderr.
Result<json> wait_for(ApiClient& client, const wire::ExperimentId& id, double poll_s,
                      double unreachable_s) {
  std::optional<ProgressBar> bar;
  std::string bar_key, note;
  auto last_answer = Clock::now();
  const auto poll = std::chrono::duration<double>(poll_s);
  while (true) {
    auto e = client.get_json(experiment_path(id));
    if (!e) {
      const double silent = std::chrono::duration<double>(Clock::now() - last_answer).count();
      if (e.kind() == ErrorKind::kUnavailable && silent < unreachable_s) {
        std::this_thread::sleep_for(poll);
        continue;
      }
      if (bar) bar->finish();
      return e.error_value();
    }
    last_answer = Clock::now();
    const std::string state = string_field(*e, "state");
    // An answer without a known state would have us wait for ever.
    if (state != "PENDING" && state != "RUNNING" && !is_final_state(state)) {
      if (bar) bar->finish();
      return Result<json>::failure("the API's answer for experiment " + id.str() +
                                       " has no known state (got '" + printable(state, 32) + "')",
                                   ErrorKind::kInternal);
    }
    const std::string phase = string_field(*e, "phase");
    std::string label = phase.empty() ? "training" : phase;
    std::uint64_t done = count_field(*e, "batches_done"), total = count_field(*e, "batches_total");
    if (state == "PENDING") {
      label = "pending", done = 0, total = 1;
    } else if (phase == "tuning" || phase == "evaluation") {
      done = count_field(*e, "phase_episodes_done");
      total = count_field(*e, "phase_episodes_total");
    }
    if (is_final_state(state)) {
      if (bar) bar->finish();
      return e;
    }
    const std::string key = label + "/" + std::to_string(total);
    if (key != bar_key) {
      if (bar) bar->finish();
      bar.emplace(printable(id.str(), 64) + " " + label, static_cast<long>(total));
      bar_key = key, note.clear();
    }
    bar->update(static_cast<long>(done));
    std::string n = printable(state, 32);
    if (state == "PENDING") n += " (waiting for a learner)";
    if (state == "RUNNING") {
      const json* attempts = e->contains("attempts") ? &(*e)["attempts"] : nullptr;
      n += ", attempt " + (attempts && attempts->is_number() ? attempts->dump() : std::string("?"));
      if (const std::string learner = string_field(*e, "learner_id"); !learner.empty())
        n += " on " + printable(learner, 64);
    }
    if (label == "training") n += ", " + std::to_string(done) + "/" + std::to_string(total);
    if (n != note) bar->set_note(note = n);
    std::this_thread::sleep_for(poll);
  }
}

// Learning curve, tuning, Table 1 and paired differences (or all of it as JSON).
int print_results_of(ApiClient& client, const wire::ExperimentId& id, bool as_json,
                     const Reporter& r) {
  auto experiment = client.get_json(experiment_path(id));
  if (!experiment) return r.api(experiment.error());
  auto batches =
      client.get_all_pages(experiment_path(id, "/batches"), "", "batches", SIZE_MAX, 1000);
  if (!batches) return r.api(batches.error());
  auto evaluations = client.get_json(experiment_path(id, "/evaluations"));
  if (!evaluations && evaluations.kind() != ErrorKind::kNotFound) return r.api(evaluations.error());
  const json eval_answer = evaluations ? evaluations.value() : json();
  if (as_json) {
    // The lists themselves, not the API's envelopes ({"evaluations": [...]} once, not twice).
    const json eval_list = eval_answer.is_object() && eval_answer.contains("evaluations")
                               ? eval_answer["evaluations"]
                               : json::array();
    std::cout << json{{"experiment", experiment.value()},
                      {"batches", batches.value()},
                      {"evaluations", eval_list}}
                     .dump(2)
              << '\n';
    return 0;
  }
  std::cout << "experiment " << id.str() << " (" << printable(string_field(*experiment, "name"), 80)
            << "): " << printable(string_field(*experiment, "state"), 32) << '\n';
  if (const std::string err = string_field(*experiment, "error"); !err.empty())
    std::cout << "error: " << printable(err) << '\n';
  std::cout << '\n';
  print_learning_curve(std::cout, batches.value());
  std::cout << '\n';
  const json results = evaluation_results(eval_answer);
  if (results.is_object())
    print_results(std::cout, results);
  else
    std::cout << "(no evaluation yet: it runs after the last batch, when the configuration's "
                 "evaluation section enables it)\n";
  return 0;
}

}  // namespace

int submit_command(const std::vector<std::string>& args) {
  const Reporter r{"submit"};
  auto p = parse_command(args, {"name", "submission-id", "max-attempts", "poll-s", "unreachable-s"},
                         {"wait"});
  if (!p) return r.usage(p.error());
  const Flags& flags = p->flags;
  if (flags.has("help")) {
    std::cout << kSubmitHelp << kApiHelp;
    return 0;
  }
  if (p->positional.size() != 1)
    return r.usage(p->positional.empty()
                       ? "which configuration? (CONFIG.json; see --help)"
                       : "one configuration file, got " + std::to_string(p->positional.size()));
  const std::string& path = p->positional[0];
  // The whole configuration is checked here (every field, across fields) before it is sent; what
  // is sent is the file as written, so the API sees the user's own fields and its defaults.
  if (auto config = read_config_file(path); !config) return r.usage(config.error());
  auto config_json = read_json_file(path, "configuration");
  if (!config_json) return r.usage(config_json.error());
  json body = {{"config", config_json.value()}};
  if (auto name = flags.get("name")) {
    if (Status s = wire::check_experiment_label(*name, "--name"); !s) return r.usage(s.error());
    body["name"] = *name;
  }
  std::string submission_id = random_submission_id();
  if (auto s = flags.get("submission-id")) {
    if (Status c = wire::check_process_id(*s, "--submission-id"); !c) return r.usage(c.error());
    submission_id = *s;
  }
  body["submission_id"] = submission_id;
  int max_attempts = 0;
  if (Status s = read_number<int>(flags, "max-attempts", max_attempts, 1, 100); !s)
    return r.usage(s.error());
  if (max_attempts > 0) body["max_attempts"] = max_attempts;
  double poll_s = 0.5, unreachable_s = 60.0;
  if (Status s = read_number<double>(flags, "poll-s", poll_s, 0.01, 60.0); !s)
    return r.usage(s.error());
  if (Status s = read_number<double>(flags, "unreachable-s", unreachable_s, 0.0, 86400.0); !s)
    return r.usage(s.error());
  auto client = client_from(flags);
  if (!client) return r.usage(client.error());

  // The submission id makes a retry of a request whose answer was lost safe: the API answers the
  // experiment the first one made. A refused connection is not retried (nothing was sent).
  Result<json> answer = Result<json>::failure("no request sent", ErrorKind::kInternal);
  int status = 0;
  for (int attempt = 0;; ++attempt) {
    answer = client->post_json("/experiments", body, &status);
    if (answer || answer.kind() != ErrorKind::kUnavailable || attempt == 3 ||
        !client->last_request_connected())
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(500 << attempt));
  }
  if (!answer) return r.api(answer.error());
  auto id = wire::ExperimentId::parse(string_field(*answer, "id"), "the API's experiment id");
  if (!id) return r.api(id.error());
  std::cout << id->str() << '\n' << std::flush;
  std::cerr << "activesense submit: "
            << (status == 200 ? "already submitted with this submission id: " : "submitted ")
            << "experiment " << id->str() << " (" << printable(string_field(*answer, "state"), 32)
            << ")\n";
  if (!flags.has("wait")) return 0;
  auto last = wait_for(*client, *id, poll_s, unreachable_s);
  if (!last) return r.api(last.error());
  const std::string state = string_field(*last, "state");
  std::cerr << "activesense submit: experiment " << id->str() << " " << printable(state, 32)
            << (string_field(*last, "error").empty()
                    ? ""
                    : ": " + printable(string_field(*last, "error")))
            << '\n';
  if (state != "SUCCEEDED") return 1;
  std::cout << '\n';
  return print_results_of(*client, *id, false, r);
}

int list_command(const std::vector<std::string>& args) {
  const Reporter r{"list"};
  auto p = parse_command(args, {"state", "max-results", "page-size"}, {"json"});
  if (!p) return r.usage(p.error());
  if (p->flags.has("help")) {
    std::cout << kListHelp << kApiHelp;
    return 0;
  }
  if (!p->positional.empty())
    return r.usage("unexpected argument '" + printable(p->positional[0], 80) + "'");
  std::string query;
  if (auto state = p->flags.get("state")) {
    std::string upper;
    for (char c : *state) upper += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    if (upper != "PENDING" && upper != "RUNNING" && upper != "SUCCEEDED" && upper != "FAILED" &&
        upper != "STOPPED")
      return r.usage("--state must be PENDING, RUNNING, SUCCEEDED, FAILED or STOPPED, got '" +
                     printable(*state, 80) + "'");
    query = "state=" + upper;
  }
  long long max_results = 1'000'000'000;
  if (Status s = read_number<long long>(p->flags, "max-results", max_results, 1, 1'000'000'000); !s)
    return r.usage(s.error());
  int page_size = 1000;
  if (Status s = read_number<int>(p->flags, "page-size", page_size, 1, 1000); !s)
    return r.usage(s.error());
  auto client = client_from(p->flags);
  if (!client) return r.usage(client.error());
  auto items = client->get_all_pages("/experiments", query, "experiments",
                                     static_cast<std::size_t>(max_results),
                                     static_cast<std::size_t>(page_size));
  if (!items) return r.api(items.error());
  if (p->flags.has("json"))
    std::cout << items->dump(2) << '\n';
  else
    print_experiment_list(std::cout, items.value());
  return 0;
}

int status_command(const std::vector<std::string>& args) {
  const Reporter r{"status"};
  auto p = parse_command(args, {}, {"json"});
  if (!p) return r.usage(p.error());
  if (p->flags.has("help")) {
    std::cout << kStatusHelp << kApiHelp;
    return 0;
  }
  auto id = one_id(*p);
  if (!id) return r.usage(id.error());
  auto client = client_from(p->flags);
  if (!client) return r.usage(client.error());
  auto e = client->get_json(experiment_path(*id));
  if (!e) return r.api(e.error());
  if (p->flags.has("json"))
    std::cout << e->dump(2) << '\n';
  else
    print_experiment(std::cout, e.value());
  return 0;
}

int results_command(const std::vector<std::string>& args) {
  const Reporter r{"results"};
  auto p = parse_command(args, {}, {"json"});
  if (!p) return r.usage(p.error());
  if (p->flags.has("help")) {
    std::cout << kResultsHelp << kApiHelp;
    return 0;
  }
  auto id = one_id(*p);
  if (!id) return r.usage(id.error());
  auto client = client_from(p->flags);
  if (!client) return r.usage(client.error());
  return print_results_of(*client, *id, p->flags.has("json"), r);
}

int policy_command(const std::vector<std::string>& args) {
  // `act` and `pull` are words of their own, never an experiment id: the API mints ids
  // "exp-<12 hex>", and one named act or pull (possible over DDS) is fetched with `policy pull
  // --experiment act -o FILE`.
  if (!args.empty() && (args[0] == "act" || args[0] == "pull")) {
    const std::vector<std::string> rest(args.begin() + 1, args.end());
    return args[0] == "act" ? policy_act_command(rest) : policy_pull_command(rest);
  }
  const Reporter r{"policy"};
  auto p = parse_command(args, {"version", "out", "public-key"}, {});
  if (!p) return r.usage(p.error());
  if (p->flags.has("help")) {
    std::cout << kPolicyHelp << kPublicKeyHelp << kApiHelp;
    return 0;
  }
  auto id = one_id(*p);
  if (!id) return r.usage(id.error());
  std::string version = "latest";
  if (auto v = p->flags.get("version"); v && *v != "latest") {
    // Versions count from 1, the policy learned from the first batch (as the API numbers them).
    auto n = parse_number<long long>("version", *v, 1, 1'000'000'000'000LL);
    if (!n)
      return r.usage(
          "--version must be latest or a whole number between 1 and 1000000000000, "
          "got '" +
          printable(*v, 80) + "'");
    version = std::to_string(n.value());
  }
  const auto out = p->flags.get("out");
  if (!out) return r.usage("-o FILE is required (where to write the policy)");
  if (Status s = check_output_file("out", *out); !s) return r.usage(s.error());
  const auto key_path = p->flags.get("public-key");
  auto key = resolve_public_key(key_path ? &*key_path : nullptr);
  if (!key) return r.usage(key.error());
  auto client = client_from(p->flags);
  if (!client) return r.usage(client.error());
  auto answer = client->request("GET", experiment_path(*id, "/policies/" + version));
  if (!answer) return r.api(answer.error());
  // A robot runs what is written here: only a signed policy file of this experiment replaces FILE.
  if (answer->policy_signature.empty())
    return r.api("the API's answer has no X-Policy-Signature; " + *out + " not written");
  auto policy =
      verify_signed_policy(answer->body, answer->policy_signature, key.value(), "the API's answer");
  if (!policy) return r.api(printable(policy.error(), 400) + "; " + *out + " not written");
  if (policy->experiment != id->str())
    return r.api("the API answered a policy of experiment '" + printable(policy->experiment, 64) +
                 "', not " + id->str() + "; " + *out + " not written");
  if (Status s = write_signed_pair(*out, answer->body, answer->policy_signature); !s)
    return r.api(s.error());
  std::cerr << "activesense policy: wrote " << *out << " (experiment "
            << printable(policy->experiment, 64) << ", policy version " << policy->policy_version
            << (answer->etag.empty() ? "" : ", ETag " + printable(answer->etag, 80)) << ")\n";
  return 0;
}

int stop_command(const std::vector<std::string>& args) {
  const Reporter r{"stop"};
  auto p = parse_command(args, {}, {});
  if (!p) return r.usage(p.error());
  if (p->flags.has("help")) {
    std::cout << kStopHelp << kApiHelp;
    return 0;
  }
  auto id = one_id(*p);
  if (!id) return r.usage(id.error());
  auto client = client_from(p->flags);
  if (!client) return r.usage(client.error());
  auto e = client->post_json(experiment_path(*id, "/stop"), json());
  if (!e) return r.api(e.error());
  const std::string state = string_field(*e, "state");
  std::cout << "experiment " << id->str() << ": "
            << (state.empty() ? "stop requested" : printable(state, 32)) << '\n';
  return 0;
}

int delete_command(const std::vector<std::string>& args) {
  const Reporter r{"delete"};
  auto p = parse_command(args, {}, {});
  if (!p) return r.usage(p.error());
  if (p->flags.has("help")) {
    std::cout << kDeleteHelp << kApiHelp;
    return 0;
  }
  auto id = one_id(*p);
  if (!id) return r.usage(id.error());
  auto client = client_from(p->flags);
  if (!client) return r.usage(client.error());
  auto e = client->delete_json(experiment_path(*id));
  if (!e) return r.api(e.error());
  std::cout << "deleted experiment " << id->str() << '\n';
  return 0;
}

}  // namespace activesense::cli
