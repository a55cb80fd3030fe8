// Terminal tables of the API's answers; see results_tables.hpp.
#include "results_tables.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>

#include "api_client.hpp"

namespace activesense::cli {
namespace {

using nlohmann::json;

const json* field(const json& j, const char* key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}

std::string text(const json& j, const char* key) {
  const json* v = field(j, key);
  if (!v || v->is_null()) return "-";
  if (v->is_string())
    return v->get_ref<const std::string&>().empty() ? "-" : printable(v->get<std::string>(), 200);
  return printable(v->dump(), 200);
}

bool number(const json& j, const char* key, double& out) {
  const json* v = field(j, key);
  if (!v || !v->is_number()) return false;
  out = v->get<double>();
  return std::isfinite(out);
}

std::string format(const char* fmt, double v) {
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

std::string whole(const json& j, const char* key) {
  double v = 0;
  return number(j, key, v) ? format("%.0f", v) : "-";
}

std::string fixed(const json& j, const char* key, int precision) {
  double v = 0;
  if (!number(j, key, v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", precision, v);
  return b;
}

std::string general(const json& j, const char* key) {
  double v = 0;
  return number(j, key, v) ? format("%.3g", v) : "-";
}

// The learner reports ‖Δw‖ of every LSPI iteration; the last one says how far it converged.
std::string last_weight_change(const json& report) {
  const json* w = field(report, "weight_change");
  if (w && w->is_array() && !w->empty() && w->back().is_number())
    return format("%.3g", w->back().get<double>());
  return general(report, "weight_change");
}

// "mean ± half-width".
std::string plus_minus(const json& j, const char* mean, const char* half, int precision) {
  const std::string m = fixed(j, mean, precision), h = fixed(j, half, precision);
  if (m == "-") return "-";
  return h == "-" ? m : m + " ± " + h;
}

// A tuned setting {"pointing": {"goal_bearing_entropy_threshold": 0.75}} as
// "goal_bearing_entropy_threshold=0.75": its leaves, comma-separated.
void leaves(const json& j, std::string& out) {
  if (!j.is_object()) return;
  for (const auto& [k, v] : j.items()) {
    if (v.is_object()) {
      leaves(v, out);
      continue;
    }
    if (!out.empty()) out += ", ";
    out += printable(k, 80) + "=" +
           (v.is_number() ? format("%g", v.get<double>()) : printable(v.dump(), 80));
  }
}

const json& summary_of(const json& row) {
  static const json kEmpty = json::object();
  const json* s = field(row, "summary");
  return s && s->is_object() ? *s : kEmpty;
}

}  // namespace

std::size_t display_width(std::string_view utf8) {
  std::size_t n = 0;
  for (char c : utf8)
    if ((static_cast<unsigned char>(c) & 0xC0) != 0x80) ++n;
  return n;
}

void TextTable::add_row(std::vector<std::string> cells) {
  cells.resize(columns_.size());
  rows_.push_back(std::move(cells));
}

void TextTable::print(std::ostream& out, const std::string& indent) const {
  std::vector<std::size_t> width(columns_.size(), 0);
  for (std::size_t c = 0; c < columns_.size(); ++c) {
    if (show_header_) width[c] = display_width(columns_[c].title);
    for (const auto& row : rows_) width[c] = std::max(width[c], display_width(row[c]));
  }
  const auto line = [&](const std::vector<std::string>& cells) {
    std::string s = indent;
    for (std::size_t c = 0; c < cells.size(); ++c) {
      const std::string pad(width[c] - display_width(cells[c]), ' ');
      if (c > 0) s += "  ";
      s += columns_[c].align == Align::kLeft ? cells[c] + pad : pad + cells[c];
    }
    while (!s.empty() && s.back() == ' ') s.pop_back();
    out << s << '\n';
  };
  if (show_header_) {
    std::vector<std::string> titles;
    for (const auto& col : columns_) titles.push_back(col.title);
    line(titles);
  }
  for (const auto& row : rows_) line(row);
}

std::string progress_text(const json& e) {
  const json* p = field(e, "progress");
  if (!p) return "-";
  const std::string phase = text(e, "phase");
  if (phase == "tuning" || phase == "evaluation")
    return whole(*p, "phase_episodes_done") + "/" + whole(*p, "phase_episodes_total") + " " +
           phase + " episodes";
  return whole(*p, "batches_done") + "/" + whole(*p, "batches_total") + " batches";
}

void print_experiment(std::ostream& out, const json& e) {
  using A = TextTable::Align;
  TextTable t({{"", A::kLeft}, {"", A::kLeft}}, false);
  t.add_row({"id", text(e, "id")});
  t.add_row({"name", text(e, "name")});
  t.add_row({"state", text(e, "state")});
  t.add_row({"phase", text(e, "phase")});
  t.add_row({"progress", progress_text(e)});
  t.add_row({"attempts", text(e, "attempts") + " of " + text(e, "max_attempts")});
  t.add_row({"learner", text(e, "learner_id")});
  for (const char* k : {"created_at", "started_at", "finished_at", "submission_id"})
    t.add_row({k, text(e, k)});
  if (const json* err = field(e, "error");
      err && err->is_string() && !err->get<std::string>().empty())
    t.add_row({"error", text(e, "error")});
  t.print(out);
}

void print_experiment_list(std::ostream& out, const json& experiments) {
  using A = TextTable::Align;
  TextTable t({{"id", A::kLeft},
               {"name", A::kLeft},
               {"state", A::kLeft},
               {"phase", A::kLeft},
               {"progress", A::kRight},
               {"created_at", A::kLeft}});
  if (experiments.is_array())
    for (const auto& e : experiments)
      t.add_row({text(e, "id"), text(e, "name"), text(e, "state"), text(e, "phase"),
                 progress_text(e), text(e, "created_at")});
  t.print(out);
}

void print_learning_curve(std::ostream& out, const json& batches) {
  TextTable t({{"batch"},
               {"episodes"},
               {"goals"},
               {"success"},
               {"mean return (95 % CI)"},
               {"LSPI iterations"},
               {"last ‖Δw‖"},
               {"samples"},
               {"policy version"}});
  if (batches.is_array())
    for (const auto& row : batches) {
      const json* wrapped = field(row, "report");
      const json& r = wrapped && wrapped->is_object() ? *wrapped : row;
      const json& s = summary_of(r);
      t.add_row({whole(field(r, "batch") ? r : row, "batch"), whole(s, "episodes"),
                 whole(s, "goals"), fixed(s, "success_ratio", 3),
                 plus_minus(s, "return_mean", "return_ci95", 2), whole(r, "lspi_iterations"),
                 last_weight_change(r), whole(r, "samples"), whole(r, "policy_version")});
    }
  out << "learning curve (one row per batch; the policy after it)\n";
  t.print(out, "  ");
}

json evaluation_results(const json& answer) {
  const auto unwrap = [](const json& j) -> json {
    if (j.is_string()) {
      auto parsed = json::parse(j.get<std::string>(), nullptr, false);
      return parsed.is_discarded() ? json() : parsed;
    }
    return j;
  };
  if (!answer.is_object()) return json();
  if (answer.contains("evaluation") || answer.contains("paired")) return answer;
  const json* list = field(answer, "evaluations");
  if (!list || !list->is_array() || list->empty()) return json();
  const json& last = list->back();
  for (const char* k : {"results", "results_json"})
    if (const json* r = field(last, k)) {
      json inner = unwrap(*r);
      return inner.is_object() ? inner : json();
    }
  return last.is_object() ? last : json();
}

void print_paired(std::ostream& out, const json& paired) {
  using A = TextTable::Align;
  if (!paired.is_array()) return;
  TextTable t({{"a", A::kLeft},
               {"b", A::kLeft},
               {"episodes"},
               {"return a - b"},
               {"95 % CI", A::kLeft},
               {"t p"},
               {"goals a/b"},
               {"only a/b"},
               {"McNemar p"},
               {"lost a/b"},
               {"only a/b"},
               {"McNemar p"}});
  static const json kEmpty = json::object();
  const auto part = [](const json& row, const char* key) -> const json& {
    const json* f = field(row, key);
    return f ? *f : kEmpty;
  };
  const auto pair = [](const json& j, const char* a, const char* b) {
    const std::string x = whole(j, a), y = whole(j, b);
    return x == "-" && y == "-" ? std::string("-") : x + "/" + y;
  };
  for (const auto& row : paired) {
    const json& diff = part(row, "return_difference");
    const json& goals = part(row, "goals");
    const json& lost = part(row, "lost_balls");
    std::string ci = "-";
    if (const json* c = field(diff, "ci95");
        c && c->is_array() && c->size() == 2 && (*c)[0].is_number() && (*c)[1].is_number())
      ci = "[" + format("%.2f", (*c)[0].get<double>()) + ", " +
           format("%.2f", (*c)[1].get<double>()) + "]";
    t.add_row({text(row, "a"), text(row, "b"), whole(row, "episodes"), fixed(diff, "mean", 2), ci,
               general(diff, "p"), pair(goals, "a", "b"), pair(goals, "a_only", "b_only"),
               general(goals, "mcnemar_p"), pair(lost, "a", "b"), pair(lost, "a_only", "b_only"),
               general(lost, "mcnemar_p")});
  }
  out << "paired differences on the same episodes (return: paired t; goals and lost balls: exact "
         "McNemar on the episodes where only one of the two had it)\n";
  t.print(out, "  ");
}

void print_results(std::ostream& out, const json& results) {
  using A = TextTable::Align;
  if (const json* tuning = field(results, "tuning");
      tuning && tuning->is_array() && !tuning->empty()) {
    TextTable t({{"baseline", A::kLeft},
                 {"settings tried"},
                 {"best setting", A::kLeft},
                 {"mean return (95 % CI)"}});
    for (const auto& sweep : *tuning) {
      const json* points = field(sweep, "points");
      const std::size_t n = points && points->is_array() ? points->size() : 0;
      std::string best = "-", ret = "-";
      double b = -1;
      if (number(sweep, "best", b) && b >= 0 && static_cast<std::size_t>(b) < n) {
        const json& p = (*points)[static_cast<std::size_t>(b)];
        best.clear();
        if (const json* params = field(p, "params")) leaves(*params, best);
        if (best.empty()) best = "-";
        ret = plus_minus(summary_of(p), "return_mean", "return_ci95", 2);
      }
      t.add_row({text(sweep, "strategy"), std::to_string(n), best, ret});
    }
    out << "tuning of the baselines (best = highest mean return on the tuning seed)\n";
    t.print(out, "  ");
    out << '\n';
  }
  if (const json* evaluation = field(results, "evaluation"); evaluation && evaluation->is_array()) {
    TextTable t({{"policy", A::kLeft},
                 {"episodes"},
                 {"goals"},
                 {"success ± 95 %"},
                 {"misses"},
                 {"miss cm ± sd"},
                 {"kick fail"},
                 {"lost"},
                 {"limit"},
                 {"return ± 95 %"}});
    for (const auto& row : *evaluation) {
      const json& s = summary_of(row);
      t.add_row({text(row, "policy"), whole(s, "episodes"), whole(s, "goals"),
                 plus_minus(s, "success_ratio", "success_ci95", 3), whole(s, "misses"),
                 plus_minus(s, "miss_distance_mean_cm", "miss_distance_sd_cm", 1),
                 whole(s, "kick_failures"), whole(s, "lost_balls"), whole(s, "time_limits"),
                 plus_minus(s, "return_mean", "return_ci95", 2)});
    }
    out << "Table 1: the learned policy against the tuned baselines (evaluation seed)\n";
    t.print(out, "  ");
  }
  if (const json* paired = field(results, "paired");
      paired && paired->is_array() && !paired->empty()) {
    out << '\n';
    print_paired(out, *paired);
  }
}

}  // namespace activesense::cli
