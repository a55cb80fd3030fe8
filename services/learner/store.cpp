// The learner's SQLite store; see store.hpp.
#include "store.hpp"

#include <memory>

#include "dds/messages.hpp"

namespace activesense::learner {
namespace {

constexpr int kSchemaVersion = 1;

constexpr const char* kSchema = R"(
CREATE TABLE IF NOT EXISTS experiments (
  id TEXT PRIMARY KEY, config_json TEXT NOT NULL, warm_start_json TEXT NOT NULL,
  state TEXT NOT NULL, error TEXT NOT NULL DEFAULT '', rejected INTEGER NOT NULL DEFAULT 0,
  created_at TEXT NOT NULL DEFAULT (datetime('now')));
CREATE TABLE IF NOT EXISTS episodes (
  experiment_id TEXT NOT NULL, episode_index INTEGER NOT NULL, policy_version INTEGER NOT NULL,
  worker_id TEXT NOT NULL, seed INTEGER NOT NULL, outcome INTEGER NOT NULL,
  miss_distance_cm REAL, total_return REAL NOT NULL, duration_s REAL NOT NULL,
  states BLOB NOT NULL, actions BLOB NOT NULL, rewards BLOB NOT NULL,
  PRIMARY KEY (experiment_id, episode_index));
CREATE TABLE IF NOT EXISTS batches (
  experiment_id TEXT NOT NULL, batch INTEGER NOT NULL, report_json TEXT NOT NULL,
  PRIMARY KEY (experiment_id, batch));
)";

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
  void blob(int i, const void* p, std::size_t n) {
    sqlite3_bind_blob(s, i, p, static_cast<int>(n), SQLITE_TRANSIENT);
  }
  std::string col_text(int i) {
    const auto* t = sqlite3_column_text(s, i);
    return t ? reinterpret_cast<const char*>(t) : "";
  }
};

std::string db_error(sqlite3* db, const std::string& what) {
  return what + ": " + sqlite3_errmsg(db);
}

}  // namespace

Result<std::unique_ptr<Store>> Store::open(const std::string& path) {
  using R = Result<std::unique_ptr<Store>>;
  std::unique_ptr<Store> st(new Store);
  if (sqlite3_open(path.c_str(), &st->db_) != SQLITE_OK)
    return R::failure(db_error(st->db_, "cannot open store " + path));
  sqlite3_busy_timeout(st->db_, 5000);
  // 16 KiB pages hold a whole episode (~4 KiB of states) without overflow chains; the page size
  // must be set before WAL mode fixes it. WAL with synchronous=NORMAL survives a killed process
  // (what a learner must survive); only a power loss may drop the last commits.
  for (const char* sql : {"PRAGMA page_size=16384;", "PRAGMA journal_mode=WAL;",
                          "PRAGMA synchronous=NORMAL;", kSchema})
    if (Status s = st->exec(sql); !s) return R::failure(s.error());
  Stmt v(st->db_, "PRAGMA user_version;");
  int version = 0;
  if (sqlite3_step(v.s) == SQLITE_ROW) version = sqlite3_column_int(v.s, 0);
  if (version > kSchemaVersion)
    return R::failure("store " + path + " has schema version " + std::to_string(version) +
                      ", newer than this learner's " + std::to_string(kSchemaVersion));
  if (version < kSchemaVersion)
    if (Status s =
            st->exec(("PRAGMA user_version=" + std::to_string(kSchemaVersion) + ";").c_str());
        !s)
      return R::failure(s.error());
  return R(std::move(st));
}

Store::~Store() {
  sqlite3_finalize(insert_episode_);
  sqlite3_close(db_);
}

Status Store::exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string m = err ? err : "unknown error";
    sqlite3_free(err);
    return error_status("store: " + m);
  }
  return ok_status();
}

Result<bool> Store::add_experiment(const StoredExperiment& e) {
  Stmt q(db_,
         "INSERT OR IGNORE INTO experiments (id, config_json, warm_start_json, state, error) "
         "VALUES (?, ?, ?, ?, ?);");
  q.text(1, e.id);
  q.text(2, e.config_json);
  q.text(3, e.warm_start_json);
  q.text(4, e.state);
  q.text(5, e.error);
  if (sqlite3_step(q.s) != SQLITE_DONE) return Result<bool>::failure(db_error(db_, "store"));
  return sqlite3_changes(db_) > 0;
}

Result<std::vector<StoredExperiment>> Store::experiments() {
  Stmt q(db_,
         "SELECT id, config_json, warm_start_json, state, error, rejected FROM experiments "
         "ORDER BY created_at, id;");
  std::vector<StoredExperiment> out;
  while (sqlite3_step(q.s) == SQLITE_ROW)
    out.push_back({q.col_text(0), q.col_text(1), q.col_text(2), q.col_text(3), q.col_text(4),
                   static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 5))});
  return out;
}

Status Store::set_state(const std::string& id, const std::string& state, const std::string& error) {
  Stmt q(db_, "UPDATE experiments SET state = ?, error = ? WHERE id = ?;");
  q.text(1, state);
  q.text(2, error);
  q.text(3, id);
  return sqlite3_step(q.s) == SQLITE_DONE ? ok_status() : error_status(db_error(db_, "store"));
}

Status Store::set_rejected(const std::string& id, std::uint64_t rejected) {
  Stmt q(db_, "UPDATE experiments SET rejected = ? WHERE id = ?;");
  q.i64(1, static_cast<std::int64_t>(rejected));
  q.text(2, id);
  return sqlite3_step(q.s) == SQLITE_DONE ? ok_status() : error_status(db_error(db_, "store"));
}

Result<bool> Store::add_episode(const activesense_msg_EpisodeResult& m) {
  if (insert_episode_ == nullptr &&
      sqlite3_prepare_v2(
          db_,
          "INSERT OR IGNORE INTO episodes (experiment_id, episode_index, "
          "policy_version, worker_id, seed, outcome, miss_distance_cm, total_return, "
          "duration_s, states, actions, rewards) "
          "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?);",
          -1, &insert_episode_, nullptr) != SQLITE_OK)
    return Result<bool>::failure(db_error(db_, "store"));
  sqlite3_stmt* q = insert_episode_;
  sqlite3_reset(q);
  sqlite3_bind_text(q, 1, m.experiment_id, -1, SQLITE_STATIC);
  sqlite3_bind_int64(q, 2, static_cast<std::int64_t>(m.episode_index));
  sqlite3_bind_int64(q, 3, m.policy_version);
  sqlite3_bind_text(q, 4, m.worker_id ? m.worker_id : "", -1, SQLITE_STATIC);
  sqlite3_bind_int64(q, 5, static_cast<std::int64_t>(m.seed));
  sqlite3_bind_int(q, 6, m.outcome);
  sqlite3_bind_double(q, 7, m.miss_distance_cm);  // SQLite keeps infinity as a REAL
  sqlite3_bind_double(q, 8, m.total_return);
  sqlite3_bind_double(q, 9, m.duration_s);
  sqlite3_bind_blob(q, 10, m.states._buffer, static_cast<int>(m.states._length * sizeof(double)),
                    SQLITE_STATIC);
  sqlite3_bind_blob(q, 11, m.actions._buffer, static_cast<int>(m.actions._length), SQLITE_STATIC);
  sqlite3_bind_blob(q, 12, m.rewards._buffer, static_cast<int>(m.rewards._length * sizeof(double)),
                    SQLITE_STATIC);
  const int rc = sqlite3_step(q);
  sqlite3_clear_bindings(q);
  if (rc != SQLITE_DONE) return Result<bool>::failure(db_error(db_, "store"));
  return sqlite3_changes(db_) > 0;
}

Result<std::vector<StoredEpisode>> Store::episodes(const std::string& experiment,
                                                   std::uint64_t first, std::uint64_t count) {
  Stmt q(db_,
         "SELECT episode_index, policy_version, worker_id, seed, outcome, miss_distance_cm, "
         "total_return, duration_s, states, actions, rewards FROM episodes WHERE experiment_id = ? "
         "AND episode_index >= ? AND episode_index < ? ORDER BY episode_index;");
  q.text(1, experiment);
  q.i64(2, static_cast<std::int64_t>(first));
  q.i64(3, static_cast<std::int64_t>(first + count));
  std::vector<StoredEpisode> out;
  int rc;
  while ((rc = sqlite3_step(q.s)) == SQLITE_ROW) {
    StoredEpisode se;
    se.index = static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 0));
    se.policy_version = sqlite3_column_int64(q.s, 1);
    se.worker_id = q.col_text(2);
    EpisodeResult& e = se.episode;
    e.seed = static_cast<std::uint64_t>(sqlite3_column_int64(q.s, 3));
    e.outcome = static_cast<Outcome>(sqlite3_column_int(q.s, 4));
    e.miss_distance_cm = sqlite3_column_double(q.s, 5);
    e.total_return = sqlite3_column_double(q.s, 6);
    e.duration_s = sqlite3_column_double(q.s, 7);
    const auto* s = static_cast<const double*>(sqlite3_column_blob(q.s, 8));
    const std::size_t ns = sqlite3_column_bytes(q.s, 8) / sizeof(double) / dds::kStateWidth;
    for (std::size_t t = 0; t < ns; ++t)
      e.states.push_back(dds::unflatten_state(s + t * dds::kStateWidth));
    const auto* a = static_cast<const std::uint8_t*>(sqlite3_column_blob(q.s, 9));
    for (int t = 0; t < sqlite3_column_bytes(q.s, 9); ++t) e.actions.push_back(action_at(a[t]));
    const auto* r = static_cast<const double*>(sqlite3_column_blob(q.s, 10));
    e.rewards.assign(r, r + sqlite3_column_bytes(q.s, 10) / sizeof(double));
    if (e.states.size() != e.actions.size() + 1 || e.rewards.size() != e.actions.size())
      return Result<std::vector<StoredEpisode>>::failure("store: episode " +
                                                         std::to_string(se.index) + " is corrupt");
    out.push_back(std::move(se));
  }
  if (rc != SQLITE_DONE) return Result<std::vector<StoredEpisode>>::failure(db_error(db_, "store"));
  return out;
}

Status Store::add_batch_report(const std::string& experiment, int batch, const std::string& json) {
  Stmt q(db_,
         "INSERT OR REPLACE INTO batches (experiment_id, batch, report_json) VALUES (?, ?, ?);");
  q.text(1, experiment);
  q.i64(2, batch);
  q.text(3, json);
  return sqlite3_step(q.s) == SQLITE_DONE ? ok_status() : error_status(db_error(db_, "store"));
}

}  // namespace activesense::learner
