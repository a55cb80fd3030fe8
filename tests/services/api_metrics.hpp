// The API's /metrics as a test reads it, for tests that start the API through the service harness.
// Included after service_harness.hpp: one of the headers httplib includes defines a name Eigen's
// products use, so Eigen (through the harness) comes first.
#pragma once

#include <httplib.h>

#include <fstream>
#include <string>

#include "service_harness.hpp"

namespace activesense::service_test {

// /metrics (open without a token) of the API whose port file is in the fixture; empty when it
// cannot be read.
inline std::string api_metrics(const Fixture& f) {
  std::ifstream in(f.path("api.port"));
  int port = 0;
  if (!(in >> port) || port <= 0) return {};
  httplib::Client c("127.0.0.1", port);
  c.set_connection_timeout(5, 0);
  const auto r = c.Get("/metrics");
  return r && r->status == 200 ? r->body : std::string();
}

}  // namespace activesense::service_test
