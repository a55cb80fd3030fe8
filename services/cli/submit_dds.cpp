// `activesense submit-dds`: publishes one Experiment on DDS for the learner (until the REST
// front-end exists) and, with --wait, follows its status to the end with a progress bar.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "config/experiment_config.hpp"
#include "progress.hpp"
#include "service_flags.hpp"
#include "wire/messages.hpp"
#include "wire/submission_fingerprint.hpp"
#include "wire/topics.hpp"

namespace activesense::cli {
namespace {

constexpr const char* kHelp = R"(usage: activesense submit-dds CONFIG.json [FLAGS]

Publishes the experiment in CONFIG.json (the `activesense train` configuration) on DDS, waits
until a learner has received it, and with --wait follows it to the end.

  --id ID            experiment id (default: the configuration's "name"): 1-64 of
                     [A-Za-z0-9._-], starting with a letter or a digit
  --warm-start FILE  a warm_start.json to start from (A, b and weights of an earlier run)
  --wait             follow the experiment's status until it SUCCEEDED, FAILED or STOPPED
  --timeout S        give up waiting for a learner after S seconds (default 30)
  --status-timeout S with --wait: give up (exit 1) when no status of the experiment arrives
                     for S seconds (default 60)
)";

// Seconds as a user typed them ("1", "0.5"), not std::to_string's "1.000000".
std::string shown_seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", s);
  return b;
}

}  // namespace

int submit_dds_command(const std::vector<std::string>& args) {
  std::set<std::string> with_value = {"id", "warm-start", "timeout", "status-timeout"};
  for (const auto& n : service::domain_flag_names()) with_value.insert(n);
  // The one positional argument is the configuration; flag values are skipped over.
  std::vector<std::string> rest;
  std::string config_path;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.rfind("--", 0) == 0) {
      rest.push_back(a);
      if (a.find('=') == std::string::npos && with_value.count(a.substr(2)) && i + 1 < args.size())
        rest.push_back(args[++i]);
    } else if (config_path.empty()) {
      config_path = a;
    } else {
      rest.push_back(a);  // parse_flags reports it
    }
  }
  auto flags = parse_flags(rest, with_value, {"wait", "help"});
  const auto fail = [](const std::string& m, int code = 2) {
    std::cerr << "submit-dds: " << m << '\n';
    return code;
  };
  if (!flags) return fail(flags.error());
  if (flags->has("help")) {
    std::cout << kHelp << service::kDomainFlagsHelp;
    return 0;
  }
  if (config_path.empty()) return fail("which configuration? (see --help)");
  std::ifstream in(config_path);
  if (!in) return fail("cannot open " + config_path);
  const std::string config_text((std::istreambuf_iterator<char>(in)), {});
  const auto j = nlohmann::json::parse(config_text, nullptr, false);
  if (j.is_discarded()) return fail(config_path + " is not valid JSON");
  auto config = config_from_json(j);
  if (!config) return fail(config_path + ": " + config.error());
  std::string warm;
  if (auto p = flags->get("warm-start")) {
    std::ifstream w(*p);
    if (!w) return fail("cannot open " + *p);
    warm.assign((std::istreambuf_iterator<char>(w)), {});
  }
  double timeout_s = 30.0;
  if (Status s = read_number<double>(flags.value(), "timeout", timeout_s, 0.1, 1e6); !s)
    return fail(s.error());
  double status_timeout_s = 60.0;
  if (Status s = read_number<double>(flags.value(), "status-timeout", status_timeout_s, 0.1, 1e6);
      !s)
    return fail(s.error());
  auto parsed_id = flags->get("id") ? wire::ExperimentId::parse(*flags->get("id"), "--id")
                                    : wire::ExperimentId::parse(
                                          config->name, "the configuration's name (or --id)");
  if (!parsed_id) return fail(parsed_id.error());
  // The direct mode: any learner (a single learner on the domain), first attempt, run it.
  const wire::Experiment experiment{parsed_id.value(),
                                    config_text,
                                    warm,
                                    std::string(wire::kAnyLearner),
                                    1,
                                    wire::ExperimentState::kRunning};
  const std::string& id = experiment.id.str();
  if (config_text.size() > wire::kMaxConfigBytes)
    return fail(config_path + " is larger than " + std::to_string(wire::kMaxConfigBytes) +
                " bytes");
  if (warm.size() > wire::kMaxWarmStartBytes)
    return fail("--warm-start is larger than " + std::to_string(wire::kMaxWarmStartBytes) +
                " bytes");
  auto domain = service::domain_options(flags.value(), "api");
  if (!domain) return fail(domain.error());
  auto participant = dds::Participant::create(domain.value());
  if (!participant) return fail(participant.error(), 1);
  auto writer = dds::open_writer<activesense_msg_Experiment>(*participant.value());
  auto status = dds::open_reader<activesense_msg_ExperimentStatus>(*participant.value());
  if (!writer || !status) return fail(writer ? status.error() : writer.error(), 1);

  using Clock = std::chrono::steady_clock;
  const auto seconds = [](double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  };
  const auto deadline = Clock::now() + seconds(timeout_s);
  while (writer->matched_readers() == 0) {
    if (Clock::now() > deadline)
      return fail("no learner on DDS domain " + std::to_string(domain->domain_id) + " after " +
                      shown_seconds(timeout_s) + " s",
                  1);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (Status s = writer->write(wire::to_message(experiment)); !s) return fail(s.error(), 1);
  if (Status s = writer->wait_for_acks(timeout_s); !s) return fail(s.error(), 1);
  std::cerr << "submit-dds: experiment '" << id << "' delivered\n";
  if (!flags->has("wait")) return 0;

  const std::string own_tag =
      wire::fingerprint_tag(wire::submission_fingerprint(config_text, warm));
  ProgressBar bar("experiment " + id, config->training.max_batches);
  wire::ExperimentState state = wire::ExperimentState::kPending;
  std::string error;
  auto last_status = Clock::now();
  while (!wire::is_final(state) && !service::stop_requested().load()) {
    status->take([&](const activesense_msg_ExperimentStatus& m) {
      auto s = wire::decode_status(m);
      if (!s) {
        std::cerr << "submit-dds: ignored a status: " << s.error() << '\n';
        return;
      }
      if (s->experiment != experiment.id) return;
      last_status = Clock::now();
      state = s->state;
      error = s->error;
      bar.update(s->batches_done);
      bar.set_note(std::string(wire::state_name(state)) + ", policy v" +
                   std::to_string(s->policy_version) + ", " + std::to_string(s->episodes_stored) +
                   " episodes, " + std::to_string(s->rejected_samples) + " rejected");
    });
    if (!wire::is_final(state) && Clock::now() - last_status > seconds(status_timeout_s)) {
      bar.finish();
      return fail("no status of experiment '" + id + "' for " + shown_seconds(status_timeout_s) +
                      " s (--status-timeout); is the learner still running?",
                  1);
    }
    // The learner refuses a re-submission of a known id with another configuration by answering
    // with the known experiment's status and a "conflict: ..." error naming the refused
    // submission's fingerprint (it may not touch the first experiment). Ours refused: following
    // that experiment to its end would be waiting for someone else's. Someone else's refused:
    // ours goes on.
    if (error.rfind("conflict:", 0) == 0 && error.find(own_tag) != std::string::npos) {
      bar.finish();
      return fail("experiment '" + id + "' was refused: " + error, 1);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  bar.finish();
  std::cout << "experiment " << id << ": " << wire::state_name(state)
            << (error.empty() ? "" : ": " + error) << '\n';
  return state == wire::ExperimentState::kSucceeded ? 0 : 1;
}

}  // namespace activesense::cli
