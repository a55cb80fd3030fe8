// Table output shared by the commands that print the paper's Table 1 columns.
#pragma once

#include <iosfwd>
#include <string>

#include "episode/batch.hpp"

namespace activesense::cli {

void print_summary_header(std::ostream& out);
void print_summary_row(std::ostream& out, const std::string& name, const Summary& s);

}  // namespace activesense::cli
