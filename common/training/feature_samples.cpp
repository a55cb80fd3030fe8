// The featurized-sample file of `activesense lspi --format features`; see feature_samples.hpp.
#include "training/feature_samples.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <istream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace activesense {
namespace {

constexpr double kMaxMagnitude = 1e6;
constexpr double kLspiMatricesHeld = 6.0;
constexpr int kMaxFeatures = 1'000'000, kMaxActions = 256;

std::string gib_text(double bytes) {
  std::ostringstream os;
  os << std::setprecision(3) << bytes / double(1 << 30) << " GiB";
  return os.str();
}

// What one sample costs in memory beyond its entries: its reward, flags, offsets and next-state
// id, and the offsets of its next features for every action (2 KiB at 256 actions, so a file of
// short absorbing lines is bounded by them, not by its entries).
double sample_bytes(int action_count) {
  return 64.0 + static_cast<double>(action_count) * sizeof(std::int64_t);
}

// An entry of φ or of a next-state list: its index and its value.
constexpr double kEntryBytes = sizeof(int) + sizeof(double);

Status parse_sparse(const nlohmann::json& j, int features, std::vector<int>& idx,
                    std::vector<double>& val, const std::string& what) {
  if (!j.is_array()) return error_status(what + " must be an array of [index, value] pairs");
  for (const auto& e : j) {
    if (!e.is_array() || e.size() != 2 || !e[0].is_number_integer() || !e[1].is_number())
      return error_status(what + " entries must be [index, value]");
    const auto i = e[0].get<std::int64_t>();
    const double v = e[1].get<double>();
    if (i < 0 || i >= features)
      return error_status(what + " index " + std::to_string(i) + " is outside 0.." +
                          std::to_string(features - 1));
    if (!std::isfinite(v) || std::abs(v) > kMaxMagnitude)
      return error_status(what + " values must be finite and at most 1e6 in magnitude");
    idx.push_back(static_cast<int>(i));
    val.push_back(v);
  }
  return ok_status();
}

}  // namespace

double lspi_bytes(int feature_count) {
  return kLspiMatricesHeld * sizeof(double) * static_cast<double>(feature_count) * feature_count;
}

Status check_feature_shape(int feature_count, int action_count) {
  if (feature_count < 1 || feature_count > kMaxFeatures)
    return error_status("--features must be between 1 and " + std::to_string(kMaxFeatures) +
                        ", got " + std::to_string(feature_count));
  if (lspi_bytes(feature_count) > static_cast<double>(kMemoryBudgetBytes))
    return error_status("--features " + std::to_string(feature_count) + " needs " +
                        std::to_string(static_cast<int>(kLspiMatricesHeld)) + " matrices of " +
                        std::to_string(feature_count) + " x " + std::to_string(feature_count) +
                        " doubles = " + gib_text(lspi_bytes(feature_count)) +
                        " for LSPI, more than the " +
                        gib_text(static_cast<double>(kMemoryBudgetBytes)) + " a run may hold");
  if (action_count < 1 || action_count > kMaxActions)
    return error_status("--actions must be between 1 and " + std::to_string(kMaxActions) +
                        ", got " + std::to_string(action_count));
  return ok_status();
}

FeatureSamples::FeatureSamples(int feature_count, int action_count) {
  problem_.feature_count = feature_count;
  problem_.action_count = action_count;
  problem_.max_next_nonzeros = 1;
  problem_.next_features = [this](std::int64_t next, int action, int* i, double* v) {
    return next_features(next, action, i, v);
  };
}

int FeatureSamples::next_features(std::int64_t sample, int action, int* idx, double* val) const {
  const std::size_t slot =
      static_cast<std::size_t>(sample) * static_cast<std::size_t>(problem_.action_count) +
      static_cast<std::size_t>(action);
  const auto b = next_offset_[slot], e = next_offset_[slot + 1];
  for (auto k = b; k < e; ++k) {
    idx[k - b] = next_index_[static_cast<std::size_t>(k)];
    val[k - b] = next_value_[static_cast<std::size_t>(k)];
  }
  return static_cast<int>(e - b);
}

Status read_feature_samples(std::istream& in, FeatureSamples& out,
                            std::uint64_t memory_budget_bytes) {
  lspi::Problem& p = out.problem_;
  const int features = p.feature_count, actions = p.action_count;
  std::string line;
  long number = 0;
  std::vector<int> idx;
  std::vector<double> val;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto fail = [&](const std::string& m) {
      return error_status("sample line " + std::to_string(number) + ": " + m);
    };
    // nlohmann-json ends its input at a NUL byte, so what follows one would pass unread.
    if (line.find('\0') != std::string::npos) return fail("holds a NUL byte (not a line of text)");
    const auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return fail("not a JSON object");
    if (!j.contains("phi") || !j.contains("r")) return fail("needs \"phi\" and \"r\"");
    if (!j["r"].is_number() || !std::isfinite(j["r"].get<double>()) ||
        std::abs(j["r"].get<double>()) > kMaxMagnitude)
      return fail("\"r\" must be a finite number of at most 1e6 in magnitude");
    if (j.contains("absorbing") && !j["absorbing"].is_boolean())
      return fail("\"absorbing\" must be true or false");
    const bool absorbing = j.contains("absorbing") && j["absorbing"].get<bool>();
    idx.clear();
    val.clear();
    if (Status s = parse_sparse(j["phi"], features, idx, val, "phi"); !s) return fail(s.error());
    if (static_cast<int>(idx.size()) > features) return fail("phi has too many entries");
    const auto sample = static_cast<std::int64_t>(p.size());
    p.add(idx.data(), val.data(), static_cast<int>(idx.size()), j["r"].get<double>(), absorbing,
          sample);
    const bool has_next = j.contains("next") && !j["next"].is_null();
    if (!absorbing && !has_next) return fail("a sample that is not absorbing needs \"next\"");
    if (has_next && (!j["next"].is_array() || static_cast<int>(j["next"].size()) != actions))
      return fail("\"next\" must hold one sparse list per action (" + std::to_string(actions) +
                  ")");
    for (int a = 0; a < actions; ++a) {
      if (has_next && !absorbing) {
        idx.clear();
        val.clear();
        if (Status s =
                parse_sparse(j["next"][a], features, idx, val, "next[" + std::to_string(a) + "]");
            !s)
          return fail(s.error());
        out.next_index_.insert(out.next_index_.end(), idx.begin(), idx.end());
        out.next_value_.insert(out.next_value_.end(), val.begin(), val.end());
        p.max_next_nonzeros = std::max(p.max_next_nonzeros, static_cast<int>(idx.size()));
      }
      out.next_offset_.push_back(static_cast<std::int64_t>(out.next_index_.size()));
    }
    const double held =
        static_cast<double>(p.size()) * sample_bytes(actions) +
        static_cast<double>(p.phi_index.size() + out.next_index_.size()) * kEntryBytes +
        lspi_bytes(features);
    if (held > static_cast<double>(memory_budget_bytes))
      return fail("the samples so far and LSPI need " + gib_text(held) + ", more than the " +
                  gib_text(static_cast<double>(memory_budget_bytes)) + " a run may hold");
  }
  if (in.bad()) return error_status("error reading samples");
  if (p.size() == 0) return error_status("no samples");
  return ok_status();
}

}  // namespace activesense
