// The results database, the system of record (SQLite): experiments (creation sequence, submission
// id, request fingerprint, state, phase, progress, attempts, learner, error, timestamps, config),
// batches, every policy version (bytes and sha256), evaluations, final warm starts and the
// processes seen. The API process is its only writer.
//
// Design decisions:
// - A versioned schema (table schema_version), migrated forward at open in one transaction per
//   step; a database of a newer version is refused, an older one is migrated, never dropped.
// - WAL, synchronous=FULL (a 201 means the experiment survives a power loss), foreign keys on.
//   One writing connection behind a mutex (every write one BEGIN IMMEDIATE transaction) and a
//   pool of reading connections, so reads never wait for a writer's fsync. Every statement is
//   prepared once per connection and bound; no SQL is ever built from input.
// - Experiments are ordered by `seq` (AUTOINCREMENT: never reused, even after a DELETE), which
//   page tokens carry: inserts land after every issued token, so pages have no duplicate or gap.
// - A finished state (SUCCEEDED, FAILED, STOPPED) never changes: every state update is guarded in
//   its WHERE clause, so a late message cannot move it.
// Thread safety: every method may be called from any thread.
#pragma once

#include <sqlite3.h>

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "status/result.hpp"
#include "wire/experiment_state.hpp"

namespace activesense::api {

inline constexpr int kSchemaVersion = 3;

struct ExperimentRow {
  std::int64_t seq = 0;
  std::string id;
  std::optional<std::string> submission_id;
  std::string fingerprint;
  std::string name;
  std::string config_json;
  wire::ExperimentState state = wire::ExperimentState::kPending;
  std::string phase;
  std::int64_t batches_done = 0, batches_total = 0;
  std::int64_t phase_episodes_done = 0, phase_episodes_total = 0;
  std::int64_t policy_version = 0;
  std::int64_t episodes_stored = 0, rejected_samples = 0, unordered_samples = 0;
  std::int64_t attempts = 0, max_attempts = 3;
  std::string learner_id;
  std::string error;
  std::string created_at;
  std::optional<std::string> started_at, finished_at;
  bool evaluation_stored = false;
};

struct NewExperiment {
  std::string id;
  std::optional<std::string> submission_id;
  std::string fingerprint;  // of the canonical request (see submission.hpp)
  std::string name;
  std::string config_json;
  std::string warm_start_json;  // the warm start it starts from; empty for none
  std::int64_t batches_total = 0;
  std::int64_t max_attempts = 3;
};

enum class SubmitOutcome { kCreated, kSameSubmission, kConflict };
struct Submitted {
  SubmitOutcome outcome;
  ExperimentRow row;  // the new row, or the one already stored under that submission id
};

struct BatchRow {
  std::int64_t batch = 0;
  std::string report_json;
  std::string stored_at;
};
struct PolicyInfo {
  std::int64_t version = 0;
  std::string sha256;
  std::int64_t bytes = 0;
  std::string stored_at;
};
struct PolicyBytes {
  std::int64_t version = 0;
  std::string sha256;
  std::string bytes;
};
struct ProcessRow {
  std::string process_id, role;
  std::int64_t sequence_number = 0, episodes_done = 0;
  std::string first_seen, last_seen;
};

// What a learner's status may change of its experiment (from the assigned learner and attempt).
struct StatusUpdate {
  wire::ExperimentState state = wire::ExperimentState::kRunning;
  std::string phase;
  std::int64_t batches_done = 0, phase_episodes_done = 0, phase_episodes_total = 0;
  std::int64_t policy_version = 0, episodes_stored = 0, rejected_samples = 0;
  std::int64_t unordered_samples = 0;
  std::string error;
};

enum class ChangeOutcome { kDone, kNotFound, kWrongState };

// An API bearer token as stored (see access_tokens.hpp): never its secret, only the MAC of it.
struct TokenRow {
  std::string id;
  std::string hash;   // HMAC-SHA256 of the secret, 32 bytes
  std::string scope;  // read | write
  std::string created_at;
  std::optional<std::int64_t> expires_at_s;  // Unix time; none: never
  std::optional<std::string> revoked_at;
};

// RFC 3339 UTC with milliseconds, e.g. 2026-12-15T09:40:00.123Z.
std::string now_rfc3339();

class ResultsDb {
 public:
  // readers: connections for concurrent reads.
  static Result<std::unique_ptr<ResultsDb>> open(const std::string& path, int readers = 4);
  ~ResultsDb();
  ResultsDb(const ResultsDb&) = delete;
  ResultsDb& operator=(const ResultsDb&) = delete;

  // The per-database secret page tokens are signed with (made at creation).
  const std::string& token_secret() const { return secret_; }

  // One transaction: the submission id's row if there is one (same fingerprint: the same
  // submission; another: a conflict), else the new row.
  Result<Submitted> submit(const NewExperiment& e);
  Result<std::optional<ExperimentRow>> experiment(const std::string& id);
  // Experiments after `after_seq` in creation order (of one state if given), at most `limit`.
  Result<std::vector<ExperimentRow>> experiments(std::optional<wire::ExperimentState> state,
                                                 std::int64_t after_seq, int limit);
  // Every experiment not finished (the bridge's view after a restart and each tick).
  Result<std::vector<ExperimentRow>> unfinished();
  // PENDING or RUNNING → STOPPED (kWrongState when finished).
  Result<ChangeOutcome> stop(const std::string& id);
  // Removes a finished experiment and all it holds (kWrongState when not finished).
  Result<ChangeOutcome> remove(const std::string& id);
  Result<std::map<std::string, std::int64_t>> count_by_state();

  Result<std::vector<BatchRow>> batches(const std::string& id, std::int64_t after_batch, int limit);
  Result<std::vector<PolicyInfo>> policies(const std::string& id);
  // The version asked for, or the latest when none.
  Result<std::optional<PolicyBytes>> policy(const std::string& id,
                                            std::optional<std::int64_t> version);
  Result<std::optional<std::string>> evaluation(const std::string& id);
  Result<std::optional<std::string>> final_warm_start(const std::string& id);
  // The warm start the experiment was submitted with (empty for none).
  Result<std::string> initial_warm_start(const std::string& id);

  // ---- the bridge's writes (each one transaction) ----
  // PENDING → RUNNING (or RUNNING → RUNNING with a new attempt) under `learner_id`; attempts + 1.
  Result<ChangeOutcome> assign(const std::string& id, const std::string& learner_id,
                               std::int64_t expected_attempts);
  // RUNNING → PENDING (no live learner to take it over), learner cleared.
  Result<ChangeOutcome> requeue(const std::string& id, std::int64_t expected_attempts);
  // Not finished → FAILED with the reason.
  Result<ChangeOutcome> fail(const std::string& id, const std::string& reason);
  // A status of the assigned learner and attempt (else kWrongState); a final state is set once.
  Result<ChangeOutcome> apply_status(const std::string& id, const std::string& learner_id,
                                     std::int64_t attempt, const StatusUpdate& u);
  // The batch, its policy (at policy_version: batch + 1, or batch + 2 when warm-started) and, on
  // the last batch, the warm start: INSERT OR IGNORE, one transaction. False when the batch was
  // already stored.
  Result<bool> store_batch(const std::string& id, std::int64_t batch,
                           const std::string& report_json, const std::string& policy_json,
                           std::int64_t policy_version, const std::string& warm_start_json);
  Result<bool> store_evaluation(const std::string& id, const std::string& results_json);
  // Batches stored without a gap from 0 (what the Ack acknowledges).
  Result<std::int64_t> batches_stored(const std::string& id);
  Status record_process(const ProcessRow& p);
  Result<std::vector<ProcessRow>> processes();

  // ---- bearer tokens (the token subcommands and the server's authentication) ----
  // False when the id is taken.
  Result<bool> add_token(const TokenRow& t);
  Result<std::optional<TokenRow>> token(const std::string& id);
  Result<std::vector<TokenRow>> tokens();
  // kNotFound for an unknown id, kWrongState when it was revoked already.
  Result<ChangeOutcome> revoke_token(const std::string& id);

  class Conn;

 private:
  ResultsDb() = default;
  struct ReaderLease;
  ReaderLease reader();
  std::unique_ptr<Conn> writer_;
  std::mutex writer_mutex_;
  std::vector<std::unique_ptr<Conn>> readers_;
  std::vector<Conn*> free_readers_;
  std::mutex readers_mutex_;
  std::condition_variable reader_free_;
  std::string secret_;
};

}  // namespace activesense::api
