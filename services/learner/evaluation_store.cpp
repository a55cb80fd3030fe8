// The evaluation phases' store; see evaluation_store.hpp.
#include "evaluation_store.hpp"

namespace activesense::learner {
namespace {

constexpr int kSchemaVersion = 1;

constexpr const char* kSchema = R"(
CREATE TABLE IF NOT EXISTS evaluation_episodes (
  experiment_id TEXT NOT NULL, task INTEGER NOT NULL, episode_index INTEGER NOT NULL,
  worker_id TEXT NOT NULL, seed INTEGER NOT NULL, outcome INTEGER NOT NULL,
  miss_distance_cm REAL NOT NULL, total_return REAL NOT NULL, duration_s REAL NOT NULL,
  PRIMARY KEY (experiment_id, task, episode_index)) WITHOUT ROWID;
)";

// A prepared statement, finalised when dropped.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    ok_ = sqlite3_prepare_v2(db, sql, -1, &s_, nullptr) == SQLITE_OK;
  }
  ~Statement() { sqlite3_finalize(s_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Status prepared(const char* what) const {
    return ok_ ? ok_status()
               : error_status(std::string(what) + ": " + sqlite3_errmsg(db_),
                              ErrorKind::kUnavailable);
  }
  sqlite3_stmt* get() const { return s_; }

 private:
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
  bool ok_ = false;
};

Status db_failure(sqlite3* db, const std::string& what) {
  return error_status("evaluation store: " + what + ": " + sqlite3_errmsg(db),
                      ErrorKind::kUnavailable);
}

}  // namespace

Result<std::unique_ptr<EvaluationStore>> EvaluationStore::open(const std::string& path) {
  using R = Result<std::unique_ptr<EvaluationStore>>;
  std::unique_ptr<EvaluationStore> st(new EvaluationStore);
  if (sqlite3_open_v2(path.c_str(), &st->db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                      nullptr) != SQLITE_OK)
    return R::failure("cannot open evaluation store " + path + ": " + sqlite3_errmsg(st->db_));
  sqlite3_busy_timeout(st->db_, 5000);
  for (const char* sql : {"PRAGMA journal_mode=WAL;", "PRAGMA synchronous=NORMAL;"})
    if (Status s = st->exec(sql); !s) return s.error_value();
  int version = 0;
  {
    Statement v(st->db_, "PRAGMA user_version;");
    if (Status s = v.prepared("user_version"); !s) return s.error_value();
    if (sqlite3_step(v.get()) == SQLITE_ROW) version = sqlite3_column_int(v.get(), 0);
  }
  if (version > kSchemaVersion)
    return R::failure("evaluation store " + path + " has schema version " +
                      std::to_string(version) + ", newer than this learner's " +
                      std::to_string(kSchemaVersion));
  if (Status s = st->exec(kSchema); !s) return s.error_value();
  if (version == 0)
    if (Status s =
            st->exec(("PRAGMA user_version=" + std::to_string(kSchemaVersion) + ";").c_str());
        !s)
      return s.error_value();
  return R(std::move(st));
}

EvaluationStore::~EvaluationStore() { sqlite3_close(db_); }

Status EvaluationStore::exec(const char* sql) {
  char* message = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) == SQLITE_OK) return ok_status();
  const std::string m = message ? message : "unknown error";
  sqlite3_free(message);
  return error_status("evaluation store: " + m, ErrorKind::kUnavailable);
}

Status EvaluationStore::add(const wire::ExperimentId& experiment,
                            const std::vector<EvaluationEpisode>& episodes) {
  if (episodes.empty()) return ok_status();
  if (Status s = exec("BEGIN IMMEDIATE;"); !s) return s;
  Statement insert(db_,
                   "INSERT OR IGNORE INTO evaluation_episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?);");
  Status result = insert.prepared("insert");
  for (std::size_t i = 0; result && i < episodes.size(); ++i) {
    const EvaluationEpisode& e = episodes[i];
    sqlite3_stmt* s = insert.get();
    sqlite3_reset(s);
    sqlite3_bind_text(s, 1, experiment.str().c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(s, 2, e.task);
    sqlite3_bind_int64(s, 3, static_cast<std::int64_t>(e.index));
    sqlite3_bind_text(s, 4, e.worker_id.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(s, 5, static_cast<std::int64_t>(e.facts.seed));  // the bits, back as read
    sqlite3_bind_int(s, 6, static_cast<int>(e.facts.outcome));
    sqlite3_bind_double(s, 7, e.facts.miss_distance_cm);  // infinite: a miss short of the line
    sqlite3_bind_double(s, 8, e.facts.total_return);
    sqlite3_bind_double(s, 9, e.facts.duration_s);
    if (sqlite3_step(s) != SQLITE_DONE) result = db_failure(db_, "insert");
  }
  if (result) result = exec("COMMIT;");
  if (!result) (void)exec("ROLLBACK;");  // whole or nothing; harmless when the commit undid it
  return result;
}

Result<std::vector<std::uint64_t>> EvaluationStore::indices(const wire::ExperimentId& experiment,
                                                            std::uint32_t task) {
  Statement q(db_,
              "SELECT episode_index FROM evaluation_episodes WHERE experiment_id = ? AND task = ? "
              "ORDER BY episode_index;");
  if (Status s = q.prepared("indices"); !s) return s.error_value();
  sqlite3_bind_text(q.get(), 1, experiment.str().c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_int64(q.get(), 2, task);
  std::vector<std::uint64_t> out;
  int rc;
  while ((rc = sqlite3_step(q.get())) == SQLITE_ROW)
    out.push_back(static_cast<std::uint64_t>(sqlite3_column_int64(q.get(), 0)));
  if (rc != SQLITE_DONE) return db_failure(db_, "indices").error_value();
  return out;
}

Result<std::vector<EvaluationEpisode>> EvaluationStore::episodes(
    const wire::ExperimentId& experiment, std::uint32_t task) {
  Statement q(db_,
              "SELECT episode_index, worker_id, seed, outcome, miss_distance_cm, total_return, "
              "duration_s FROM evaluation_episodes WHERE experiment_id = ? AND task = ? "
              "ORDER BY episode_index;");
  if (Status s = q.prepared("episodes"); !s) return s.error_value();
  sqlite3_bind_text(q.get(), 1, experiment.str().c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_int64(q.get(), 2, task);
  std::vector<EvaluationEpisode> out;
  int rc;
  while ((rc = sqlite3_step(q.get())) == SQLITE_ROW) {
    sqlite3_stmt* s = q.get();
    EvaluationEpisode e;
    e.task = task;
    e.index = static_cast<std::uint64_t>(sqlite3_column_int64(s, 0));
    const auto* w = sqlite3_column_text(s, 1);
    e.worker_id = w ? reinterpret_cast<const char*>(w) : "";
    e.facts.seed = static_cast<std::uint64_t>(sqlite3_column_int64(s, 2));
    const int outcome = sqlite3_column_int(s, 3);
    if (outcome < 0 || outcome >= kOutcomeCount)
      return Result<std::vector<EvaluationEpisode>>::failure(
          "evaluation store: outcome code " + std::to_string(outcome) + " of episode " +
              std::to_string(e.index) + " of task " + std::to_string(task),
          ErrorKind::kInternal);
    e.facts.outcome = static_cast<Outcome>(outcome);
    e.facts.miss_distance_cm = sqlite3_column_double(s, 4);
    e.facts.total_return = sqlite3_column_double(s, 5);
    e.facts.duration_s = sqlite3_column_double(s, 6);
    out.push_back(std::move(e));
  }
  if (rc != SQLITE_DONE) return db_failure(db_, "episodes").error_value();
  return out;
}

}  // namespace activesense::learner
