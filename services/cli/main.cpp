// activesense: the command line tool. Dispatches to the subcommands.
#include <iostream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace {

constexpr const char* kUsage =
    R"(activesense: learned sensing strategies for a RoboCup goal-scoring robot

usage: activesense COMMAND [FLAGS]

commands:
  simulate   run episodes with a sensing policy and print a Table-1 style summary
  train      learn a sensing policy with the paper's protocol (batches of episodes + LSPI)

Run 'activesense COMMAND --help' for the flags of a command.
)";

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::cout << kUsage;
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  args.erase(args.begin());
  if (command == "simulate") return activesense::cli::simulate_command(args);
  if (command == "train") return activesense::cli::train_command(args);
  std::cerr << "activesense: unknown command '" << command << "'\n" << kUsage;
  return 2;
}
