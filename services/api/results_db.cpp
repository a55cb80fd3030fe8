// The results database; see results_db.hpp.
#include "results_db.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>

#include "crypto.hpp"

namespace activesense::api {
namespace {

// Migration i takes a database from version i to i + 1 (version 0: an empty file).
constexpr const char* kMigrations[] = {
    R"(
CREATE TABLE meta (key TEXT PRIMARY KEY, value BLOB NOT NULL);
CREATE TABLE experiments (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  id TEXT NOT NULL UNIQUE,
  submission_id TEXT UNIQUE,
  fingerprint TEXT NOT NULL,
  name TEXT NOT NULL,
  config_json TEXT NOT NULL,
  warm_start_json BLOB NOT NULL DEFAULT '',
  state TEXT NOT NULL,
  phase TEXT NOT NULL DEFAULT '',
  batches_done INTEGER NOT NULL DEFAULT 0,
  batches_total INTEGER NOT NULL,
  phase_episodes_done INTEGER NOT NULL DEFAULT 0,
  phase_episodes_total INTEGER NOT NULL DEFAULT 0,
  policy_version INTEGER NOT NULL DEFAULT 0,
  episodes_stored INTEGER NOT NULL DEFAULT 0,
  rejected_samples INTEGER NOT NULL DEFAULT 0,
  attempts INTEGER NOT NULL DEFAULT 0,
  max_attempts INTEGER NOT NULL,
  learner_id TEXT NOT NULL DEFAULT '',
  error TEXT NOT NULL DEFAULT '',
  created_at TEXT NOT NULL,
  started_at TEXT,
  finished_at TEXT);
CREATE INDEX experiments_by_state ON experiments (state, seq);
CREATE TABLE batches (
  experiment_id TEXT NOT NULL REFERENCES experiments (id) ON DELETE CASCADE,
  batch INTEGER NOT NULL, report_json TEXT NOT NULL, stored_at TEXT NOT NULL,
  PRIMARY KEY (experiment_id, batch)) WITHOUT ROWID;
CREATE TABLE policies (
  experiment_id TEXT NOT NULL REFERENCES experiments (id) ON DELETE CASCADE,
  version INTEGER NOT NULL, bytes BLOB NOT NULL, sha256 TEXT NOT NULL, stored_at TEXT NOT NULL,
  PRIMARY KEY (experiment_id, version));
CREATE TABLE evaluations (
  experiment_id TEXT PRIMARY KEY REFERENCES experiments (id) ON DELETE CASCADE,
  results_json TEXT NOT NULL, stored_at TEXT NOT NULL);
CREATE TABLE warm_starts (
  experiment_id TEXT PRIMARY KEY REFERENCES experiments (id) ON DELETE CASCADE,
  bytes BLOB NOT NULL, sha256 TEXT NOT NULL, stored_at TEXT NOT NULL);
CREATE TABLE processes (
  process_id TEXT PRIMARY KEY, role TEXT NOT NULL, sequence_number INTEGER NOT NULL,
  episodes_done INTEGER NOT NULL, first_seen TEXT NOT NULL, last_seen TEXT NOT NULL);
)",
    // 2: bearer tokens (access_tokens.hpp).
    R"(
CREATE TABLE tokens (
  id TEXT PRIMARY KEY, hash BLOB NOT NULL, scope TEXT NOT NULL, created_at TEXT NOT NULL,
  expires_at_s INTEGER, revoked_at TEXT) WITHOUT ROWID;
)",
    // 3: samples asked for by no order, apart from the rejected (ExperimentStatus).
    R"(
ALTER TABLE experiments ADD COLUMN unordered_samples INTEGER NOT NULL DEFAULT 0;
)",
};
constexpr int kMigrationCount = sizeof(kMigrations) / sizeof(kMigrations[0]);
static_assert(kMigrationCount == kSchemaVersion, "one migration per schema version");

constexpr const char* kExperimentColumns =
    "seq, id, submission_id, fingerprint, name, config_json, state, phase, batches_done, "
    "batches_total, phase_episodes_done, phase_episodes_total, policy_version, episodes_stored, "
    "rejected_samples, unordered_samples, attempts, max_attempts, learner_id, error, created_at, "
    "started_at, "
    "finished_at, EXISTS (SELECT 1 FROM evaluations v WHERE v.experiment_id = experiments.id)";

std::string sql_with_columns(const char* head, const char* tail) {
  return std::string(head) + kExperimentColumns + tail;
}

}  // namespace

std::string now_rfc3339() {
  const auto now = std::chrono::system_clock::now();
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch());
  const std::time_t t = static_cast<std::time_t>(ms.count() / 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms.count() % 1000));
  return buf;
}

// A connection and its prepared statements (prepared on first use, kept for the connection's
// life; keyed by the statement text).
class ResultsDb::Conn {
 public:
  explicit Conn(sqlite3* db) : db_(db) {}
  ~Conn() {
    for (auto& [sql, s] : statements_) sqlite3_finalize(s);
    sqlite3_close(db_);
  }
  sqlite3* db() { return db_; }
  std::string error(const std::string& what) const { return what + ": " + sqlite3_errmsg(db_); }
  Status exec(const char* sql) {
    char* msg = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &msg) != SQLITE_OK) {
      std::string e = msg ? msg : sqlite3_errmsg(db_);
      sqlite3_free(msg);
      return error_status("results database: " + e, ErrorKind::kUnavailable);
    }
    return ok_status();
  }
  // A bound statement, reset when the Query goes.
  class Query {
   public:
    explicit Query(sqlite3_stmt* s) : s_(s) {}
    ~Query() {
      if (s_) {
        sqlite3_reset(s_);
        sqlite3_clear_bindings(s_);
      }
    }
    Query(const Query&) = delete;
    Query& operator=(const Query&) = delete;
    bool ok() const { return s_ != nullptr; }
    Query& text(int i, const std::string& v) {
      sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
      return *this;
    }
    Query& blob(int i, const std::string& v) {
      sqlite3_bind_blob(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
      return *this;
    }
    Query& i64(int i, std::int64_t v) {
      sqlite3_bind_int64(s_, i, v);
      return *this;
    }
    Query& opt_text(int i, const std::optional<std::string>& v) {
      if (v) return text(i, *v);
      sqlite3_bind_null(s_, i);
      return *this;
    }
    // SQLITE_ROW, SQLITE_DONE or an error code.
    int step() { return sqlite3_step(s_); }
    std::string col_text(int i) {
      const auto* p = static_cast<const char*>(sqlite3_column_blob(s_, i));
      return p ? std::string(p, static_cast<std::size_t>(sqlite3_column_bytes(s_, i))) : "";
    }
    std::optional<std::string> col_opt_text(int i) {
      if (sqlite3_column_type(s_, i) == SQLITE_NULL) return std::nullopt;
      return col_text(i);
    }
    std::int64_t col_i64(int i) { return sqlite3_column_int64(s_, i); }
    sqlite3_stmt* raw() { return s_; }

   private:
    sqlite3_stmt* s_;
  };
  Query query(const std::string& sql) {
    auto it = statements_.find(sql);
    if (it == statements_.end()) {
      sqlite3_stmt* s = nullptr;
      if (sqlite3_prepare_v3(db_, sql.c_str(), -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr) !=
          SQLITE_OK)
        s = nullptr;
      it = statements_.emplace(sql, s).first;
    }
    return Query(it->second);
  }
  Status begin() { return exec("BEGIN IMMEDIATE;"); }
  Status commit() {
    Status s = exec("COMMIT;");
    if (!s) (void)exec("ROLLBACK;");
    return s;
  }
  void rollback() { (void)exec("ROLLBACK;"); }

 private:
  sqlite3* db_;
  std::map<std::string, sqlite3_stmt*> statements_;
};

namespace {

using Query = ResultsDb::Conn::Query;

Error db_error(ResultsDb::Conn& c, const std::string& what) {
  return Error{ErrorKind::kUnavailable, c.error("results database: " + what)};
}

ExperimentRow read_experiment(Query& q) {
  ExperimentRow r;
  int i = 0;
  r.seq = q.col_i64(i++);
  r.id = q.col_text(i++);
  r.submission_id = q.col_opt_text(i++);
  r.fingerprint = q.col_text(i++);
  r.name = q.col_text(i++);
  r.config_json = q.col_text(i++);
  r.state = wire::parse_state(q.col_text(i++)).value_or(wire::ExperimentState::kFailed);
  r.phase = q.col_text(i++);
  r.batches_done = q.col_i64(i++);
  r.batches_total = q.col_i64(i++);
  r.phase_episodes_done = q.col_i64(i++);
  r.phase_episodes_total = q.col_i64(i++);
  r.policy_version = q.col_i64(i++);
  r.episodes_stored = q.col_i64(i++);
  r.rejected_samples = q.col_i64(i++);
  r.unordered_samples = q.col_i64(i++);
  r.attempts = q.col_i64(i++);
  r.max_attempts = q.col_i64(i++);
  r.learner_id = q.col_text(i++);
  r.error = q.col_text(i++);
  r.created_at = q.col_text(i++);
  r.started_at = q.col_opt_text(i++);
  r.finished_at = q.col_opt_text(i++);
  r.evaluation_stored = q.col_i64(i++) != 0;
  return r;
}

Result<std::optional<ExperimentRow>> experiment_on(ResultsDb::Conn& c, const std::string& id) {
  static const std::string sql = sql_with_columns("SELECT ", " FROM experiments WHERE id = ?;");
  auto q = c.query(sql);
  if (!q.ok()) return db_error(c, "prepare");
  q.text(1, id);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::optional<ExperimentRow>();
  if (rc != SQLITE_ROW) return db_error(c, "read experiment");
  return std::optional<ExperimentRow>(read_experiment(q));
}

Result<std::optional<ExperimentRow>> submission_on(ResultsDb::Conn& c, const std::string& sid) {
  static const std::string sql =
      sql_with_columns("SELECT ", " FROM experiments WHERE submission_id = ?;");
  auto q = c.query(sql);
  if (!q.ok()) return db_error(c, "prepare");
  q.text(1, sid);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::optional<ExperimentRow>();
  if (rc != SQLITE_ROW) return db_error(c, "read experiment");
  return std::optional<ExperimentRow>(read_experiment(q));
}

// One statement that changes rows; the number changed.
Result<int> change(ResultsDb::Conn& c, Query& q, const std::string& what) {
  if (!q.ok()) return db_error(c, "prepare " + what);
  if (q.step() != SQLITE_DONE) return db_error(c, what);
  return sqlite3_changes(c.db());
}

// One guarded UPDATE or DELETE: kDone when it changed the row, kWrongState when its WHERE (the
// state, learner or attempt it expects) refused the change.
Result<ChangeOutcome> guarded_change(ResultsDb::Conn& c, Query& q, const std::string& what) {
  auto n = change(c, q, what);
  if (!n) return n.error_value();
  return n.value() == 1 ? ChangeOutcome::kDone : ChangeOutcome::kWrongState;
}

// The same in a transaction that first tells an unknown id (kNotFound, a 404) from a change the
// experiment's state refuses (kWrongState, a 409).
Result<ChangeOutcome> change_known(ResultsDb::Conn& c, const std::string& id, Query& q,
                                   const std::string& what) {
  if (Status s = c.begin(); !s) return s.error_value();
  auto row = experiment_on(c, id);
  auto out = !row           ? Result<ChangeOutcome>(row.error_value())
             : !row.value() ? Result<ChangeOutcome>(ChangeOutcome::kNotFound)
                            : guarded_change(c, q, what);
  if (!out || out.value() == ChangeOutcome::kNotFound) {
    c.rollback();
    return out;
  }
  if (Status s = c.commit(); !s) return s.error_value();
  return out;
}

Status set_pragmas(ResultsDb::Conn& c, bool writer) {
  if (Status s = c.exec("PRAGMA foreign_keys=ON;"); !s) return s;
  if (writer) {
    if (Status s = c.exec("PRAGMA journal_mode=WAL;"); !s) return s;
    if (Status s = c.exec("PRAGMA synchronous=FULL;"); !s) return s;
  }
  return ok_status();
}

Result<std::unique_ptr<ResultsDb::Conn>> open_conn(const std::string& path, bool writer) {
  using R = Result<std::unique_ptr<ResultsDb::Conn>>;
  sqlite3* db = nullptr;
  const int flags = (writer ? SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE : SQLITE_OPEN_READONLY) |
                    SQLITE_OPEN_NOMUTEX;
  if (sqlite3_open_v2(path.c_str(), &db, flags, nullptr) != SQLITE_OK) {
    const std::string e =
        "cannot open results database " + path + ": " + (db ? sqlite3_errmsg(db) : "out of memory");
    sqlite3_close(db);
    return R::failure(e, ErrorKind::kUnavailable);
  }
  sqlite3_busy_timeout(db, 10000);
  auto c = std::make_unique<ResultsDb::Conn>(db);
  if (Status s = set_pragmas(*c, writer); !s)
    return R::failure(path + ": " + s.error(), ErrorKind::kUnavailable);
  return R(std::move(c));
}

// The schema version of the database (0: none yet).
Result<int> read_version(ResultsDb::Conn& c) {
  {
    auto q = c.query(
        "SELECT count(*) FROM sqlite_master WHERE type='table' AND "
        "name='schema_version';");
    if (!q.ok() || q.step() != SQLITE_ROW) return db_error(c, "read schema");
    if (q.col_i64(0) == 0) {
      auto any = c.query("SELECT count(*) FROM sqlite_master;");
      if (!any.ok() || any.step() != SQLITE_ROW) return db_error(c, "read schema");
      // A database of something else is not ours to write into.
      if (any.col_i64(0) != 0)
        return Result<int>::failure(
            "is not an activesense results database (it has tables but "
            "no schema_version)");
      return 0;
    }
  }
  auto q = c.query("SELECT max(version) FROM schema_version;");
  if (!q.ok() || q.step() != SQLITE_ROW) return db_error(c, "read schema_version");
  return static_cast<int>(q.col_i64(0));
}

}  // namespace

struct ResultsDb::ReaderLease {
  ResultsDb* db;
  Conn* conn;
  ReaderLease(ResultsDb* d, Conn* c) : db(d), conn(c) {}
  ReaderLease(const ReaderLease&) = delete;
  ReaderLease& operator=(const ReaderLease&) = delete;
  ~ReaderLease() {
    {
      std::lock_guard lock(db->readers_mutex_);
      db->free_readers_.push_back(conn);
    }
    db->reader_free_.notify_one();
  }
  Conn& operator*() { return *conn; }
};

ResultsDb::ReaderLease ResultsDb::reader() {
  std::unique_lock lock(readers_mutex_);
  reader_free_.wait(lock, [&] { return !free_readers_.empty(); });
  Conn* c = free_readers_.back();
  free_readers_.pop_back();
  return ReaderLease(this, c);
}

Result<std::unique_ptr<ResultsDb>> ResultsDb::open(const std::string& path, int readers) {
  using R = Result<std::unique_ptr<ResultsDb>>;
  std::unique_ptr<ResultsDb> db(new ResultsDb);
  auto w = open_conn(path, true);
  if (!w) return w.error_value();
  db->writer_ = std::move(w.value());
  Conn& c = *db->writer_;
  // The check and the migrations in one exclusive transaction: two APIs started on one file
  // cannot both migrate it.
  if (Status s = c.begin(); !s) return R::failure(path + ": " + s.error(), s.kind());
  auto version = read_version(c);
  if (!version) {
    c.rollback();
    return R::failure("results database " + path + " " + version.error(), version.kind());
  }
  if (version.value() > kSchemaVersion) {
    c.rollback();
    return R::failure("results database " + path + " has schema version " +
                      std::to_string(version.value()) + ", newer than this API's " +
                      std::to_string(kSchemaVersion) + "; run a newer activesense-api");
  }
  if (version.value() == 0)
    if (Status s = c.exec("CREATE TABLE schema_version (version INTEGER NOT NULL, "
                          "applied_at TEXT NOT NULL);");
        !s) {
      c.rollback();
      return R::failure(path + ": " + s.error(), s.kind());
    }
  for (int v = version.value(); v < kSchemaVersion; ++v) {
    Status s = c.exec(kMigrations[v]);
    if (s) {
      auto q = c.query("INSERT INTO schema_version (version, applied_at) VALUES (?, ?);");
      q.i64(1, v + 1).text(2, now_rfc3339());
      auto n = change(c, q, "record schema version");
      if (!n) s = error_status(n.error(), n.kind());
    }
    if (!s) {
      c.rollback();
      return R::failure(
          path + ": migration to schema " + std::to_string(v + 1) + " failed: " + s.error(),
          s.kind());
    }
  }
  // The page-token secret: made once, kept with the data it signs tokens for.
  {
    auto q = c.query("SELECT value FROM meta WHERE key = 'page_token_secret';");
    const int rc = q.ok() ? q.step() : SQLITE_ERROR;
    if (rc == SQLITE_ROW) {
      db->secret_ = q.col_text(0);
    } else if (rc == SQLITE_DONE) {
      db->secret_ = random_bytes(32);
      auto ins = c.query("INSERT INTO meta (key, value) VALUES ('page_token_secret', ?);");
      ins.blob(1, db->secret_);
      if (auto n = change(c, ins, "store secret"); !n) {
        c.rollback();
        return n.error_value(path + ": ");
      }
    } else {
      c.rollback();
      return db_error(c, "read meta");
    }
  }
  if (Status s = c.commit(); !s) return R::failure(path + ": " + s.error(), s.kind());
  for (int i = 0; i < std::max(1, readers); ++i) {
    auto r = open_conn(path, false);
    if (!r) return r.error_value();
    db->free_readers_.push_back(r.value().get());
    db->readers_.push_back(std::move(r.value()));
  }
  return R(std::move(db));
}

ResultsDb::~ResultsDb() = default;

Result<Submitted> ResultsDb::submit(const NewExperiment& e) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  if (Status s = c.begin(); !s) return s.error_value();
  const auto fail = [&](Error err) -> Result<Submitted> {
    c.rollback();
    return err;
  };
  if (e.submission_id) {
    auto existing = submission_on(c, *e.submission_id);
    if (!existing) return fail(existing.error_value());
    if (existing.value()) {
      c.rollback();
      const bool same = existing.value()->fingerprint == e.fingerprint;
      return Submitted{same ? SubmitOutcome::kSameSubmission : SubmitOutcome::kConflict,
                       std::move(*existing.value())};
    }
  }
  {
    auto q = c.query(
        "INSERT INTO experiments (id, submission_id, fingerprint, name, config_json, "
        "warm_start_json, state, batches_total, max_attempts, created_at) "
        "VALUES (?, ?, ?, ?, ?, ?, 'PENDING', ?, ?, ?);");
    q.text(1, e.id)
        .opt_text(2, e.submission_id)
        .text(3, e.fingerprint)
        .text(4, e.name)
        .text(5, e.config_json)
        .blob(6, e.warm_start_json)
        .i64(7, e.batches_total)
        .i64(8, e.max_attempts)
        .text(9, now_rfc3339());
    if (auto n = change(c, q, "insert experiment"); !n) return fail(n.error_value());
  }
  auto row = experiment_on(c, e.id);
  if (!row || !row.value()) return fail(Error{ErrorKind::kInternal, "inserted row not found"});
  if (Status s = c.commit(); !s) return s.error_value();
  return Submitted{SubmitOutcome::kCreated, std::move(*row.value())};
}

Result<std::optional<ExperimentRow>> ResultsDb::experiment(const std::string& id) {
  auto r = reader();
  return experiment_on(*r, id);
}

Result<std::vector<ExperimentRow>> ResultsDb::experiments(
    std::optional<wire::ExperimentState> state, std::int64_t after_seq, int limit) {
  static const std::string all =
      sql_with_columns("SELECT ", " FROM experiments WHERE seq > ? ORDER BY seq LIMIT ?;");
  static const std::string by_state = sql_with_columns(
      "SELECT ", " FROM experiments WHERE state = ? AND seq > ? ORDER BY seq LIMIT ?;");
  auto r = reader();
  auto q = (*r).query(state ? by_state : all);
  if (!q.ok()) return db_error(*r, "prepare");
  int i = 1;
  if (state) q.text(i++, std::string(wire::state_name(*state)));
  q.i64(i, after_seq);
  q.i64(i + 1, limit);
  std::vector<ExperimentRow> out;
  for (int rc; (rc = q.step()) != SQLITE_DONE;) {
    if (rc != SQLITE_ROW) return db_error(*r, "list experiments");
    out.push_back(read_experiment(q));
  }
  return out;
}

Result<std::vector<ExperimentRow>> ResultsDb::unfinished() {
  static const std::string sql = sql_with_columns(
      "SELECT ", " FROM experiments WHERE state IN ('PENDING', 'RUNNING') ORDER BY seq;");
  auto r = reader();
  auto q = (*r).query(sql);
  if (!q.ok()) return db_error(*r, "prepare");
  std::vector<ExperimentRow> out;
  for (int rc; (rc = q.step()) != SQLITE_DONE;) {
    if (rc != SQLITE_ROW) return db_error(*r, "list experiments");
    out.push_back(read_experiment(q));
  }
  return out;
}

Result<ChangeOutcome> ResultsDb::stop(const std::string& id) {
  std::lock_guard lock(writer_mutex_);
  auto q = writer_->query(
      "UPDATE experiments SET state = 'STOPPED', finished_at = ? WHERE id = ? AND "
      "state IN ('PENDING', 'RUNNING');");
  q.text(1, now_rfc3339()).text(2, id);
  return change_known(*writer_, id, q, "stop experiment");
}

Result<ChangeOutcome> ResultsDb::remove(const std::string& id) {
  std::lock_guard lock(writer_mutex_);
  auto q = writer_->query(
      "DELETE FROM experiments WHERE id = ? AND state IN ('SUCCEEDED', 'FAILED', 'STOPPED');");
  q.text(1, id);
  return change_known(*writer_, id, q, "delete experiment");
}

Result<std::map<std::string, std::int64_t>> ResultsDb::count_by_state() {
  auto r = reader();
  auto q = (*r).query("SELECT state, count(*) FROM experiments GROUP BY state;");
  if (!q.ok()) return db_error(*r, "prepare");
  std::map<std::string, std::int64_t> out;
  for (auto s : {wire::ExperimentState::kPending, wire::ExperimentState::kRunning,
                 wire::ExperimentState::kSucceeded, wire::ExperimentState::kFailed,
                 wire::ExperimentState::kStopped})
    out[std::string(wire::state_name(s))] = 0;
  for (int rc; (rc = q.step()) != SQLITE_DONE;) {
    if (rc != SQLITE_ROW) return db_error(*r, "count experiments");
    out[q.col_text(0)] = q.col_i64(1);
  }
  return out;
}

Result<std::vector<BatchRow>> ResultsDb::batches(const std::string& id, std::int64_t after_batch,
                                                 int limit) {
  auto r = reader();
  auto q = (*r).query(
      "SELECT batch, report_json, stored_at FROM batches WHERE experiment_id = ? AND batch > ? "
      "ORDER BY batch LIMIT ?;");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id).i64(2, after_batch).i64(3, limit);
  std::vector<BatchRow> out;
  for (int rc; (rc = q.step()) != SQLITE_DONE;) {
    if (rc != SQLITE_ROW) return db_error(*r, "list batches");
    out.push_back({q.col_i64(0), q.col_text(1), q.col_text(2)});
  }
  return out;
}

Result<std::vector<PolicyInfo>> ResultsDb::policies(const std::string& id) {
  auto r = reader();
  auto q = (*r).query(
      "SELECT version, sha256, length(bytes), stored_at FROM policies WHERE experiment_id = ? "
      "ORDER BY version;");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  std::vector<PolicyInfo> out;
  for (int rc; (rc = q.step()) != SQLITE_DONE;) {
    if (rc != SQLITE_ROW) return db_error(*r, "list policies");
    out.push_back({q.col_i64(0), q.col_text(1), q.col_i64(2), q.col_text(3)});
  }
  return out;
}

Result<std::optional<PolicyBytes>> ResultsDb::policy(const std::string& id,
                                                     std::optional<std::int64_t> version) {
  auto r = reader();
  auto q = version ? (*r).query(
                         "SELECT version, sha256, bytes FROM policies WHERE experiment_id "
                         "= ? AND version = ?;")
                   : (*r).query(
                         "SELECT version, sha256, bytes FROM policies WHERE experiment_id "
                         "= ? ORDER BY version DESC LIMIT 1;");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  if (version) q.i64(2, *version);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::optional<PolicyBytes>();
  if (rc != SQLITE_ROW) return db_error(*r, "read policy");
  return std::optional<PolicyBytes>(PolicyBytes{q.col_i64(0), q.col_text(1), q.col_text(2)});
}

Result<std::optional<std::string>> ResultsDb::evaluation(const std::string& id) {
  auto r = reader();
  auto q = (*r).query("SELECT results_json FROM evaluations WHERE experiment_id = ?;");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::optional<std::string>();
  if (rc != SQLITE_ROW) return db_error(*r, "read evaluation");
  return std::optional<std::string>(q.col_text(0));
}

Result<std::optional<std::string>> ResultsDb::final_warm_start(const std::string& id) {
  auto r = reader();
  auto q = (*r).query("SELECT bytes FROM warm_starts WHERE experiment_id = ?;");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::optional<std::string>();
  if (rc != SQLITE_ROW) return db_error(*r, "read warm start");
  return std::optional<std::string>(q.col_text(0));
}

Result<std::string> ResultsDb::initial_warm_start(const std::string& id) {
  auto r = reader();
  auto q = (*r).query("SELECT warm_start_json FROM experiments WHERE id = ?;");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::string();
  if (rc != SQLITE_ROW) return db_error(*r, "read warm start");
  return q.col_text(0);
}

Result<ChangeOutcome> ResultsDb::assign(const std::string& id, const std::string& learner_id,
                                        std::int64_t expected_attempts) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  auto q = c.query(
      "UPDATE experiments SET state = 'RUNNING', learner_id = ?, attempts = attempts + 1, "
      "started_at = coalesce(started_at, ?) WHERE id = ? AND attempts = ? AND "
      "state IN ('PENDING', 'RUNNING');");
  q.text(1, learner_id).text(2, now_rfc3339()).text(3, id).i64(4, expected_attempts);
  return guarded_change(c, q, "assign experiment");
}

Result<ChangeOutcome> ResultsDb::requeue(const std::string& id, std::int64_t expected_attempts) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  auto q = c.query(
      "UPDATE experiments SET state = 'PENDING', learner_id = '' WHERE id = ? AND attempts = ? "
      "AND state = 'RUNNING';");
  q.text(1, id).i64(2, expected_attempts);
  return guarded_change(c, q, "requeue experiment");
}

Result<ChangeOutcome> ResultsDb::fail(const std::string& id, const std::string& reason) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  auto q = c.query(
      "UPDATE experiments SET state = 'FAILED', error = ?, finished_at = ? WHERE id = ? AND "
      "state IN ('PENDING', 'RUNNING');");
  q.text(1, reason).text(2, now_rfc3339()).text(3, id);
  return guarded_change(c, q, "fail experiment");
}

Result<ChangeOutcome> ResultsDb::apply_status(const std::string& id, const std::string& learner_id,
                                              std::int64_t attempt, const StatusUpdate& u) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  const bool final_state = wire::is_final(u.state);
  // Only a RUNNING experiment of this learner and attempt takes a status; the final state only
  // with its reason and time. PENDING is no state a learner may report.
  auto q = c.query(
      "UPDATE experiments SET phase = ?, batches_done = max(batches_done, ?), "
      "phase_episodes_done = ?, phase_episodes_total = ?, policy_version = max(policy_version, "
      "?), episodes_stored = ?, rejected_samples = ?, unordered_samples = ?, "
      "state = CASE WHEN ? THEN ? ELSE state END, "
      "error = CASE WHEN ? THEN ? ELSE error END, "
      "finished_at = CASE WHEN ? THEN ? ELSE finished_at END "
      "WHERE id = ? AND learner_id = ? AND attempts = ? AND state = 'RUNNING';");
  const std::string now = now_rfc3339();
  q.text(1, u.phase)
      .i64(2, u.batches_done)
      .i64(3, u.phase_episodes_done)
      .i64(4, u.phase_episodes_total)
      .i64(5, u.policy_version)
      .i64(6, u.episodes_stored)
      .i64(7, u.rejected_samples)
      .i64(8, u.unordered_samples)
      .i64(9, final_state)
      .text(10, std::string(wire::state_name(u.state)))
      .i64(11, final_state)
      .text(12, u.error)
      .i64(13, final_state)
      .text(14, now)
      .text(15, id)
      .text(16, learner_id)
      .i64(17, attempt);
  if (u.state == wire::ExperimentState::kPending) return ChangeOutcome::kWrongState;
  return guarded_change(c, q, "apply status");
}

Result<bool> ResultsDb::store_batch(const std::string& id, std::int64_t batch,
                                    const std::string& report_json, const std::string& policy_json,
                                    std::int64_t policy_version,
                                    const std::string& warm_start_json) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  if (Status s = c.begin(); !s) return s.error_value();
  const auto fail = [&](Error e) -> Result<bool> {
    c.rollback();
    return e;
  };
  const std::string now = now_rfc3339();
  auto q = c.query(
      "INSERT OR IGNORE INTO batches (experiment_id, batch, report_json, stored_at) "
      "VALUES (?, ?, ?, ?);");
  q.text(1, id).i64(2, batch).text(3, report_json).text(4, now);
  auto n = change(c, q, "store batch");
  if (!n) return fail(n.error_value());
  if (!policy_json.empty()) {
    auto p = c.query(
        "INSERT OR IGNORE INTO policies (experiment_id, version, bytes, sha256, stored_at) "
        "VALUES (?, ?, ?, ?, ?);");
    p.text(1, id)
        .i64(2, policy_version)
        .blob(3, policy_json)
        .text(4, sha256_hex(policy_json))
        .text(5, now);
    if (auto m = change(c, p, "store policy"); !m) return fail(m.error_value());
  }
  if (!warm_start_json.empty()) {
    auto w = c.query(
        "INSERT OR IGNORE INTO warm_starts (experiment_id, bytes, sha256, stored_at) "
        "VALUES (?, ?, ?, ?);");
    w.text(1, id).blob(2, warm_start_json).text(3, sha256_hex(warm_start_json)).text(4, now);
    if (auto m = change(c, w, "store warm start"); !m) return fail(m.error_value());
  }
  if (Status s = c.commit(); !s) return s.error_value();
  return n.value() == 1;
}

Result<bool> ResultsDb::store_evaluation(const std::string& id, const std::string& results_json) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  auto q = c.query(
      "INSERT OR IGNORE INTO evaluations (experiment_id, results_json, stored_at) "
      "VALUES (?, ?, ?);");
  q.text(1, id).text(2, results_json).text(3, now_rfc3339());
  auto n = change(c, q, "store evaluation");
  if (!n) return n.error_value();
  return n.value() == 1;
}

Result<std::int64_t> ResultsDb::batches_stored(const std::string& id) {
  auto r = reader();
  // The first missing index: batches are 0, 1, ...; count those below their own index + 1.
  auto q = (*r).query(
      "SELECT coalesce(min(b.batch + 1), 0) FROM batches b WHERE b.experiment_id = ?1 AND NOT "
      "EXISTS (SELECT 1 FROM batches n WHERE n.experiment_id = ?1 AND n.batch = b.batch + 1);");
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  if (q.step() != SQLITE_ROW) return db_error(*r, "count batches");
  // Only a run starting at batch 0 counts.
  auto z = (*r).query("SELECT count(*) FROM batches WHERE experiment_id = ? AND batch = 0;");
  const std::int64_t first_gap = q.col_i64(0);
  if (!z.ok()) return db_error(*r, "prepare");
  z.text(1, id);
  if (z.step() != SQLITE_ROW) return db_error(*r, "count batches");
  return z.col_i64(0) == 0 ? 0 : first_gap;
}

Status ResultsDb::record_process(const ProcessRow& p) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  auto q = c.query(
      "INSERT INTO processes (process_id, role, sequence_number, episodes_done, first_seen, "
      "last_seen) VALUES (?1, ?2, ?3, ?4, ?5, ?5) ON CONFLICT (process_id) DO UPDATE SET role = "
      "?2, sequence_number = ?3, episodes_done = ?4, last_seen = ?5;");
  q.text(1, p.process_id)
      .text(2, p.role)
      .i64(3, p.sequence_number)
      .i64(4, p.episodes_done)
      .text(5, p.last_seen);
  auto n = change(c, q, "record process");
  if (!n) return n.error_value();
  return ok_status();
}

Result<std::vector<ProcessRow>> ResultsDb::processes() {
  auto r = reader();
  auto q = (*r).query(
      "SELECT process_id, role, sequence_number, episodes_done, first_seen, last_seen FROM "
      "processes ORDER BY process_id;");
  if (!q.ok()) return db_error(*r, "prepare");
  std::vector<ProcessRow> out;
  for (int rc; (rc = q.step()) != SQLITE_DONE;) {
    if (rc != SQLITE_ROW) return db_error(*r, "list processes");
    out.push_back(
        {q.col_text(0), q.col_text(1), q.col_i64(2), q.col_i64(3), q.col_text(4), q.col_text(5)});
  }
  return out;
}

namespace {

constexpr const char* kTokenColumns =
    "id, hash, scope, created_at, expires_at_s, revoked_at FROM tokens";

TokenRow read_token(Query& q) {
  TokenRow t;
  t.id = q.col_text(0);
  t.hash = q.col_text(1);
  t.scope = q.col_text(2);
  t.created_at = q.col_text(3);
  if (sqlite3_column_type(q.raw(), 4) != SQLITE_NULL) t.expires_at_s = q.col_i64(4);
  t.revoked_at = q.col_opt_text(5);
  return t;
}

}  // namespace

Result<bool> ResultsDb::add_token(const TokenRow& t) {
  std::lock_guard lock(writer_mutex_);
  auto q = writer_->query(
      "INSERT OR IGNORE INTO tokens (id, hash, scope, created_at, expires_at_s) "
      "VALUES (?, ?, ?, ?, ?);");
  q.text(1, t.id).blob(2, t.hash).text(3, t.scope).text(4, t.created_at);
  if (t.expires_at_s) q.i64(5, *t.expires_at_s);
  auto n = change(*writer_, q, "insert token");
  if (!n) return n.error_value();
  return n.value() == 1;
}

Result<std::optional<TokenRow>> ResultsDb::token(const std::string& id) {
  auto r = reader();
  static const std::string sql = std::string("SELECT ") + kTokenColumns + " WHERE id = ?;";
  auto q = (*r).query(sql);
  if (!q.ok()) return db_error(*r, "prepare");
  q.text(1, id);
  const int rc = q.step();
  if (rc == SQLITE_DONE) return std::optional<TokenRow>();
  if (rc != SQLITE_ROW) return db_error(*r, "read token");
  return std::optional<TokenRow>(read_token(q));
}

Result<std::vector<TokenRow>> ResultsDb::tokens() {
  auto r = reader();
  static const std::string sql =
      std::string("SELECT ") + kTokenColumns + " ORDER BY created_at, id;";
  auto q = (*r).query(sql);
  if (!q.ok()) return db_error(*r, "prepare");
  std::vector<TokenRow> out;
  for (;;) {
    const int rc = q.step();
    if (rc == SQLITE_DONE) return out;
    if (rc != SQLITE_ROW) return db_error(*r, "read tokens");
    out.push_back(read_token(q));
  }
}

Result<ChangeOutcome> ResultsDb::revoke_token(const std::string& id) {
  std::lock_guard lock(writer_mutex_);
  Conn& c = *writer_;
  if (Status s = c.begin(); !s) return s.error_value();
  bool known = false;
  {
    auto q = c.query("SELECT count(*) FROM tokens WHERE id = ?;");
    if (!q.ok()) {
      c.rollback();
      return db_error(c, "prepare");
    }
    q.text(1, id);
    if (q.step() != SQLITE_ROW) {
      c.rollback();
      return db_error(c, "read token");
    }
    known = q.col_i64(0) == 1;
  }
  if (!known) {
    c.rollback();
    return ChangeOutcome::kNotFound;
  }
  auto q = c.query("UPDATE tokens SET revoked_at = ? WHERE id = ? AND revoked_at IS NULL;");
  q.text(1, now_rfc3339()).text(2, id);
  auto out = guarded_change(c, q, "revoke token");
  if (!out) {
    c.rollback();
    return out;
  }
  if (Status s = c.commit(); !s) return s.error_value();
  return out;
}

}  // namespace activesense::api
