// The dashboard's static files (GET /, GET /dashboard/FILE), read from one directory on disk with
// no way out of it: a name is one path segment of [A-Za-z0-9._-] not starting with a dot, with a
// known extension, opened relative to the directory with O_NOFOLLOW (a symlink is not served).
// The chart library is one file named by the operator (Debian's libjs-chart.js), served as
// /dashboard/chart.js.
#pragma once

#include <string>

#include "status/result.hpp"

namespace activesense::api {

struct DashboardFiles {
  std::string dir;            // empty: no dashboard (every file is a 404)
  std::string chart_js_path;  // served as /dashboard/chart.js
};

struct DashboardFile {
  std::string bytes;
  std::string content_type;
};

// The file `name` (as in the URL, after percent-decoding); kNotFound for anything not served.
Result<DashboardFile> read_dashboard_file(const DashboardFiles& files, const std::string& name);

// The default directory: PREFIX/share/activesense/dashboard next to an installed binary, else the
// source tree's services/api/dashboard; empty when neither exists.
std::string default_dashboard_dir();

}  // namespace activesense::api
