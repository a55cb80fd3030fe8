// The frame both logged-sample files of `activesense lspi` share (samples.hpp: augmented states;
// feature_samples.hpp: featurized samples): JSON lines, one object a sample, blank lines skipped,
// every error naming its line. Internal to the training room.
#pragma once

#include <cmath>
#include <istream>
#include <nlohmann/json.hpp>
#include <string>

#include "status/result.hpp"

namespace activesense::sample_lines {

// Calls on_sample(object) for every non-blank line of `in` until it returns an error, which comes
// back as "sample line N: <error>"; so does a line that is not a JSON object. A line holding a NUL
// byte is refused: nlohmann-json ends its input there, so what follows would pass unread.
template <class OnSample>
Status read(std::istream& in, OnSample on_sample) {
  std::string line;
  long number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto fail = [&](const std::string& m) {
      return error_status("sample line " + std::to_string(number) + ": " + m);
    };
    if (line.find('\0') != std::string::npos) return fail("holds a NUL byte (not a line of text)");
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) return fail("not valid JSON");
    if (!j.is_object()) return fail("not a JSON object");
    if (Status s = on_sample(j); !s) return fail(s.error());
  }
  if (in.bad()) return error_status("error reading samples");
  return ok_status();
}

// Beyond it a reward squared into b's scale overflows long before it means anything.
inline constexpr double kMaxRewardMagnitude = 1e6;

struct Outcome {
  double reward = 0;
  bool absorbing = false;
};

// "r" (its presence checked by the caller; finite, at most kMaxRewardMagnitude in magnitude) and
// "absorbing" (optional, true or false; false when absent).
inline Result<Outcome> outcome_of(const nlohmann::json& sample) {
  const nlohmann::json& r = sample["r"];
  if (!r.is_number() || !std::isfinite(r.get<double>()) ||
      std::abs(r.get<double>()) > kMaxRewardMagnitude)
    return Result<Outcome>::failure("\"r\" must be a finite number of at most 1e6 in magnitude");
  const auto a = sample.find("absorbing");
  if (a != sample.end() && !a->is_boolean())
    return Result<Outcome>::failure("\"absorbing\" must be true or false");
  return Outcome{r.get<double>(), a != sample.end() && a->get<bool>()};
}

}  // namespace activesense::sample_lines
