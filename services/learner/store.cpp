// The learner's SQLite store; see store.hpp.
#include "store.hpp"

#include <fcntl.h>
#include <limits.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <limits>
#include <memory>

namespace activesense::learner {
namespace {

// 2: episode payloads in the payload file. 3: episode rows keyed by one integer (see kIndexBits).
// 4: experiment states as wire::ExperimentState names (RUNNING, SUCCEEDED, FAILED, ...).
// 5: claims (the learner id as claimed, attempt, released), each report's policy and warm start,
// and evaluations; a schema-4 store is migrated (kMigrateFrom4).
constexpr int kSchemaVersion = 5;

// An episode row's key is its experiment's number shifted left by kIndexBits plus its episode
// index: one integer B-tree, where a (TEXT experiment id, index) primary key kept a second index
// B-tree beside the table and cost ingest 1.4 us per episode instead of 0.8 (measured, one thread).
// Episode indices must stay below 2^40 and experiment numbers below 2^23.
constexpr int kIndexBits = 40;
constexpr std::uint64_t kMaxEpisodeIndex = (std::uint64_t{1} << kIndexBits) - 1;

// The view `episodes` shows the rows as readers (tests, sqlite3 users, reports) want them.
constexpr const char* kSchema = R"(
CREATE TABLE IF NOT EXISTS experiments (
  number INTEGER PRIMARY KEY, id TEXT NOT NULL UNIQUE,
  config_json TEXT NOT NULL, warm_start_json TEXT NOT NULL,
  state TEXT NOT NULL, error TEXT NOT NULL DEFAULT '', rejected INTEGER NOT NULL DEFAULT 0,
  created_at TEXT NOT NULL DEFAULT (datetime('now')),
  claim TEXT NOT NULL DEFAULT '*', attempt INTEGER NOT NULL DEFAULT 1,
  released INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS episode_rows (
  key INTEGER PRIMARY KEY, policy_version INTEGER NOT NULL,
  worker_id TEXT NOT NULL, seed INTEGER NOT NULL, outcome INTEGER NOT NULL,
  miss_distance_cm REAL, total_return REAL NOT NULL, duration_s REAL NOT NULL,
  payload_offset INTEGER NOT NULL, states_bytes INTEGER NOT NULL, actions_bytes INTEGER NOT NULL,
  rewards_bytes INTEGER NOT NULL);
CREATE VIEW IF NOT EXISTS episodes AS
  SELECT x.id AS experiment_id, r.key & 1099511627775 AS episode_index, r.policy_version,
         r.worker_id, r.seed, r.outcome, r.miss_distance_cm, r.total_return, r.duration_s,
         r.payload_offset, r.states_bytes, r.actions_bytes, r.rewards_bytes
  FROM episode_rows r JOIN experiments x ON x.number = r.key >> 40;
CREATE TABLE IF NOT EXISTS batches (
  experiment_id TEXT NOT NULL, batch INTEGER NOT NULL, report_json TEXT NOT NULL,
  policy_json TEXT NOT NULL DEFAULT '', warm_start_json TEXT NOT NULL DEFAULT '',
  PRIMARY KEY (experiment_id, batch));
CREATE TABLE IF NOT EXISTS evaluations (
  experiment_id TEXT NOT NULL PRIMARY KEY, results_json TEXT NOT NULL);
)";
// Schema 4 to 5 in one transaction: the new columns with their defaults (an old experiment is a
// direct-mode claim, attempt 1; an old report has no policy, so it is never republished).
constexpr const char* kMigrateFrom4 = R"(
BEGIN;
ALTER TABLE experiments ADD COLUMN claim TEXT NOT NULL DEFAULT '*';
ALTER TABLE experiments ADD COLUMN attempt INTEGER NOT NULL DEFAULT 1;
ALTER TABLE experiments ADD COLUMN released INTEGER NOT NULL DEFAULT 0;
ALTER TABLE batches ADD COLUMN policy_json TEXT NOT NULL DEFAULT '';
ALTER TABLE batches ADD COLUMN warm_start_json TEXT NOT NULL DEFAULT '';
PRAGMA user_version=5;
COMMIT;
)";
static_assert(kMaxEpisodeIndex == 1099511627775ULL, "the view's mask");

// A prepared statement, finalised when dropped.
struct Stmt {
  sqlite3_stmt* s = nullptr;
  Stmt(sqlite3* db, const char* sql) { sqlite3_prepare_v2(db, sql, -1, &s, nullptr); }
  ~Stmt() { sqlite3_finalize(s); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  void text(int i, const std::string& v) {
    sqlite3_bind_text(s, i, v.c_str(), -1, SQLITE_TRANSIENT);
  }
  void i64(int i, std::int64_t v) { sqlite3_bind_int64(s, i, v); }
  void real(int i, double v) { sqlite3_bind_double(s, i, v); }
  std::string col_text(int i) {
    const auto* t = sqlite3_column_text(s, i);
    return t ? reinterpret_cast<const char*>(t) : "";
  }
};

std::int64_t episode_key(std::int64_t experiment_number, std::uint64_t index) {
  return static_cast<std::int64_t>((static_cast<std::uint64_t>(experiment_number) << kIndexBits) |
                                   index);
}

std::string db_error(sqlite3* db, const std::string& what) {
  return what + ": " + sqlite3_errmsg(db);
}

}  // namespace

Result<std::unique_ptr<Store>> Store::open(const std::string& path, double checkpoint_interval_s) {
  using R = Result<std::unique_ptr<Store>>;
  std::unique_ptr<Store> st(new Store);
  // NOMUTEX: the writing connection is the main thread's alone (the checkpointer has its own), so
  // SQLite's per-call locking is pure cost on the ingest path.
  if (sqlite3_open_v2(path.c_str(), &st->db_,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                      nullptr) != SQLITE_OK)
    return R::failure(db_error(st->db_, "cannot open store " + path));
  sqlite3_busy_timeout(st->db_, 5000);
  // 16 KiB pages hold a whole episode (~4 KiB of states) without overflow chains; the page size
  // must be set before WAL mode fixes it. WAL with synchronous=NORMAL survives a killed process
  // (what a learner must survive); only a power loss may drop the last commits.
  //
  // Checkpoints (copying the WAL into the database, with the two fsyncs that make that safe) run
  // on a thread of their own, so the writer never waits for the disk while episodes arrive: with
  // SQLite's automatic checkpoint on the writing connection, those fsyncs halved ingest.
  for (const char* sql : {"PRAGMA page_size=16384;", "PRAGMA journal_mode=WAL;",
                          "PRAGMA synchronous=NORMAL;", "PRAGMA wal_autocheckpoint=0;"})
    if (Status s = st->exec(sql); !s) return R::failure(s.error());
  // The version is checked before the schema is applied: an older store's tables are not
  // touched.
  int version = 0;
  {
    Stmt v(st->db_, "PRAGMA user_version;");
    if (sqlite3_step(v.s) == SQLITE_ROW) version = sqlite3_column_int(v.s, 0);
  }
  if (version > kSchemaVersion)
    return R::failure("store " + path + " has schema version " + std::to_string(version) +
                      ", newer than this learner's " + std::to_string(kSchemaVersion));
  if (version != 0 && version < 4)
    return R::failure("store " + path + " has schema version " + std::to_string(version) +
                      ", written by an older learner; start this one with a new state directory");
  if (version == 4) {
    if (Status s = st->exec(kMigrateFrom4); !s) {
      (void)st->exec("ROLLBACK;");
      return R::failure("store " + path + ": cannot migrate schema 4 to 5: " + s.error());
    }
    version = kSchemaVersion;
  }
  if (Status s = st->exec(kSchema); !s) return R::failure(s.error());
  if (version == 0)
    if (Status s =
            st->exec(("PRAGMA user_version=" + std::to_string(kSchemaVersion) + ";").c_str());
        !s)
      return R::failure(s.error());
  st->payload_path_ = path + "-payload";
  st->payload_fd_ = ::open(st->payload_path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (st->payload_fd_ < 0)
    return R::failure("cannot open " + st->payload_path_ + ": " + std::strerror(errno));
  struct stat info {};
  if (fstat(st->payload_fd_, &info) != 0)
    return R::failure("cannot stat " + st->payload_path_ + ": " + std::strerror(errno));
  st->payload_end_ = static_cast<std::uint64_t>(info.st_size);
  // Payload bytes are written before the rows that point at them are committed, so after a
  // killed process every row has its bytes (a tail of unreferenced bytes is harmless). Only a
  // power loss can leave a committed row past the end of the file: such rows are dropped here,
  // and their episodes are simply run again.
  {
    Stmt drop(st->db_,
              "DELETE FROM episode_rows WHERE payload_offset + states_bytes + actions_bytes + "
              "rewards_bytes > ?;");
    drop.i64(1, static_cast<std::int64_t>(st->payload_end_));
    if (sqlite3_step(drop.s) != SQLITE_DONE) return R::failure(db_error(st->db_, "store"));
    st->dropped_at_open_ = static_cast<std::uint64_t>(sqlite3_changes(st->db_));
  }
  sqlite3* checkpoint_db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &checkpoint_db, SQLITE_OPEN_READWRITE, nullptr) != SQLITE_OK) {
    const std::string e = db_error(checkpoint_db, "cannot open store " + path + " to checkpoint");
    sqlite3_close(checkpoint_db);
    return R::failure(e);
  }
  sqlite3_busy_timeout(checkpoint_db, 5000);
  Store* raw = st.get();
  st->checkpointer_ = std::thread([raw, checkpoint_db, checkpoint_interval_s] {
    raw->checkpoint_loop(checkpoint_db, checkpoint_interval_s);
  });
  return R(std::move(st));
}

void Store::checkpoint_loop(sqlite3* db, double interval_s) {
  const auto interval = std::chrono::duration<double>(interval_s);
  std::unique_lock lock(checkpoint_mutex_);
  for (;;) {
    const bool closing = checkpoint_wake_.wait_for(lock, interval, [&] { return closing_; });
    lock.unlock();
    // Payload bytes reach the disk before any row that points at them can be checkpointed.
    fdatasync(payload_fd_);
    // PASSIVE never blocks the writer; a busy or partial checkpoint is simply retried next time.
    sqlite3_wal_checkpoint_v2(db, nullptr,
                              closing ? SQLITE_CHECKPOINT_TRUNCATE : SQLITE_CHECKPOINT_PASSIVE,
                              nullptr, nullptr);
    lock.lock();
    if (closing) break;
  }
  sqlite3_close(db);
}

Store::~Store() {
  if (checkpointer_.joinable()) {
    {
      std::lock_guard lock(checkpoint_mutex_);
      closing_ = true;
    }
    checkpoint_wake_.notify_one();
    checkpointer_.join();
  }
  sqlite3_finalize(insert_episode_);
  sqlite3_close(db_);
  if (payload_fd_ >= 0) ::close(payload_fd_);
}

Status Store::write_payload() {
  // pwritev in pieces of at most IOV_MAX vectors, resuming after short writes.
  std::size_t first = 0, written = 0;
  while (first < pending_.size()) {
    const int count = static_cast<int>(std::min<std::size_t>(pending_.size() - first, IOV_MAX));
    const ssize_t n = ::pwritev(payload_fd_, pending_.data() + first, count,
                                static_cast<off_t>(payload_end_ + written));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      // The rows of this transaction must not be committed without their bytes.
      const std::string e = n == 0 ? "nothing written" : std::strerror(errno);
      const Status rolled_back = rollback();
      return error_status("store: cannot write " + payload_path_ + ": " + e +
                              (rolled_back ? "; the transaction was rolled back"
                                           : "; the rollback failed too: " + rolled_back.error()),
                          ErrorKind::kUnavailable);
    }
    written += static_cast<std::size_t>(n);
    for (std::size_t left = static_cast<std::size_t>(n); left > 0;) {
      iovec& v = pending_[first];
      if (left >= v.iov_len) {
        left -= v.iov_len;
        ++first;
      } else {
        v.iov_base = static_cast<char*>(v.iov_base) + left;
        v.iov_len -= left;
        left = 0;
      }
    }
  }
  payload_end_ += written;
  drop_pending();
  return ok_status();
}

void Store::drop_pending() {
  pending_.clear();
  copies_.clear();
  pending_bytes_ = 0;
}

Status Store::begin() {
  drop_pending();
  payload_at_begin_ = payload_end_;
  return exec("BEGIN;");
}

Status Store::commit() {
  if (Status s = write_payload(); !s) return s;
  if (Status s = exec("COMMIT;"); !s) {
    const Status rolled_back = rollback();
    return error_status(
        s.error() + (rolled_back ? "; the transaction was rolled back"
                                 : "; the rollback failed too: " + rolled_back.error()),
        ErrorKind::kUnavailable);
  }
  return ok_status();
}

bool Store::in_transaction() const { return sqlite3_get_autocommit(db_) == 0; }

Status Store::rollback() {
  drop_pending();
  std::string failed;
  // SQLite may have rolled back on its own already (an I/O error or a full disk does).
  if (in_transaction())
    if (Status s = exec("ROLLBACK;"); !s) failed = s.error();
  // Bytes written for rows that are gone: cut off, so the file holds only committed episodes.
  if (payload_end_ != payload_at_begin_) {
    if (::ftruncate(payload_fd_, static_cast<off_t>(payload_at_begin_)) != 0 &&
        errno != EINVAL)  // a file that cannot be cut (a device) keeps harmless bytes
      failed += (failed.empty() ? "" : "; ") + std::string("cannot cut ") + payload_path_ +
                " back: " + std::strerror(errno);
    payload_end_ = payload_at_begin_;
  }
  return failed.empty() ? ok_status() : error_status("store: " + failed, ErrorKind::kUnavailable);
}

Status Store::exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string m = err ? err : "unknown error";
    sqlite3_free(err);
    return error_status("store: " + m, ErrorKind::kUnavailable);
  }
  return ok_status();
}

Result<bool> Store::add_experiment(const StoredExperiment& e) {
  Stmt q(db_,
         "INSERT OR IGNORE INTO experiments (id, config_json, warm_start_json, state, error, "
         "claim, attempt, released) VALUES (?, ?, ?, ?, ?, ?, ?, ?);");
  q.text(1, e.id.str());
  q.text(2, e.config_json);
  q.text(3, e.warm_start_json);
  q.text(4, std::string(wire::state_name(e.state)));
  q.text(5, e.error);
  q.text(6, e.claim);
  q.i64(7, e.attempt);
  q.i64(8, e.released ? 1 : 0);
  if (sqlite3_step(q.s) != SQLITE_DONE)
    return Result<bool>::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  return sqlite3_changes(db_) > 0;
}

namespace {

// One row of `experiments` (kExperimentColumns): an id, a state or a claim the learner could not
// have written is an error, never a path or a guess.
#define ACTIVESENSE_EXPERIMENT_COLUMNS \
  "id, config_json, warm_start_json, state, error, rejected, claim, attempt, released"

Result<StoredExperiment> experiment_row(Stmt& q) {
  using R = Result<StoredExperiment>;
  auto id = wire::ExperimentId::parse(q.col_text(0), "stored experiment id");
  if (!id) return R::failure("store: " + id.error(), ErrorKind::kInternal);
  const std::string state_text = q.col_text(3);
  const auto state = wire::parse_state(state_text);
  if (!state)
    return R::failure(
        "store: experiment '" + id->str() + "' has the unknown state '" + state_text + "'",
        ErrorKind::kInternal);
  const std::string claim = q.col_text(6);
  const auto attempt = sqlite3_column_int64(q.s, 7);
  if (!wire::check_assigned_learner(claim) || claim.empty() || attempt < 1 ||
      attempt > std::numeric_limits<std::int32_t>::max())
    return R::failure("store: experiment '" + id->str() + "' has the impossible claim '" + claim +
                          "', attempt " + std::to_string(attempt),
                      ErrorKind::kInternal);
  return StoredExperiment{id.value(),
                          q.col_text(1),
                          q.col_text(2),
                          state.value(),
                          q.col_text(4),
                          static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 5)),
                          static_cast<std::int32_t>(attempt),
                          claim,
                          sqlite3_column_int64(q.s, 8) != 0};
}

}  // namespace

Result<std::vector<StoredExperiment>> Store::experiments() {
  using R = Result<std::vector<StoredExperiment>>;
  Stmt q(db_,
         "SELECT " ACTIVESENSE_EXPERIMENT_COLUMNS " FROM experiments ORDER BY created_at, id;");
  std::vector<StoredExperiment> out;
  int rc;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW) {
    auto e = experiment_row(q);
    if (!e) return e.error_value();
    out.push_back(std::move(e.value()));
  }
  if (rc != SQLITE_DONE) return R::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  return out;
}

Result<std::optional<StoredExperiment>> Store::experiment(const wire::ExperimentId& id) {
  using R = Result<std::optional<StoredExperiment>>;
  Stmt q(db_, "SELECT " ACTIVESENSE_EXPERIMENT_COLUMNS " FROM experiments WHERE id = ?;");
  q.text(1, id.str());
  const int rc = sqlite3_step(q.s);
  if (rc == SQLITE_DONE) return std::optional<StoredExperiment>();
  if (rc != SQLITE_ROW) return R::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  auto e = experiment_row(q);
  if (!e) return e.error_value();
  return std::optional<StoredExperiment>(std::move(e.value()));
}

Status Store::set_state(const wire::ExperimentId& id, wire::ExperimentState state,
                        const std::string& error) {
  Stmt q(db_, "UPDATE experiments SET state = ?, error = ? WHERE id = ?;");
  q.text(1, std::string(wire::state_name(state)));
  q.text(2, error);
  q.text(3, id.str());
  return sqlite3_step(q.s) == SQLITE_DONE
             ? ok_status()
             : error_status(db_error(db_, "store"), ErrorKind::kUnavailable);
}

Status Store::set_claim(const wire::ExperimentId& id, const std::string& claim,
                        std::int32_t attempt, bool released) {
  Stmt q(db_, "UPDATE experiments SET claim = ?, attempt = ?, released = ? WHERE id = ?;");
  q.text(1, claim);
  q.i64(2, attempt);
  q.i64(3, released ? 1 : 0);
  q.text(4, id.str());
  return sqlite3_step(q.s) == SQLITE_DONE
             ? ok_status()
             : error_status(db_error(db_, "store"), ErrorKind::kUnavailable);
}

Status Store::set_rejected(const wire::ExperimentId& id, std::uint64_t rejected) {
  Stmt q(db_, "UPDATE experiments SET rejected = ? WHERE id = ?;");
  q.i64(1, static_cast<std::int64_t>(rejected));
  q.text(2, id.str());
  return sqlite3_step(q.s) == SQLITE_DONE
             ? ok_status()
             : error_status(db_error(db_, "store"), ErrorKind::kUnavailable);
}

Result<std::int64_t> Store::experiment_number(std::string_view id) {
  using R = Result<std::int64_t>;
  if (auto it = numbers_.find(id); it != numbers_.end()) return it->second;
  Stmt q(db_, "SELECT number FROM experiments WHERE id = ?;");
  sqlite3_bind_text(q.s, 1, id.data(), static_cast<int>(id.size()), SQLITE_TRANSIENT);
  if (sqlite3_step(q.s) != SQLITE_ROW)
    return R::failure("store: no experiment '" + std::string(id) + "' to store episodes of");
  const std::int64_t n = sqlite3_column_int64(q.s, 0);
  if (n <= 0 || n >= (std::int64_t{1} << (63 - kIndexBits)))
    return R::failure("store: experiment number " + std::to_string(n) + " is out of range");
  numbers_.emplace(std::string(id), n);
  return n;
}

Result<bool> Store::add_episode(const wire::EpisodeView& m) { return add(m, true); }
Result<bool> Store::add_episode_in_place(const wire::EpisodeView& m) { return add(m, false); }

Result<bool> Store::add(const wire::EpisodeView& v, bool copy) {
  const wire::EpisodeFacts& m = v.facts;
  // Outside a transaction, one of its own: the bytes are written before the row commits.
  if (sqlite3_get_autocommit(db_) != 0) {
    if (Status s = begin(); !s) return s.error_value();
    auto added = add(v, copy);
    if (!added) {
      if (Status r = rollback(); !r)
        return Result<bool>::failure(added.error() + "; the rollback failed too: " + r.error(),
                                     ErrorKind::kUnavailable);
      return added;
    }
    if (Status s = commit(); !s) return s.error_value();
    return added;
  }
  if (m.episode_index > kMaxEpisodeIndex)
    return Result<bool>::failure("store: episode index " + std::to_string(m.episode_index) +
                                 " is beyond the store's 2^40");
  auto number = experiment_number(m.experiment_id);
  if (!number) return Result<bool>::failure(number.error());
  if (insert_episode_ == nullptr &&
      sqlite3_prepare_v2(db_,
                         "INSERT OR IGNORE INTO episode_rows (key, policy_version, worker_id, "
                         "seed, outcome, miss_distance_cm, total_return, duration_s, "
                         "payload_offset, states_bytes, actions_bytes, rewards_bytes) "
                         "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?);",
                         -1, &insert_episode_, nullptr) != SQLITE_OK)
    return Result<bool>::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  const std::size_t states_bytes = v.states.size_bytes();
  const std::size_t actions_bytes = v.actions.size_bytes();
  const std::size_t rewards_bytes = v.rewards.size_bytes();
  const std::size_t before = pending_.size(), before_bytes = pending_bytes_;
  const std::size_t bytes = states_bytes + actions_bytes + rewards_bytes;
  if (copy) {
    copies_.push_back(std::make_unique<char[]>(bytes));
    char* c = copies_.back().get();
    std::memcpy(c, v.states.data(), states_bytes);
    std::memcpy(c + states_bytes, v.actions.data(), actions_bytes);
    std::memcpy(c + states_bytes + actions_bytes, v.rewards.data(), rewards_bytes);
    pending_.push_back({c, bytes});
  } else {
    // iovec's base is not const; writev only reads it.
    pending_.push_back({const_cast<double*>(v.states.data()), states_bytes});
    pending_.push_back({const_cast<std::uint8_t*>(v.actions.data()), actions_bytes});
    pending_.push_back({const_cast<double*>(v.rewards.data()), rewards_bytes});
  }
  pending_bytes_ += bytes;
  const auto unpend = [&] {
    pending_.resize(before);
    pending_bytes_ = before_bytes;
    if (copy) copies_.pop_back();
  };
  const std::uint64_t offset = payload_end_ + before_bytes;
  sqlite3_stmt* q = insert_episode_;
  sqlite3_reset(q);
  sqlite3_bind_int64(q, 1, episode_key(number.value(), m.episode_index));
  sqlite3_bind_int64(q, 2, m.policy_version);
  sqlite3_bind_text(q, 3, m.worker_id.data(), static_cast<int>(m.worker_id.size()), SQLITE_STATIC);
  sqlite3_bind_int64(q, 4, static_cast<std::int64_t>(m.seed));
  sqlite3_bind_int(q, 5, m.outcome);
  sqlite3_bind_double(q, 6, m.miss_distance_cm);  // SQLite keeps infinity as a REAL
  sqlite3_bind_double(q, 7, m.total_return);
  sqlite3_bind_double(q, 8, m.duration_s);
  sqlite3_bind_int64(q, 9, static_cast<std::int64_t>(offset));
  sqlite3_bind_int64(q, 10, static_cast<std::int64_t>(states_bytes));
  sqlite3_bind_int64(q, 11, static_cast<std::int64_t>(actions_bytes));
  sqlite3_bind_int64(q, 12, static_cast<std::int64_t>(rewards_bytes));
  const int rc = sqlite3_step(q);
  sqlite3_clear_bindings(q);
  if (rc != SQLITE_DONE) {
    unpend();
    return Result<bool>::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  }
  const bool added = sqlite3_changes(db_) > 0;
  if (!added) unpend();  // a duplicate keeps no bytes
  return added;
}

Result<std::vector<StoredEpisode>> Store::episodes(const wire::ExperimentId& experiment,
                                                   std::uint64_t first, std::uint64_t count) {
  std::vector<StoredEpisode> out;
  auto number = experiment_number(experiment.str());
  if (!number || first > kMaxEpisodeIndex) return out;  // nothing stored under it
  const std::uint64_t end = first + std::min(count, kMaxEpisodeIndex + 1 - first);
  Stmt q(db_,
         "SELECT key, policy_version, worker_id, seed, outcome, miss_distance_cm, "
         "total_return, duration_s, payload_offset, states_bytes, actions_bytes, rewards_bytes "
         "FROM episode_rows WHERE key >= ? AND key < ? ORDER BY key;");
  q.i64(1, episode_key(number.value(), first));
  q.i64(2, episode_key(number.value(), 0) + static_cast<std::int64_t>(end));
  std::vector<char> bytes;
  int rc;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW) {
    StoredEpisode se;
    se.index = static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 0)) & kMaxEpisodeIndex;
    se.policy_version = sqlite3_column_int64(q.s, 1);
    se.worker_id = q.col_text(2);
    EpisodeResult& e = se.episode;
    e.seed = static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 3));
    e.outcome = static_cast<Outcome>(sqlite3_column_int(q.s, 4));
    e.miss_distance_cm = sqlite3_column_double(q.s, 5);
    e.total_return = sqlite3_column_double(q.s, 6);
    e.duration_s = sqlite3_column_double(q.s, 7);
    const auto offset = static_cast<off_t>(sqlite3_column_int64(q.s, 8));
    const auto states_bytes = static_cast<std::size_t>(sqlite3_column_int64(q.s, 9));
    const auto actions_bytes = static_cast<std::size_t>(sqlite3_column_int64(q.s, 10));
    const auto rewards_bytes = static_cast<std::size_t>(sqlite3_column_int64(q.s, 11));
    bytes.resize(states_bytes + actions_bytes + rewards_bytes);
    if (::pread(payload_fd_, bytes.data(), bytes.size(), offset) !=
        static_cast<ssize_t>(bytes.size()))
      return Result<std::vector<StoredEpisode>>::failure(
          "store: cannot read episode " + std::to_string(se.index) + " from " + payload_path_,
          ErrorKind::kUnavailable);
    const std::size_t ns = states_bytes / sizeof(double) / wire::kStateWidth;
    for (std::size_t t = 0; t < ns; ++t) {
      double flat[wire::kStateWidth];
      std::memcpy(flat, bytes.data() + t * sizeof flat, sizeof flat);
      e.states.push_back(wire::unflatten_state(flat));
    }
    for (std::size_t t = 0; t < actions_bytes; ++t)
      e.actions.push_back(action_at(static_cast<std::uint8_t>(bytes[states_bytes + t])));
    e.rewards.resize(rewards_bytes / sizeof(double));
    std::memcpy(e.rewards.data(), bytes.data() + states_bytes + actions_bytes, rewards_bytes);
    if (e.states.size() != e.actions.size() + 1 || e.rewards.size() != e.actions.size())
      return Result<std::vector<StoredEpisode>>::failure("store: episode " +
                                                         std::to_string(se.index) + " is corrupt");
    out.push_back(std::move(se));
  }
  if (rc != SQLITE_DONE)
    return Result<std::vector<StoredEpisode>>::failure(db_error(db_, "store"),
                                                       ErrorKind::kUnavailable);
  return out;
}

Result<std::vector<StoredIndex>> Store::stored_indices(const wire::ExperimentId& experiment,
                                                       std::uint64_t first, std::uint64_t count) {
  using R = Result<std::vector<StoredIndex>>;
  std::vector<StoredIndex> out;
  auto number = experiment_number(experiment.str());
  if (!number || first > kMaxEpisodeIndex) return out;
  const std::uint64_t end = first + std::min(count, kMaxEpisodeIndex + 1 - first);
  Stmt q(db_,
         "SELECT key, policy_version FROM episode_rows WHERE key >= ? AND key < ? ORDER BY key;");
  q.i64(1, episode_key(number.value(), first));
  q.i64(2, episode_key(number.value(), 0) + static_cast<std::int64_t>(end));
  int rc;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW)
    out.push_back({static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 0)) & kMaxEpisodeIndex,
                   sqlite3_column_int64(q.s, 1)});
  if (rc != SQLITE_DONE) return R::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  return out;
}

Status Store::add_batch_report(const wire::ExperimentId& experiment, const StoredReport& r) {
  Stmt q(db_,
         "INSERT OR REPLACE INTO batches (experiment_id, batch, report_json, policy_json, "
         "warm_start_json) VALUES (?, ?, ?, ?, ?);");
  q.text(1, experiment.str());
  q.i64(2, r.batch);
  q.text(3, r.report_json);
  q.text(4, r.policy_json);
  q.text(5, r.warm_start_json);
  return sqlite3_step(q.s) == SQLITE_DONE
             ? ok_status()
             : error_status(db_error(db_, "store"), ErrorKind::kUnavailable);
}

Result<std::vector<StoredReport>> Store::batch_reports(const wire::ExperimentId& experiment,
                                                       int from_batch) {
  using R = Result<std::vector<StoredReport>>;
  Stmt q(db_,
         "SELECT batch, report_json, policy_json, warm_start_json FROM batches "
         "WHERE experiment_id = ? AND batch >= ? ORDER BY batch;");
  q.text(1, experiment.str());
  q.i64(2, from_batch);
  std::vector<StoredReport> out;
  int rc;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW)
    out.push_back({static_cast<int>(sqlite3_column_int64(q.s, 0)), q.col_text(1), q.col_text(2),
                   q.col_text(3)});
  if (rc != SQLITE_DONE) return R::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  return out;
}

Result<int> Store::report_count(const wire::ExperimentId& experiment) {
  Stmt q(db_, "SELECT count(*) FROM batches WHERE experiment_id = ?;");
  q.text(1, experiment.str());
  if (sqlite3_step(q.s) != SQLITE_ROW)
    return Result<int>::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  return static_cast<int>(sqlite3_column_int64(q.s, 0));
}

Status Store::add_evaluation(const wire::ExperimentId& experiment,
                             const std::string& results_json) {
  Stmt q(db_, "INSERT OR REPLACE INTO evaluations (experiment_id, results_json) VALUES (?, ?);");
  q.text(1, experiment.str());
  q.text(2, results_json);
  return sqlite3_step(q.s) == SQLITE_DONE
             ? ok_status()
             : error_status(db_error(db_, "store"), ErrorKind::kUnavailable);
}

Result<std::optional<std::string>> Store::evaluation(const wire::ExperimentId& experiment) {
  using R = Result<std::optional<std::string>>;
  Stmt q(db_, "SELECT results_json FROM evaluations WHERE experiment_id = ?;");
  q.text(1, experiment.str());
  const int rc = sqlite3_step(q.s);
  if (rc == SQLITE_DONE) return std::optional<std::string>();
  if (rc != SQLITE_ROW) return R::failure(db_error(db_, "store"), ErrorKind::kUnavailable);
  return std::optional<std::string>(q.col_text(0));
}

}  // namespace activesense::learner
