// ExperimentState: the life of an experiment as every process and the REST API show it.
// PENDING (accepted, not started) -> RUNNING -> SUCCEEDED | FAILED | STOPPED; the last three are
// final and never change. On the wire and in stores the state travels as its upper-case name.
// Phase: which part of the paper's protocol a running experiment is in (training, tuning of the
// baselines, evaluation, done), as its lower-case name.
#pragma once

#include <optional>
#include <string_view>

namespace activesense::wire {

enum class ExperimentState { kPending, kRunning, kSucceeded, kFailed, kStopped };

constexpr std::string_view state_name(ExperimentState s) {
  switch (s) {
    case ExperimentState::kPending:
      return "PENDING";
    case ExperimentState::kRunning:
      return "RUNNING";
    case ExperimentState::kSucceeded:
      return "SUCCEEDED";
    case ExperimentState::kFailed:
      return "FAILED";
    case ExperimentState::kStopped:
      return "STOPPED";
  }
  return "FAILED";
}

// The state of an upper-case name; nothing for anything else.
constexpr std::optional<ExperimentState> parse_state(std::string_view name) {
  for (auto s : {ExperimentState::kPending, ExperimentState::kRunning, ExperimentState::kSucceeded,
                 ExperimentState::kFailed, ExperimentState::kStopped})
    if (state_name(s) == name) return s;
  return std::nullopt;
}

constexpr bool is_final(ExperimentState s) {
  return s == ExperimentState::kSucceeded || s == ExperimentState::kFailed ||
         s == ExperimentState::kStopped;
}

// Whether `from` may become `to`: forward only, and a final state never changes.
constexpr bool may_become(ExperimentState from, ExperimentState to) {
  if (is_final(from)) return false;
  if (from == ExperimentState::kPending) return to != ExperimentState::kPending;
  return is_final(to);  // from RUNNING
}

enum class Phase { kTraining, kTuning, kEvaluation, kDone };

constexpr std::string_view phase_name(Phase p) {
  switch (p) {
    case Phase::kTraining:
      return "training";
    case Phase::kTuning:
      return "tuning";
    case Phase::kEvaluation:
      return "evaluation";
    case Phase::kDone:
      return "done";
  }
  return "done";
}

// The phase of a lower-case name; nothing for anything else.
constexpr std::optional<Phase> parse_phase(std::string_view name) {
  for (auto p : {Phase::kTraining, Phase::kTuning, Phase::kEvaluation, Phase::kDone})
    if (phase_name(p) == name) return p;
  return std::nullopt;
}

}  // namespace activesense::wire
