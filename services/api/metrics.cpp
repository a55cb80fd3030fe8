// See metrics.hpp.
#include "metrics.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

namespace activesense::api {

std::string label_value(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\')
      out += "\\\\";
    else if (c == '"')
      out += "\\\"";
    else if (c == '\n')
      out += "\\n";
    else
      out += c;
  }
  return out;
}

namespace {
// Numbers as the format writes them: integers plainly, others with enough digits to round-trip.
std::string number(double v) {
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  if (std::isnan(v)) return "NaN";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest text that reads back as v
  return std::string(buf, r.ptr);
}
void header(std::ostringstream& os, const std::string& name, const char* type,
            const std::string& help) {
  os << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
}
}  // namespace

void Metrics::record_request(const std::string& route, const std::string& method, int code,
                             double seconds) {
  const std::string labels = "route=\"" + label_value(route) + "\",method=\"" +
                             label_value(method) + "\",code=\"" + std::to_string(code) + "\"";
  std::lock_guard lock(mutex_);
  ++requests_[labels];
  Histogram& h = latency_[route];
  std::size_t i = 0;
  while (i < kBuckets.size() && seconds > kBuckets[i]) ++i;
  if (i < kBuckets.size()) ++h.counts[i];
  ++h.count;
  h.sum += seconds;
}

void Metrics::record_sample(const std::string& topic, const std::string& outcome) {
  const std::string labels =
      "topic=\"" + label_value(topic) + "\",outcome=\"" + label_value(outcome) + "\"";
  std::lock_guard lock(mutex_);
  ++samples_[labels];
}

void Metrics::add_episodes(std::uint64_t ingested, std::uint64_t rejected,
                           std::uint64_t unordered) {
  std::lock_guard lock(mutex_);
  episodes_ingested_ += ingested;
  episodes_rejected_ += rejected;
  episodes_unordered_ += unordered;
}

std::string Metrics::exposition(const std::vector<Gauge>& gauges) const {
  std::ostringstream os;
  std::lock_guard lock(mutex_);
  header(os, "activesense_http_requests_total", "counter",
         "HTTP requests answered, by route pattern, method and status code.");
  for (const auto& [labels, n] : requests_)
    os << "activesense_http_requests_total{" << labels << "} " << n << '\n';
  header(os, "activesense_http_request_duration_seconds", "histogram",
         "Time from routing to the response, by route pattern.");
  for (const auto& [route, h] : latency_) {
    const std::string r = "route=\"" + label_value(route) + "\"";
    std::uint64_t cumulative = 0;
    for (std::size_t i = 0; i < kBuckets.size(); ++i) {
      cumulative += h.counts[i];
      os << "activesense_http_request_duration_seconds_bucket{" << r << ",le=\""
         << number(kBuckets[i]) << "\"} " << cumulative << '\n';
    }
    os << "activesense_http_request_duration_seconds_bucket{" << r << ",le=\"+Inf\"} " << h.count
       << '\n';
    os << "activesense_http_request_duration_seconds_sum{" << r << "} " << number(h.sum) << '\n';
    os << "activesense_http_request_duration_seconds_count{" << r << "} " << h.count << '\n';
  }
  header(os, "activesense_dds_samples_total", "counter",
         "DDS samples the API read, by topic and outcome (accepted, duplicate, ignored: not from "
         "the assigned learner and attempt, refused: failed validation).");
  for (const auto& [labels, n] : samples_)
    os << "activesense_dds_samples_total{" << labels << "} " << n << '\n';
  header(os, "activesense_episodes_ingested_total", "counter",
         "Episodes the learners reported stored, summed over experiments.");
  os << "activesense_episodes_ingested_total " << episodes_ingested_ << '\n';
  header(os, "activesense_samples_rejected_total", "counter",
         "Samples the learners reported rejected, summed over experiments.");
  os << "activesense_samples_rejected_total " << episodes_rejected_ << '\n';
  header(os, "activesense_samples_unordered_total", "counter",
         "Samples the learners reported asked for by no order (not stored, not rejected), summed "
         "over experiments.");
  os << "activesense_samples_unordered_total " << episodes_unordered_ << '\n';
  for (const Gauge& g : gauges) {
    header(os, g.name, "gauge", g.help);
    for (const auto& [labels, v] : g.samples)
      os << g.name << (labels.empty() ? "" : "{" + labels + "}") << ' ' << number(v) << '\n';
  }
  return os.str();
}

}  // namespace activesense::api
