// `activesense submit-dds`: publishes one Experiment on DDS for the learner (until the REST
// front-end exists) and, with --wait, follows its status to the end with a progress bar.
#include <chrono>
#include <fstream>
#include <iostream>
#include <thread>

#include "commands.hpp"
#include "config/experiment_config.hpp"
#include "dds/messages.hpp"
#include "progress.hpp"
#include "service_flags.hpp"

namespace activesense::cli {
namespace {

constexpr const char* kHelp = R"(usage: activesense submit-dds CONFIG.json [FLAGS]

Publishes the experiment in CONFIG.json (the `activesense train` configuration) on DDS, waits
until a learner has received it, and with --wait follows it to the end.

  --id ID            experiment id (default: the configuration's "name")
  --warm-start FILE  a warm_start.json to start from (A, b and weights of an earlier run)
  --wait             follow the experiment's status until it is done or failed
  --timeout S        give up waiting for a learner after S seconds (default 30)
)";

}  // namespace

int submit_dds_command(const std::vector<std::string>& args) {
  std::set<std::string> with_value = {"id", "warm-start", "timeout"};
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
  const std::string id = flags->get("id").value_or(config->name);
  auto domain = service::domain_options(flags.value());
  if (!domain) return fail(domain.error());
  auto participant = dds::Participant::create(domain.value());
  if (!participant) return fail(participant.error(), 1);
  auto writer = dds::open_writer<activesense_msg_Experiment>(*participant.value());
  auto status = dds::open_reader<activesense_msg_ExperimentStatus>(*participant.value());
  if (!writer || !status) return fail(writer ? status.error() : writer.error(), 1);

  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_s));
  while (writer->matched_readers() == 0) {
    if (std::chrono::steady_clock::now() > deadline)
      return fail("no learner on DDS domain " + std::to_string(domain->domain_id) + " after " +
                      std::to_string(timeout_s) + " s",
                  1);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  activesense_msg_Experiment m{};
  m.experiment_id = dds::borrow_string(id);
  m.config_json = dds::borrow_string(config_text);
  m.warm_start_json = dds::borrow_string(warm);
  if (Status s = writer->write(m); !s) return fail(s.error(), 1);
  if (Status s = writer->wait_for_acks(timeout_s); !s) return fail(s.error(), 1);
  std::cerr << "submit-dds: experiment '" << id << "' delivered\n";
  if (!flags->has("wait")) return 0;

  ProgressBar bar("experiment " + id, config->training.max_batches);
  std::string state = "running", error;
  while (state == "running" && !service::stop_requested().load()) {
    status->take([&](const activesense_msg_ExperimentStatus& s) {
      if (!s.experiment_id || id != s.experiment_id) return;
      state = s.state ? s.state : "";
      error = s.error ? s.error : "";
      bar.update(s.batches_done);
      bar.set_note("policy v" + std::to_string(s.policy_version) + ", " +
                   std::to_string(s.episodes_stored) + " episodes, " +
                   std::to_string(s.rejected_samples) + " rejected");
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  bar.finish();
  std::cout << "experiment " << id << ": " << state << (error.empty() ? "" : ": " + error) << '\n';
  return state == "done" ? 0 : 1;
}

}  // namespace activesense::cli
