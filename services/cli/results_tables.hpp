// Terminal tables of what activesense-api answers: an experiment's status, the experiment list,
// the learning curve, the tuning sweeps, the Table-1 comparison with 95 % intervals and the paired
// differences. Column widths are measured on the final cells (in characters, so "±" counts
// once), which keeps every column aligned whatever the names. Missing or mistyped fields of an
// answer show as "-" (never an exception); server text is made printable.
#pragma once

#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace activesense::cli {

// Characters a terminal shows for UTF-8 text (continuation bytes do not count).
std::size_t display_width(std::string_view utf8);

class TextTable {
 public:
  enum class Align { kLeft, kRight };
  struct Column {
    std::string title;
    Align align = Align::kRight;
  };
  explicit TextTable(std::vector<Column> columns, bool show_header = true)
      : columns_(std::move(columns)), show_header_(show_header) {}
  // Missing cells are empty; extra cells are dropped.
  void add_row(std::vector<std::string> cells);
  void print(std::ostream& out, const std::string& indent = "") const;

 private:
  std::vector<Column> columns_;
  std::vector<std::vector<std::string>> rows_;
  bool show_header_;
};

// "3/10 batches" in training, "120/300 tuning episodes" in the later phases.
std::string progress_text(const nlohmann::json& experiment);

void print_experiment(std::ostream& out, const nlohmann::json& experiment);
void print_experiment_list(std::ostream& out, const nlohmann::json& experiments);
// Rows of GET .../batches: each the learner's batch report, or {"batch", "report": {...}}.
void print_learning_curve(std::ostream& out, const nlohmann::json& batches);
// The results of GET .../evaluations: the results object itself ({tuning, evaluation, paired}),
// or {"evaluations": [...]} whose last entry is it or holds it under "results" /
// "results_json" (an object or its text). Null when there is none.
nlohmann::json evaluation_results(const nlohmann::json& answer);
// The paired rows (paired_comparison_to_json's) as a table: return difference with its interval
// and t p-value, goals and lost balls with McNemar's p. `evaluate` prints its own with it too.
void print_paired(std::ostream& out, const nlohmann::json& paired);
// Tuning sweeps, the Table-1 comparison and the paired differences of a results object.
void print_results(std::ostream& out, const nlohmann::json& results);

}  // namespace activesense::cli
