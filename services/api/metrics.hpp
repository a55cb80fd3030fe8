// The API's own metrics in the Prometheus text exposition format 0.0.4: requests by route pattern,
// method and code (counter), request latency by route (histogram, cumulative buckets and +Inf),
// DDS samples by topic and outcome, episodes ingested and rejected as the learners' statuses
// report them (counters that only grow: a status's decrease is not subtracted), and gauges the
// caller supplies at scrape time (experiments by state, live processes by role).
// Thread safety: every method may be called from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace activesense::api {

struct Gauge {
  std::string name, help;
  std::vector<std::pair<std::string, double>> samples;  // label text ("state=\"RUNNING\"") → value
};

class Metrics {
 public:
  static constexpr std::array<double, 12> kBuckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                      0.05,   0.1,   0.25,   0.5,   1.0,  5.0};
  void record_request(const std::string& route, const std::string& method, int code,
                      double seconds);
  // outcome: accepted | duplicate | ignored | refused
  void record_sample(const std::string& topic, const std::string& outcome);
  void add_episodes(std::uint64_t ingested, std::uint64_t rejected, std::uint64_t unordered);
  std::string exposition(const std::vector<Gauge>& gauges) const;

 private:
  struct Histogram {
    std::array<std::uint64_t, kBuckets.size()> counts{};  // per bucket (not cumulative)
    std::uint64_t count = 0;
    double sum = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::string, std::uint64_t> requests_;  // label text → count
  std::map<std::string, Histogram> latency_;       // route → histogram
  std::map<std::string, std::uint64_t> samples_;
  std::uint64_t episodes_ingested_ = 0, episodes_rejected_ = 0, episodes_unordered_ = 0;
};

// A label value escaped for the exposition format (backslash, quote, newline).
std::string label_value(const std::string& v);

}  // namespace activesense::api
