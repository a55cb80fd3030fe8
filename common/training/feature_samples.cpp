// The featurized-sample file of `activesense lspi --format features`; see feature_samples.hpp.
#include "training/feature_samples.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <istream>
#include <sstream>
#include <string>

#include "training/sample_lines.hpp"

namespace activesense {
namespace {

// Feature values as rewards (sample_lines.hpp): larger ones overflow A long before they mean
// anything; real features are scaled near 1.
constexpr double kMaxMagnitude = sample_lines::kMaxRewardMagnitude;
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
  std::vector<int> idx;
  std::vector<double> val;
  Status read = sample_lines::read(in, [&](const nlohmann::json& j) -> Status {
    if (!j.contains("phi") || !j.contains("r")) return error_status("needs \"phi\" and \"r\"");
    auto outcome = sample_lines::outcome_of(j);
    if (!outcome) return outcome.error_value();
    const bool absorbing = outcome->absorbing;
    idx.clear();
    val.clear();
    if (Status s = parse_sparse(j["phi"], features, idx, val, "phi"); !s) return s;
    if (static_cast<int>(idx.size()) > features) return error_status("phi has too many entries");
    const auto sample = static_cast<std::int64_t>(p.size());
    p.add(idx.data(), val.data(), static_cast<int>(idx.size()), outcome->reward, absorbing, sample);
    const bool has_next = j.contains("next") && !j["next"].is_null();
    if (!absorbing && !has_next)
      return error_status("a sample that is not absorbing needs \"next\"");
    if (has_next && (!j["next"].is_array() || static_cast<int>(j["next"].size()) != actions))
      return error_status("\"next\" must hold one sparse list per action (" +
                          std::to_string(actions) + ")");
    for (int a = 0; a < actions; ++a) {
      if (has_next && !absorbing) {
        idx.clear();
        val.clear();
        if (Status s =
                parse_sparse(j["next"][a], features, idx, val, "next[" + std::to_string(a) + "]");
            !s)
          return s;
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
      return error_status("the samples so far and LSPI need " + gib_text(held) +
                          ", more than the " + gib_text(static_cast<double>(memory_budget_bytes)) +
                          " a run may hold");
    return ok_status();
  });
  if (!read) return read;
  if (p.size() == 0) return error_status("no samples");
  return ok_status();
}

}  // namespace activesense
