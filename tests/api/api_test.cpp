// activesense-api through real sockets, a real process and its SQLite file: idempotent
// submissions (20 at once), the bad-input matrix, stop and delete, pagination under concurrent
// inserts, /metrics against a strict parser of the exposition format, SIGTERM with idle
// keep-alive clients, the bounded queue's 503, the schema check, restarts.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <map>
#include <regex>
#include <set>

#include "api_harness.hpp"
#include "page_token.hpp"
#include "submission.hpp"

namespace activesense::api_test {
namespace {

// ---- units without a process ----

TEST(PageToken, RoundTripsAndRefusesTamperingAndOtherScopes) {
  const std::string secret = "0123456789abcdef0123456789abcdef";
  const std::string t = api::make_page_token(secret, "experiments?state=", 42);
  auto back = api::read_page_token(secret, "experiments?state=", t);
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back.value(), 42);
  EXPECT_FALSE(api::read_page_token(secret, "experiments?state=RUNNING", t));
  EXPECT_FALSE(api::read_page_token("another secret", "experiments?state=", t));
  for (std::size_t i = 0; i < t.size(); ++i) {
    std::string bad = t;
    bad[i] = bad[i] == 'A' ? 'B' : 'A';
    EXPECT_FALSE(api::read_page_token(secret, "experiments?state=", bad)) << bad;
  }
  EXPECT_FALSE(api::read_page_token(secret, "experiments?state=", ""));
  EXPECT_FALSE(api::read_page_token(secret, "experiments?state=", std::string(5000, 'A')));
}

TEST(Submission, CanonicalFingerprintIgnoresKeyOrderAndWrittenDefaults) {
  auto a = api::parse_submission(Json::parse(R"({"config": {"training": {"max_batches": 2}}})"));
  auto b = api::parse_submission(
      Json::parse(R"({"max_attempts": 3, "config": {"seed": 1, "training": {"max_batches": 2}}})"));
  auto c = api::parse_submission(Json::parse(R"({"config": {"training": {"max_batches": 3}}})"));
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->fingerprint, b->fingerprint);
  EXPECT_NE(a->fingerprint, c->fingerprint);
  EXPECT_EQ(a->batches_total, 2);
}

TEST(Submission, DuplicateKeysAreRefused) {
  auto j = api::parse_json_strictly(R"({"config": {}, "config": {"seed": 2}})", "body");
  ASSERT_FALSE(j);
  EXPECT_NE(j.error().find("\"config\" twice"), std::string::npos) << j.error();
  EXPECT_FALSE(api::parse_json_strictly(R"({"a": {"b": 1, "b": 2}})", "body"));
  EXPECT_TRUE(api::parse_json_strictly(R"({"a": {"b": 1}, "c": {"b": 2}})", "body"));
}

// ---- the process ----

TEST(Api, TwentyConcurrentIdenticalSubmissionsMakeOneExperiment) {
  ApiProcess api(fresh_dir("idempotent"));
  ASSERT_TRUE(api.up());
  const Json body = {{"submission_id", "retry-me"}, {"name", "twenty"}, {"config", small_config()}};
  // One request first, so that httplib's function-local statics are made before the threads run
  // (the library is not built for ThreadSanitizer, which cannot see their once-guard).
  ASSERT_TRUE(post_json(*api.client(), "/api/v1/experiments", Json::object()));
  std::vector<std::thread> threads;
  std::vector<int> status(20, 0);
  std::vector<std::string> ids(20);
  std::atomic<int> ready{0};
  for (int i = 0; i < 20; ++i)
    threads.emplace_back([&, i] {
      auto c = api.client();
      ++ready;
      while (ready.load() < 20) std::this_thread::yield();
      auto r = post_json(*c, "/api/v1/experiments", body);
      if (!r) {
        ids[i] = "error " + httplib::to_string(r.error());
        return;
      }
      status[i] = r->status;
      ids[i] = body_of(r).value("id", "");
    });
  for (auto& t : threads) t.join();
  int created = 0;
  for (int i = 0; i < 20; ++i) {
    EXPECT_TRUE(status[i] == 200 || status[i] == 201) << i << ": " << status[i];
    EXPECT_EQ(ids[i], ids[0]);
    created += status[i] == 201;
  }
  EXPECT_EQ(created, 1);
  EXPECT_EQ(count_rows(api.db_path(), "experiments"), 1);
  // The same submission_id with another body: a conflict, and still one row.
  Json other = body;
  other["config"] = small_config(3);
  auto c = api.client();
  auto r = post_json(*c, "/api/v1/experiments", other);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(body_of(r)["error_code"], "RESOURCE_CONFLICT");
  EXPECT_NE(body_of(r)["message"].get<std::string>().find("retry-me"), std::string::npos);
  EXPECT_EQ(count_rows(api.db_path(), "experiments"), 1);
  // Key order and spacing do not make another submission.
  r = c->Post("/api/v1/experiments",
              R"({"config":{"training":{"episodes_per_batch":2,"max_batches":2}},
                  "name":"twenty","submission_id":"retry-me"})",
              "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_of(r)["id"], ids[0]);
}

struct BadInput {
  std::string what, method, path, content_type, body;
  httplib::Headers headers;
  int status;
  std::string error_code, message_part;
};

httplib::Result send(httplib::Client& c, const BadInput& b) {
  if (b.method == "GET") return c.Get(b.path.c_str(), b.headers);
  if (b.method == "DELETE") return c.Delete(b.path.c_str(), b.headers);
  if (b.method == "PUT") return c.Put(b.path.c_str(), b.headers, b.body, b.content_type.c_str());
  if (b.method == "PATCH")
    return c.Patch(b.path.c_str(), b.headers, b.body, b.content_type.c_str());
  return c.Post(b.path.c_str(), b.headers, b.body, b.content_type.c_str());
}

TEST(Api, BadInputMatrixAnswersNamingTheProblemWritesNothingAndStaysUp) {
  ApiProcess api(fresh_dir("bad-input"));
  ASSERT_TRUE(api.up());
  auto c = api.client();
  const std::string id = submit_ok(*c, Json{{"config", small_config()}});
  ASSERT_FALSE(id.empty());
  const std::string exp = "/api/v1/experiments";
  const std::string json = "application/json";
  const auto cfg = [](const std::string& inner) { return R"({"config": )" + inner + "}"; };
  // A token of one listing, and a tampered copy.
  submit_ok(*c, Json{{"config", small_config()}});
  auto page = c->Get((exp + "?max_results=1").c_str());
  ASSERT_TRUE(page);
  const std::string token = body_of(page).value("next_page_token", "");
  ASSERT_FALSE(token.empty());
  std::string tampered = token;
  tampered[0] = tampered[0] == 'M' ? 'N' : 'M';
  const std::vector<BadInput> rows = {
      {"malformed JSON",
       "POST",
       exp,
       json,
       R"({"config": {)",
       {},
       400,
       "MALFORMED_REQUEST",
       "not valid JSON"},
      {"not an object",
       "POST",
       exp,
       json,
       "[1, 2]",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "must be a JSON object"},
      {"empty body", "POST", exp, json, "", {}, 400, "MALFORMED_REQUEST", "not valid JSON"},
      {"a number beyond double",
       "POST",
       exp,
       json,
       cfg(R"({"training": {"epsilon": 1e999}})"),
       {},
       400,
       "MALFORMED_REQUEST",
       "overflow"},
      {"NaN literal",
       "POST",
       exp,
       json,
       cfg(R"({"training": {"epsilon": NaN}})"),
       {},
       400,
       "MALFORMED_REQUEST",
       "not valid JSON"},
      {"invalid UTF-8",
       "POST",
       exp,
       json,
       "{\"name\": \"\xff\xfe\", \"config\": {}}",
       {},
       400,
       "MALFORMED_REQUEST",
       "not valid JSON"},
      {"duplicate key",
       "POST",
       exp,
       json,
       R"({"config": {}, "config": {"seed": 2}})",
       {},
       400,
       "MALFORMED_REQUEST",
       "twice"},
      {"config missing",
       "POST",
       exp,
       json,
       R"({"name": "x"})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "config is required"},
      {"config of wrong type",
       "POST",
       exp,
       json,
       cfg("5"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "config must be an object"},
      {"config field of wrong type",
       "POST",
       exp,
       json,
       cfg(R"({"training": {"max_batches": "3"}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_batches"},
      {"name of wrong type",
       "POST",
       exp,
       json,
       R"({"name": 7, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "name must be a string"},
      {"max_attempts as text",
       "POST",
       exp,
       json,
       R"({"max_attempts": "3", "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_attempts must be a whole number from 1 to 100"},
      {"max_attempts fractional",
       "POST",
       exp,
       json,
       R"({"max_attempts": 2.5, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_attempts"},
      {"max_attempts 0",
       "POST",
       exp,
       json,
       R"({"max_attempts": 0, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "from 1 to 100, got 0"},
      {"max_attempts 101",
       "POST",
       exp,
       json,
       R"({"max_attempts": 101, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "got 101"},
      {"max_attempts huge",
       "POST",
       exp,
       json,
       R"({"max_attempts": 18446744073709551615, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_attempts"},
      {"unknown field",
       "POST",
       exp,
       json,
       R"({"colour": "red", "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "unknown field \"colour\""},
      {"unknown config key",
       "POST",
       exp,
       json,
       cfg(R"({"trainng": {}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "trainng"},
      {"out of range",
       "POST",
       exp,
       json,
       cfg(R"({"training": {"max_batches": 0}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "training.max_batches must be between 1 and"},
      {"at-rest mode made a trap",
       "POST",
       exp,
       json,
       cfg(R"({"filter": {"ball_rest_push_rate_per_s": 0.01}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "filter.ball_rest_push_rate_per_s must be between 0.05 and 1000, got 0.01"},
      {"negative stop rate",
       "POST",
       exp,
       json,
       cfg(R"({"filter": {"ball_rolling_stop_rate_per_s": -1}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "filter.ball_rolling_stop_rate_per_s must be between 0 and 1000, got -1"},
      {"a rate that is no number",
       "POST",
       exp,
       json,
       cfg(R"({"filter": {"ball_rolling_stop_rate_per_s": [1]}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "ball_rolling_stop_rate_per_s"},
      {"out of range double",
       "POST",
       exp,
       json,
       cfg(R"({"training": {"epsilon": 1.5}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "training.epsilon"},
      {"inconsistent fields",
       "POST",
       exp,
       json,
       cfg(R"({"world": {"min_range_cm": 50, "max_range_cm": 40}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "world.min_range_cm"},
      {"beyond the memory budget",
       "POST",
       exp,
       json,
       cfg(R"({"training": {"episodes_per_batch": 1000000, "max_batches": 100000}})"),
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "more than the"},
      {"hostile submission_id",
       "POST",
       exp,
       json,
       R"({"submission_id": "../x", "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "submission_id"},
      {"name too long",
       "POST",
       exp,
       json,
       R"({"name": ")" + std::string(300, 'n') + R"(", "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "name must be 1 to 200 bytes"},
      {"name with a control character",
       "POST",
       exp,
       json,
       R"({"name": "a\u0007b", "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "control characters"},
      {"hostile warm start id",
       "POST",
       exp,
       json,
       R"({"warm_start_from": {"experiment_id": "../../etc"}, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "warm_start_from.experiment_id"},
      {"warm start unknown field",
       "POST",
       exp,
       json,
       R"({"warm_start_from": {"experiment_id": "a", "v": 1}, "config": {}})",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "warm_start_from has an unknown field"},
      {"warm start of no experiment",
       "POST",
       exp,
       json,
       R"({"warm_start_from": {"experiment_id": "exp-000000000000"}, "config": {}})",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "warm_start_from.experiment_id"},
      {"warm start of an unfinished experiment",
       "POST",
       exp,
       json,
       R"({"warm_start_from": {"experiment_id": ")" + id + R"("}, "config": {}})",
       {},
       409,
       "INVALID_STATE",
       "no final A, b"},
      {"2 MiB with Content-Length",
       "POST",
       exp,
       json,
       cfg(R"({"name": ")" + std::string(2 << 20, 'x') + R"("})"),
       {},
       413,
       "REQUEST_LIMIT_EXCEEDED",
       "1048576"},
      {"wrong content type",
       "POST",
       exp,
       "text/plain",
       cfg("{}"),
       {},
       415,
       "UNSUPPORTED_MEDIA_TYPE",
       "application/json"},
      {"form content type",
       "POST",
       exp,
       "application/x-www-form-urlencoded",
       cfg("{}"),
       {},
       415,
       "UNSUPPORTED_MEDIA_TYPE",
       "application/json"},
      {"Content-Encoding gzip",
       "POST",
       exp,
       json,
       cfg("{}"),
       {{"Content-Encoding", "gzip"}},
       415,
       "MALFORMED_REQUEST",
       "Content-Encoding"},
      {"unknown id",
       "GET",
       exp + "/exp-000000000000",
       "",
       "",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "exp-000000000000"},
      {"unknown id stop",
       "POST",
       exp + "/exp-000000000000/stop",
       json,
       "{}",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "exp-000000000000"},
      {"unknown id delete",
       "DELETE",
       exp + "/exp-000000000000",
       "",
       "",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "exp-000000000000"},
      {"unknown id batches",
       "GET",
       exp + "/exp-000000000000/batches",
       "",
       "",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "exp-000000000000"},
      {"unknown route",
       "GET",
       "/api/v1/experiment",
       "",
       "",
       {},
       404,
       "ENDPOINT_NOT_FOUND",
       "/api/v1/experiment"},
      {"unknown route below an id",
       "GET",
       exp + "/" + id + "/weights",
       "",
       "",
       {},
       404,
       "ENDPOINT_NOT_FOUND",
       "weights"},
      {"trailing slash", "GET", exp + "/", "", "", {}, 404, "ENDPOINT_NOT_FOUND", "no route"},
      {"wrong method PUT",
       "PUT",
       exp,
       json,
       "{}",
       {},
       405,
       "METHOD_NOT_ALLOWED",
       "GET, HEAD, POST"},
      {"wrong method PATCH",
       "PATCH",
       exp + "/" + id,
       json,
       "{}",
       {},
       405,
       "METHOD_NOT_ALLOWED",
       "GET, HEAD, DELETE"},
      {"wrong method DELETE stop",
       "DELETE",
       exp + "/" + id + "/stop",
       "",
       "",
       {},
       405,
       "METHOD_NOT_ALLOWED",
       "POST"},
      {"wrong method POST workers",
       "POST",
       "/api/v1/workers",
       json,
       "{}",
       {},
       405,
       "METHOD_NOT_ALLOWED",
       "GET"},
      {"tampered page_token",
       "GET",
       exp + "?max_results=1&page_token=" + tampered,
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "page_token"},
      {"page_token of another filter",
       "GET",
       exp + "?state=RUNNING&page_token=" + token,
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "page_token"},
      {"page_token garbage",
       "GET",
       exp + "?page_token=%00%01",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "page_token"},
      {"max_results 0",
       "GET",
       exp + "?max_results=0",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_results must be a whole number from 1 to 1000"},
      {"max_results 1001",
       "GET",
       exp + "?max_results=1001",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "1001"},
      {"max_results text",
       "GET",
       exp + "?max_results=ten",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_results"},
      {"max_results negative",
       "GET",
       exp + "?max_results=-5",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "max_results"},
      {"state lower case",
       "GET",
       exp + "?state=running",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "state must be one of"},
      {"unknown query parameter",
       "GET",
       exp + "?max_result=5",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "unknown query parameter 'max_result'"},
      {"query parameter twice",
       "GET",
       exp + "?state=PENDING&state=RUNNING",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "more than once"},
      {"id that is no id: dots",
       "GET",
       exp + "/%2E%2E",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "is not an id"},
      {"id that is no id: space",
       "GET",
       exp + "/a%20b",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "is not an id"},
      {"id that is no id: too long",
       "GET",
       exp + "/" + std::string(100, 'a'),
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "is not an id"},
      {"id that is no id: quote",
       "DELETE",
       exp + "/a'b",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "is not an id"},
      {"policy version text",
       "GET",
       exp + "/" + id + "/policies/newest",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "policy version"},
      {"policy version negative",
       "GET",
       exp + "/" + id + "/policies/-1",
       "",
       "",
       {},
       400,
       "INVALID_PARAMETER_VALUE",
       "policy version"},
      {"policy not stored",
       "GET",
       exp + "/" + id + "/policies/7",
       "",
       "",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "no policy version 7"},
      {"warm start not there yet",
       "GET",
       exp + "/" + id + "/warm-start",
       "",
       "",
       {},
       404,
       "RESOURCE_DOES_NOT_EXIST",
       "no final warm start"},
  };
  const long long before = count_rows(api.db_path(), "experiments");
  ASSERT_EQ(before, 2);
  for (const BadInput& b : rows) {
    auto fresh = api.client();  // a refused body may leave its connection unusable
    auto r = send(*fresh, b);
    ASSERT_TRUE(r) << b.what << ": no answer (" << httplib::to_string(r.error()) << ")";
    EXPECT_EQ(r->status, b.status) << b.what << ": " << r->body;
    const Json j = body_of(r);
    EXPECT_EQ(j.value("error_code", ""), b.error_code) << b.what << ": " << r->body;
    EXPECT_NE(j.value("message", "").find(b.message_part), std::string::npos)
        << b.what << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << b.what;
    if (b.status == 405) {
      EXPECT_FALSE(r->get_header_value("Allow").empty()) << b.what;
    }
    EXPECT_EQ(count_rows(api.db_path(), "experiments"), before) << b.what;
    auto health = api.client()->Get("/healthz");
    ASSERT_TRUE(health) << b.what << " stopped the server";
    EXPECT_EQ(health->status, 200) << b.what;
  }
  // A 2 MiB chunked body is refused before it is read (Debian's 0.11.4 would read it whole past
  // the payload limit).
  {
    auto fresh = api.client();
    const std::string big(2 << 20, ' ');
    std::size_t sent = 0;
    auto r = fresh->Post(
        exp.c_str(),
        [&](std::size_t, httplib::DataSink& sink) {
          if (sent == 0) sink.write("{\"config\": {}", 13), sent = 13;
          const std::size_t n = std::min<std::size_t>(64 << 10, big.size() + 13 - sent);
          if (n == 0) {
            sink.write("}", 1);
            sink.done();
            return true;
          }
          sink.write(big.data(), n);
          sent += n;
          return true;
        },
        "application/json");
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    {
      EXPECT_EQ(r->status, 411) << r->body;
      EXPECT_EQ(body_of(r).value("error_code", ""), "MALFORMED_REQUEST");
      EXPECT_NE(body_of(r).value("message", "").find("Transfer-Encoding"), std::string::npos);
    }
    EXPECT_EQ(count_rows(api.db_path(), "experiments"), before);
    auto health = api.client()->Get("/healthz");
    ASSERT_TRUE(health);
    EXPECT_EQ(health->status, 200);
  }
  // An unparsable request line gets httplib's own 400 with our JSON error body.
  {
    auto r = api.client()->Get("/api/v1/experiments?x=1 2");
    if (r) {
      EXPECT_GE(r->status, 400);
    }
  }
  EXPECT_TRUE(api.process().running());
}

TEST(Api, StopFromPendingThenDeleteThenNotFound) {
  ApiProcess api(fresh_dir("stop-delete"));
  ASSERT_TRUE(api.up());
  auto c = api.client();
  const std::string id = submit_ok(*c, Json{{"config", small_config()}});
  const std::string path = "/api/v1/experiments/" + id;
  // A PENDING experiment cannot be deleted.
  auto r = c->Delete(path.c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(body_of(r)["error_code"], "INVALID_STATE");
  EXPECT_NE(body_of(r)["message"].get<std::string>().find("PENDING"), std::string::npos);
  r = c->Post((path + "/stop").c_str(), "", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body_of(r)["state"], "STOPPED");
  EXPECT_FALSE(body_of(r)["finished_at"].is_null());
  // A finished state never changes: stopping again is a conflict.
  r = c->Post((path + "/stop").c_str(), "", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);
  EXPECT_EQ(body_of(r)["error_code"], "INVALID_STATE");
  r = c->Delete(path.c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  for (const std::string& p : {path, path + "/batches", path + "/policies"}) {
    r = c->Get(p.c_str());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 404) << p;
    EXPECT_EQ(body_of(r)["error_code"], "RESOURCE_DOES_NOT_EXIST");
  }
  r = c->Delete(path.c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  EXPECT_EQ(count_rows(api.db_path(), "experiments"), 0);
}

TEST(Api, ThousandExperimentsPagedWhileSubmissionsGoOnHaveNoDuplicateAndNoGap) {
  ApiProcess api(fresh_dir("pagination"));
  ASSERT_TRUE(api.up());
  std::vector<std::string> first;
  {
    // 1,000 submissions from 4 clients at once.
    std::vector<std::vector<std::string>> made(4);
    std::vector<std::thread> ts;
    for (int t = 0; t < 4; ++t)
      ts.emplace_back([&, t] {
        auto c = api.client();
        for (int i = 0; i < 250; ++i)
          made[t].push_back(submit_ok(*c, Json{{"config", small_config()}}));
      });
    for (auto& t : ts) t.join();
    for (auto& m : made) first.insert(first.end(), m.begin(), m.end());
  }
  ASSERT_EQ(first.size(), 1000u);
  std::atomic<bool> done{false};
  std::atomic<int> extra{0};
  std::thread submitter([&] {
    auto c = api.client();
    while (!done.load()) {
      submit_ok(*c, Json{{"config", small_config()}});
      ++extra;
    }
  });
  auto c = api.client();
  std::vector<std::string> seen;
  std::string token;
  std::string last_created;
  for (int pages = 0; pages < 200; ++pages) {
    std::string path = "/api/v1/experiments?max_results=37";
    if (!token.empty()) path += "&page_token=" + token;
    auto r = c->Get(path.c_str());
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    const Json j = body_of(r);
    for (const auto& e : j["experiments"]) {
      seen.push_back(e["id"]);
      EXPECT_GE(e["created_at"].get<std::string>(), last_created);
      last_created = e["created_at"];
    }
    if (!j.contains("next_page_token") || seen.size() >= 1000 + 37) break;
    token = j["next_page_token"];
  }
  done = true;
  submitter.join();
  EXPECT_GT(extra.load(), 0);
  const std::set<std::string> unique(seen.begin(), seen.end());
  EXPECT_EQ(unique.size(), seen.size()) << "a duplicate";
  for (const auto& id : first) EXPECT_TRUE(unique.count(id)) << "a gap: " << id;
  // The filtered listing pages the same way.
  std::set<std::string> pending;
  token.clear();
  for (;;) {
    std::string path = "/api/v1/experiments?state=PENDING&max_results=1000";
    if (!token.empty()) path += "&page_token=" + token;
    auto r = c->Get(path.c_str());
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200);
    const Json j = body_of(r);
    for (const auto& e : j["experiments"]) EXPECT_TRUE(pending.insert(e["id"]).second);
    if (!j.contains("next_page_token")) break;
    token = j["next_page_token"];
  }
  EXPECT_EQ(pending.size(), 1000u + extra.load());
}

// ---- the exposition format, parsed strictly ----
struct Sample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0;
};
struct Exposition {
  std::map<std::string, std::string> types;  // family → type
  std::vector<Sample> samples;
  std::string error;
};

Exposition parse_exposition(const std::string& text) {
  Exposition out;
  static const std::regex name_re("[a-zA-Z_:][a-zA-Z0-9_:]*");
  static const std::regex label_name_re("[a-zA-Z_][a-zA-Z0-9_]*");
  std::set<std::string> helped, series;
  std::size_t pos = 0;
  int line_no = 0;
  const auto fail = [&](const std::string& why, const std::string& line) {
    out.error = "line " + std::to_string(line_no) + ": " + why + ": " + line;
    return out;
  };
  if (text.empty() || text.back() != '\n') return fail("must end with a newline", "");
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    if (line.empty()) return fail("empty line", line);
    if (line[0] == '#') {
      std::smatch m;
      static const std::regex help_re("# HELP ([a-zA-Z_:][a-zA-Z0-9_:]*) (.*)");
      static const std::regex type_re(
          "# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge|histogram|summary|untyped)");
      if (std::regex_match(line, m, help_re)) {
        if (!helped.insert(m[1]).second) return fail("HELP twice", line);
      } else if (std::regex_match(line, m, type_re)) {
        if (out.types.count(m[1])) return fail("TYPE twice", line);
        out.types[m[1]] = m[2];
      } else {
        return fail("a comment that is neither HELP nor TYPE", line);
      }
      continue;
    }
    Sample s;
    std::size_t i = 0;
    while (i < line.size() && line[i] != '{' && line[i] != ' ') ++i;
    s.name = line.substr(0, i);
    if (!std::regex_match(s.name, name_re)) return fail("bad metric name", line);
    std::string series_key = s.name + "{";
    if (i < line.size() && line[i] == '{') {
      ++i;
      while (line.at(i) != '}') {
        std::size_t eq = line.find('=', i);
        if (eq == std::string::npos) return fail("label without =", line);
        const std::string label = line.substr(i, eq - i);
        if (!std::regex_match(label, label_name_re)) return fail("bad label name", line);
        if (line.at(eq + 1) != '"') return fail("label value not quoted", line);
        std::string value;
        std::size_t k = eq + 2;
        for (; k < line.size() && line[k] != '"'; ++k) {
          if (line[k] == '\\') {
            const char e = line.at(++k);
            if (e == 'n')
              value += '\n';
            else if (e == '\\' || e == '"')
              value += e;
            else
              return fail("bad escape", line);
          } else {
            value += line[k];
          }
        }
        if (k >= line.size()) return fail("unterminated label value", line);
        if (!s.labels.emplace(label, value).second) return fail("label twice", line);
        series_key += label + "=" + value + ",";
        i = k + 1;
        if (line.at(i) == ',')
          ++i;
        else if (line.at(i) != '}')
          return fail("expected , or }", line);
      }
      ++i;
    }
    if (i >= line.size() || line[i] != ' ') return fail("no space before the value", line);
    const std::string value = line.substr(i + 1);
    if (value == "+Inf")
      s.value = INFINITY;
    else if (value == "-Inf")
      s.value = -INFINITY;
    else if (value == "NaN")
      s.value = NAN;
    else {
      static const std::regex number_re("-?[0-9]+(\\.[0-9]+)?([eE][-+]?[0-9]+)?");
      if (!std::regex_match(value, number_re)) return fail("bad value", line);
      s.value = std::stod(value);
    }
    // The family: the name, or the histogram it is a part of.
    std::string family = s.name;
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string sfx = suffix;
      if (family.size() > sfx.size() &&
          family.compare(family.size() - sfx.size(), sfx.size(), sfx) == 0 &&
          out.types.count(family.substr(0, family.size() - sfx.size())) &&
          out.types[family.substr(0, family.size() - sfx.size())] == "histogram")
        family = family.substr(0, family.size() - sfx.size());
    }
    if (!out.types.count(family)) return fail("sample before its TYPE", line);
    if (!series.insert(series_key).second) return fail("series twice", line);
    out.samples.push_back(s);
  }
  return out;
}

TEST(Api, MetricsPassAStrictExpositionParserAndCountersOnlyGrow) {
  ApiProcess api(fresh_dir("metrics"));
  ASSERT_TRUE(api.up());
  auto c = api.client();
  submit_ok(*c, Json{{"config", small_config()}});
  (void)c->Get("/api/v1/nothing");
  const auto scrape = [&] {
    auto r = c->Get("/metrics");
    EXPECT_TRUE(r);
    if (!r) return Exposition{};
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(r->get_header_value("Content-Type").rfind("text/plain; version=0.0.4", 0), 0u);
    return parse_exposition(r->body);
  };
  const Exposition a = scrape();
  ASSERT_TRUE(a.error.empty()) << a.error;
  for (const auto& [family, type] : a.types) {
    EXPECT_EQ(family.rfind("activesense_", 0), 0u) << family;
    if (type == "counter") {
      EXPECT_EQ(family.substr(family.size() - 6), "_total") << family;
    }
  }
  // The histograms: cumulative buckets ending in +Inf equal to _count, and a _sum.
  std::map<std::string, std::vector<std::pair<double, double>>> buckets;
  std::map<std::string, double> counts;
  bool saw_requests = false, saw_state = false;
  for (const Sample& s : a.samples) {
    if (s.name == "activesense_http_request_duration_seconds_bucket") {
      ASSERT_TRUE(s.labels.count("le"));
      const double le = s.labels.at("le") == "+Inf" ? INFINITY : std::stod(s.labels.at("le"));
      buckets[s.labels.at("route")].push_back({le, s.value});
    }
    if (s.name == "activesense_http_request_duration_seconds_count")
      counts[s.labels.at("route")] = s.value;
    if (s.name == "activesense_http_requests_total" &&
        s.labels.at("route") == "/api/v1/experiments" && s.labels.at("code") == "201")
      saw_requests = s.value == 1;
    if (s.name == "activesense_experiments" && s.labels.at("state") == "PENDING")
      saw_state = s.value == 1;
  }
  EXPECT_TRUE(saw_requests);
  EXPECT_TRUE(saw_state);
  ASSERT_FALSE(buckets.empty());
  for (const auto& [route, b] : buckets) {
    for (std::size_t i = 1; i < b.size(); ++i) {
      EXPECT_LT(b[i - 1].first, b[i].first) << route;
      EXPECT_LE(b[i - 1].second, b[i].second) << route;
    }
    EXPECT_TRUE(std::isinf(b.back().first)) << route;
    EXPECT_EQ(b.back().second, counts[route]) << route;
  }
  for (int i = 0; i < 5; ++i) (void)c->Get("/api/v1/experiments");
  const Exposition b = scrape();
  ASSERT_TRUE(b.error.empty()) << b.error;
  const auto key = [](const Sample& s) {
    std::string k = s.name;
    for (const auto& [n, v] : s.labels) k += "," + n + "=" + v;
    return k;
  };
  std::map<std::string, double> later;
  for (const Sample& s : b.samples) later[key(s)] = s.value;
  for (const Sample& s : a.samples) {
    const bool counter = s.name.size() > 6 && s.name.substr(s.name.size() - 6) == "_total";
    const bool histogram_part = s.name.find("_duration_seconds_") != std::string::npos;
    if (!counter && !histogram_part) continue;
    ASSERT_TRUE(later.count(key(s))) << key(s) << " disappeared";
    EXPECT_GE(later[key(s)], s.value) << key(s);
  }
  // The parser itself refuses what the format forbids.
  EXPECT_FALSE(parse_exposition("x 1\n").error.empty());
  EXPECT_FALSE(parse_exposition("# TYPE x counter\nx{a=\"1\"} one\n").error.empty());
  EXPECT_FALSE(parse_exposition("# TYPE x counter\nx 1\nx 2\n").error.empty());
  EXPECT_FALSE(parse_exposition("# TYPE x counter\nx 1").error.empty());
}

// A TCP connection that sends `text` and then holds the socket open.
int raw_connection(int port, const std::string& text) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  if (!text.empty()) (void)!write(fd, text.data(), text.size());
  return fd;
}

TEST(Api, SigtermStopsTheApiWithIdleKeepAliveClients) {
  ApiProcess api(fresh_dir("sigterm"));
  ASSERT_TRUE(api.up());
  std::vector<std::unique_ptr<httplib::Client>> clients;
  for (int i = 0; i < 6; ++i) {
    clients.push_back(api.client());
    clients.back()->set_keep_alive(true);
    auto r = clients.back()->Get("/healthz");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
  }
  const int idle = raw_connection(api.port(), "");
  const int half = raw_connection(api.port(), "GET /healthz HTTP/1.1\r\n");
  ASSERT_GE(idle, 0);
  api.process().terminate();
  // Within a second by design (1 s keep-alive, 2 s read timeout for a half-sent request); the
  // bound here is only a generous kill deadline.
  EXPECT_EQ(api.process().wait(5.0), 0) << api.process().log();
  close(idle);
  close(half);
}

TEST(Api, BeyondThreadsAndQueueTheApiAnswers503WithRetryAfter) {
  ApiProcess api(fresh_dir("overload"), {"--threads", "1", "--max-queue", "1"}, "api",
                 /*probe=*/false);
  ASSERT_TRUE(api.up());
  // Two connections that have sent half a request hold the one thread and the one queue place.
  const int a = raw_connection(api.port(), "GET /healthz HTTP/1.1\r\n");
  const int b = raw_connection(api.port(), "GET /healthz HTTP/1.1\r\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  auto c = api.client();
  auto r = c->Get("/api/v1/experiments");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  EXPECT_EQ(r->get_header_value("Retry-After"), "1");
  EXPECT_EQ(body_of(r).value("error_code", ""), "TEMPORARILY_UNAVAILABLE");
  close(a);
  close(b);
  // Once they are gone the API serves again.
  bool served = false;
  for (int i = 0; i < 100 && !served; ++i) {
    auto again = api.client()->Get("/healthz");
    served = again && again->status == 200;
    if (!served) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_TRUE(served);
}

TEST(Api, RestartKeepsExperimentsAndPageTokens) {
  const fs::path dir = fresh_dir("restart");
  std::string id, token;
  {
    ApiProcess api(dir);
    ASSERT_TRUE(api.up());
    auto c = api.client();
    id = submit_ok(*c, Json{{"config", small_config()}, {"name", "kept"}});
    submit_ok(*c, Json{{"config", small_config()}});
    auto r = c->Get("/api/v1/experiments?max_results=1");
    ASSERT_TRUE(r);
    token = body_of(r).value("next_page_token", "");
    api.process().terminate();
    EXPECT_EQ(api.process().wait(5.0), 0);
  }
  ApiProcess again(dir);
  ASSERT_TRUE(again.up());
  auto c = again.client();
  auto r = c->Get(("/api/v1/experiments/" + id).c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  EXPECT_EQ(body_of(r)["name"], "kept");
  r = c->Get(("/api/v1/experiments?max_results=1&page_token=" + token).c_str());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body_of(r)["experiments"].size(), 1u);
}

TEST(Api, ADatabaseOfANewerSchemaOrOfSomethingElseIsRefused) {
  const fs::path dir = fresh_dir("schema");
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((dir / "results.sqlite").c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db,
                           "CREATE TABLE schema_version (version INTEGER NOT NULL, applied_at TEXT "
                           "NOT NULL); INSERT INTO schema_version VALUES (99, 'later');",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  ApiProcess api(dir);
  EXPECT_FALSE(api.up());
  EXPECT_EQ(api.process().wait(10.0), 2);
  EXPECT_NE(api.process().log().find("schema version 99, newer than this API's"), std::string::npos)
      << api.process().log();
  const fs::path other = fresh_dir("schema-other");
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((other / "results.sqlite").c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE mine (x);", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  ApiProcess refused(other);
  EXPECT_FALSE(refused.up());
  EXPECT_EQ(refused.process().wait(10.0), 2);
  EXPECT_NE(refused.process().log().find("not an activesense results database"), std::string::npos);
  EXPECT_EQ(count_rows((other / "results.sqlite").string(), "mine"), 0);
}

TEST(Api, FlagsHelpAndBadFlags) {
  const fs::path dir = fresh_dir("flags");
  const auto run = [&](std::vector<std::string> args) {
    ChildProcess p(ACTIVESENSE_API, args, (dir / "out.log").string());
    const int code = p.wait(20.0);
    return std::make_pair(code, p.log());
  };
  auto [code, log] = run({"--help"});
  EXPECT_EQ(code, 0);
  EXPECT_NE(log.find("--listen HOST:PORT"), std::string::npos);
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--listen", "nowhere"},
           {"--listen", "127.0.0.1:70000"},
           {"--threads", "0"},
           {"--max-body-bytes", "nan"},
           {"--learner-timeout-s", "-1"},
           {"--bogus"},
           {"--db", (dir / "no-such-dir" / "x.sqlite").string()},
       }) {
    auto [c, l] = run(args);
    EXPECT_EQ(c, 2) << args[0] << ": " << l;
    EXPECT_NE(l.find("activesense-api: "), std::string::npos) << l;
  }
}

// Found by a user's probe: httplib's SO_REUSEPORT let a second API start on a port in use (and
// take a share of the connections to an empty database), and nothing kept two APIs off one
// database. Both now refuse to start; the first serves on.
TEST(Api, ASecondApiOnTheSamePortOrDatabaseIsRefused) {
  const fs::path dir = fresh_dir("second");
  ApiProcess first(dir);
  ASSERT_TRUE(first.up());
  const fs::path other = fresh_dir("second-other");
  ChildProcess same_port(ACTIVESENSE_API,
                         {"--listen", "127.0.0.1:" + std::to_string(first.port()), "--db",
                          (other / "x.sqlite").string(), "--domain", "150"},
                         (other / "port.log").string());
  EXPECT_NE(same_port.wait(20.0), 0) << same_port.log();
  EXPECT_NE(same_port.log().find("cannot listen on 127.0.0.1:" + std::to_string(first.port())),
            std::string::npos)
      << same_port.log();
  ChildProcess same_db(ACTIVESENSE_API,
                       {"--listen", "127.0.0.1:0", "--db", first.db_path(), "--domain", "150"},
                       (other / "db.log").string());
  EXPECT_EQ(same_db.wait(20.0), 2) << same_db.log();
  EXPECT_NE(same_db.log().find("another activesense-api already uses the database"),
            std::string::npos)
      << same_db.log();
  auto r = first.client()->Get("/healthz");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

// Two Content-Length headers (a request-smuggling shape) are refused before the body is read,
// and nothing is stored.
TEST(Api, TwoContentLengthsAreRefusedAndStoreNothing) {
  ApiProcess api(fresh_dir("two-lengths"));
  ASSERT_TRUE(api.up());
  const std::string body = R"({"config": {}})";
  const int fd =
      raw_connection(api.port(),
                     "POST /api/v1/experiments HTTP/1.1\r\nHost: x\r\nContent-Type: "
                     "application/json\r\nContent-Length: " +
                         std::to_string(body.size()) + "\r\nContent-Length: 2\r\n\r\n" + body);
  ASSERT_GE(fd, 0);
  // The answer ends with the connection (Connection: close); it may come in several segments.
  timeval limit{10, 0};  // a server that kept it open would fail the test, not hang it
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &limit, sizeof limit);
  std::string answer;
  char chunk[4096];
  for (ssize_t n; (n = read(fd, chunk, sizeof chunk)) > 0;)
    answer.append(chunk, static_cast<std::size_t>(n));
  close(fd);
  EXPECT_EQ(answer.rfind("HTTP/1.1 400", 0), 0u) << answer;
  EXPECT_NE(answer.find("more than one Content-Length"), std::string::npos) << answer;
  EXPECT_EQ(count_rows(api.db_path(), "experiments"), 0);
}

}  // namespace
}  // namespace activesense::api_test
