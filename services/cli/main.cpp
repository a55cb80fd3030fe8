// activesense: the command line tool. Dispatches to the subcommands.
#include <exception>
#include <iostream>
#include <new>
#include <string>
#include <vector>

#include "commands.hpp"

namespace {

constexpr const char* kUsage =
    R"(activesense: learned sensing strategies for a RoboCup goal-scoring robot

usage: activesense COMMAND [FLAGS]

commands:
  simulate   run episodes with a sensing policy and print a Table-1 style summary
  evaluate   compare policies on the same seeds (Table 1 columns, 95 % intervals, action profile)
  tune-baseline
             sweep the threshold (or greedy weights) of a baseline for its best mean return
  submit-dds publish an experiment on DDS for activesense-learner (and follow it with --wait)
  lspi       run LSPI offline on logged samples (augmented states or generic features)
  train      learn a sensing policy with the paper's protocol (batches of episodes + LSPI)

commands of the experiment service (activesense-api over HTTP; --api URL or ACTIVESENSE_API):
  submit     submit an experiment (and follow it to its results tables with --wait)
  list       list the experiments
  status     an experiment's state, phase and progress
  results    an experiment's learning curve and evaluation tables
  policy     download a policy file; `policy pull` keeps one current, `policy act` runs one
  stop       stop a pending or running experiment
  delete     delete a finished experiment

Run 'activesense COMMAND --help' for the flags of a command.
)";

int dispatch(const std::string& command, const std::vector<std::string>& args) {
  if (command == "simulate") return activesense::cli::simulate_command(args);
  if (command == "evaluate") return activesense::cli::evaluate_command(args);
  if (command == "tune-baseline") return activesense::cli::tune_baseline_command(args);
  if (command == "submit-dds") return activesense::cli::submit_dds_command(args);
  if (command == "submit") return activesense::cli::submit_command(args);
  if (command == "list") return activesense::cli::list_command(args);
  if (command == "status") return activesense::cli::status_command(args);
  if (command == "results") return activesense::cli::results_command(args);
  if (command == "policy") return activesense::cli::policy_command(args);
  if (command == "stop") return activesense::cli::stop_command(args);
  if (command == "delete") return activesense::cli::delete_command(args);
  if (command == "lspi") return activesense::cli::lspi_command(args);
  if (command == "train") return activesense::cli::train_command(args);
  std::cerr << "activesense: unknown command '" << command << "'\n" << kUsage;
  return 2;
}

}  // namespace

// Every bad input is meant to be a value with a message (exit 2). The catches below are the last
// guard, so that nothing a user types ends in an abort (exit 134): running out of memory is a
// failure while running (exit 1), and any other exception is a bug reported as one (exit 1).
int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::cout << kUsage;
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  args.erase(args.begin());
  try {
    return dispatch(command, args);
  } catch (const std::bad_alloc&) {
    std::cerr << command << ": out of memory (the input asks for more than this machine has)\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << command << ": internal error: " << e.what() << '\n';
    return 1;
  }
}
