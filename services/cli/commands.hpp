// The subcommands of the `activesense` command line tool; each returns the process exit code
// (0 success, 1 failure while running, 2 bad usage or configuration).
#pragma once

#include <string>
#include <vector>

namespace activesense::cli {

int simulate_command(const std::vector<std::string>& args);
int train_command(const std::vector<std::string>& args);
int lspi_command(const std::vector<std::string>& args);
int evaluate_command(const std::vector<std::string>& args);
int tune_baseline_command(const std::vector<std::string>& args);
int submit_dds_command(const std::vector<std::string>& args);
// The HTTP commands (activesense-api).
int submit_command(const std::vector<std::string>& args);
int list_command(const std::vector<std::string>& args);
int status_command(const std::vector<std::string>& args);
int results_command(const std::vector<std::string>& args);
int policy_command(const std::vector<std::string>& args);
// `policy act` and `policy pull` (policy_robot.cpp): what a robot's bridge process runs.
int policy_act_command(const std::vector<std::string>& args);
int policy_pull_command(const std::vector<std::string>& args);
int stop_command(const std::vector<std::string>& args);
int delete_command(const std::vector<std::string>& args);

}  // namespace activesense::cli
