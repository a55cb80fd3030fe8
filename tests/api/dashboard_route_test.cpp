// GET / and /dashboard/FILE of a real activesense-api over a dashboard directory of the test's own
// (with a symlink, a FIFO and a subdirectory planted in it): types, caching headers, 304, and
// hostile paths, methods, query strings and flags, each refused with a JSON error.
#include <sys/stat.h>

#include "api_harness.hpp"

namespace activesense::api_test {
namespace {

struct Dashboard {
  fs::path dir = fresh_dir("dashboard");
  fs::path files = dir / "files";
  fs::path chart = dir / "chart.min.js";
  Dashboard() {
    fs::create_directories(files / "sub");
    std::ofstream(files / "index.html") << "<!doctype html><title>t</title>";
    std::ofstream(files / "dashboard.js") << "'use strict';";
    std::ofstream(files / "dashboard.css") << "body{}";
    std::ofstream(files / "sub" / "inner.js") << "inner";
    std::ofstream(files / ".hidden.js") << "hidden";
    std::ofstream(files / "notes.txt") << "notes";
    std::ofstream(dir / "secret.js") << "outside";
    fs::create_symlink(dir / "secret.js", files / "link.js");
    // A FIFO: opened without O_NONBLOCK it would hold the server thread until a writer came.
    ::mkfifo((files / "pipe.js").c_str(), 0644);
    std::ofstream(chart) << "/* chart */";
  }
  std::vector<std::string> flags() const {
    return {"--dashboard-dir", files.string(), "--chart-js", chart.string()};
  }
};

void expect_json_error(const httplib::Result& r, int status, const std::string& code,
                       const std::string& what) {
  ASSERT_TRUE(r) << what;
  EXPECT_EQ(r->status, status) << what << ": " << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/json") << what;
  EXPECT_EQ(body_of(r).value("error_code", ""), code) << what << ": " << r->body;
}

TEST(Dashboard, ServesItsFilesWithTypesAndCachingHeaders) {
  Dashboard d;
  ApiProcess api(d.dir, d.flags());
  ASSERT_TRUE(api.up());
  auto c = api.client();
  const std::vector<std::pair<std::string, std::string>> files = {
      {"/", "text/html; charset=utf-8"},
      {"/dashboard/index.html", "text/html; charset=utf-8"},
      {"/dashboard/dashboard.js", "text/javascript; charset=utf-8"},
      {"/dashboard/dashboard.css", "text/css; charset=utf-8"},
      {"/dashboard/chart.js", "text/javascript; charset=utf-8"}};
  for (const auto& [path, type] : files) {
    auto r = c->Get(path.c_str());
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 200) << path;
    EXPECT_EQ(r->get_header_value("Content-Type"), type) << path;
    EXPECT_EQ(r->get_header_value("Cache-Control"), "no-cache") << path;
    EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff") << path;
    EXPECT_NE(r->get_header_value("Content-Security-Policy").find("default-src 'none'"),
              std::string::npos)
        << path;
    const std::string etag = r->get_header_value("ETag");
    EXPECT_EQ(etag.rfind("\"sha256-", 0), 0u) << path;
    auto again = c->Get(path.c_str(), {{"If-None-Match", etag}});
    ASSERT_TRUE(again);
    EXPECT_EQ(again->status, 304) << path;
    EXPECT_TRUE(again->body.empty());
  }
  EXPECT_EQ(c->Get("/dashboard/chart.js")->body, "/* chart */");
  auto head = c->Head("/");
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_TRUE(head->body.empty());
  // An edited file is served at once (read per request), with a new ETag.
  const std::string before = c->Get("/dashboard/dashboard.js")->get_header_value("ETag");
  std::ofstream(d.files / "dashboard.js") << "'use strict'; // v2";
  auto edited = c->Get("/dashboard/dashboard.js");
  EXPECT_EQ(edited->body, "'use strict'; // v2");
  EXPECT_NE(edited->get_header_value("ETag"), before);
}

TEST(Dashboard, HostilePathsMethodsAndQueriesGetJsonErrors) {
  Dashboard d;
  ApiProcess api(d.dir, d.flags());
  ASSERT_TRUE(api.up());
  auto c = api.client();
  // Not a file of the dashboard directory: 404 RESOURCE_DOES_NOT_EXIST (or, for paths that are
  // not one segment under /dashboard/, ENDPOINT_NOT_FOUND); never the file's bytes.
  const std::vector<std::pair<std::string, std::string>> missing = {
      {"/dashboard/nope.js", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/%2e%2e", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/..", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/.hidden.js", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/notes.txt", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/link.js", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/pipe.js", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/sub", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/a%00.js", "RESOURCE_DOES_NOT_EXIST"},
      {"/dashboard/%2fetc%2fpasswd", "ENDPOINT_NOT_FOUND"},
      {"/dashboard/..%2fsecret.js", "ENDPOINT_NOT_FOUND"},
      {"/dashboard/%2e%2e%2fsecret.js", "ENDPOINT_NOT_FOUND"},
      {"/dashboard/../secret.js", "ENDPOINT_NOT_FOUND"},
      {"/dashboard/sub/inner.js", "ENDPOINT_NOT_FOUND"},
      {"/dashboard//etc/passwd", "ENDPOINT_NOT_FOUND"},
      {"//etc/passwd", "ENDPOINT_NOT_FOUND"},
      {"/dashboard/", "ENDPOINT_NOT_FOUND"},
      {"/dashboard", "ENDPOINT_NOT_FOUND"},
      {"/index.html", "ENDPOINT_NOT_FOUND"},
      {"/dashboard/" + std::string(5000, 'a') + ".js", "RESOURCE_DOES_NOT_EXIST"},
  };
  for (const auto& [path, code] : missing) {
    auto r = c->Get(path.c_str());
    expect_json_error(r, 404, code, path.substr(0, 80));
    if (r) {
      EXPECT_EQ(r->body.find("outside"), std::string::npos) << path;
      EXPECT_LT(r->body.size(), 400u) << path;  // a huge name is not echoed whole
    }
  }
  // A request line beyond httplib's limit (8 KiB) is refused before routing.
  auto huge = c->Get(("/dashboard/" + std::string(20000, 'a') + ".js").c_str());
  ASSERT_TRUE(huge);
  EXPECT_GE(huge->status, 400);
  EXPECT_LT(huge->status, 500);
  EXPECT_EQ(huge->body.find("aaaaaaaaaaaaaaaaaaaaaaaaa"), std::string::npos);
  // Wrong methods: 405 with Allow.
  for (const std::string path : {"/", "/dashboard/dashboard.js"}) {
    for (const auto& r : {c->Post(path.c_str(), "", "application/json"), c->Delete(path.c_str()),
                          c->Put(path.c_str(), "{}", "application/json")}) {
      expect_json_error(r, 405, "METHOD_NOT_ALLOWED", path);
      if (r) {
        EXPECT_EQ(r->get_header_value("Allow"), "GET, HEAD") << path;
      }
    }
  }
  // Query strings: the dashboard keeps its state in the fragment, so any parameter is refused
  // like on every other route.
  for (const std::string path : {"/?x=1", "/?experiment=exp-1", "/dashboard/dashboard.js?v=2",
                                 "/dashboard/chart.js?a=1&a=2"})
    expect_json_error(c->Get(path.c_str()), 400, "INVALID_PARAMETER_VALUE", path);
  // The API's own routes are unchanged.
  EXPECT_EQ(c->Get("/api/v1/experiments")->status, 200);
}

TEST(Dashboard, WithoutItsFilesTheRoutesAre404AndBadFlagsExit2) {
  Dashboard d;
  // A dashboard directory with no index.html and a chart file that is gone.
  const fs::path empty = d.dir / "empty";
  fs::create_directories(empty);
  {
    ApiProcess api(d.dir, {"--dashboard-dir", empty.string(), "--chart-js", d.chart.string()});
    ASSERT_TRUE(api.up());
    fs::remove(d.chart);
    expect_json_error(api.client()->Get("/"), 404, "RESOURCE_DOES_NOT_EXIST", "/");
    expect_json_error(api.client()->Get("/dashboard/chart.js"), 404, "RESOURCE_DOES_NOT_EXIST",
                      "chart.js");
  }
  const auto run = [&](std::vector<std::string> args) {
    ChildProcess p(ACTIVESENSE_API, args, (d.dir / "flags.log").string());
    const int code = p.wait(20.0);
    return std::make_pair(code, p.log());
  };
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"--dashboard-dir", (d.dir / "no-such-dir").string()},
           {"--dashboard-dir", (d.files / "index.html").string()},
           {"--chart-js", (d.dir / "no-such.js").string()},
           {"--chart-js", d.files.string()},
           {"--dashboard-dir", d.files.string(), "--dashboard-dir", d.files.string()},
       }) {
    auto [code, log] = run(args);
    EXPECT_EQ(code, 2) << args[0] << " " << args[1] << ": " << log;
    EXPECT_NE(log.find("activesense-api: "), std::string::npos) << log;
  }
  auto [code, log] = run({"--help"});
  EXPECT_EQ(code, 0);
  EXPECT_NE(log.find("--dashboard-dir DIR"), std::string::npos);
}

}  // namespace
}  // namespace activesense::api_test
