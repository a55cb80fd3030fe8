// What a submitter asks the learner to run, from an --experiment file or an Experiment message,
// and when two submissions of one id ask for the same thing. The id is a wire::ExperimentId from
// the start, so nothing hostile ever reaches a path or a key.
//
// Decisions: a file's id is its "name" (which must then be a string) or else the file's stem; its
// configuration is stored as the parsed JSON written out again (read_json_file bounds the size);
// a file's configuration is checked whole before anything is stored (a bad file stops the
// learner with exit 2 and the field named), while a bad configuration over DDS is stored and
// ends FAILED with the field named (the submitter sees why on the status topic). Two
// submissions are the same when their configurations and warm starts are equal as JSON
// (whitespace and key order aside): a re-sent experiment is idempotent, any other is a conflict.
#pragma once

#include <string>

#include "status/result.hpp"
#include "store.hpp"
#include "wire/experiment_id.hpp"
#include "wire/messages.hpp"

namespace activesense::learner {

struct Submission {
  wire::ExperimentId id;
  std::string config_json;
  std::string warm_start_json;  // empty: none
  // The claim it came with: kAnyLearner (files, submit-dds) or this learner's id, and the attempt.
  std::string claim = std::string(wire::kAnyLearner);
  std::int32_t attempt = 1;
};

Result<Submission> submission_from_file(const std::string& path);

bool same_experiment(const StoredExperiment& stored, const Submission& again);

}  // namespace activesense::learner
