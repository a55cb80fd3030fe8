// See dashboard_files.hpp.
#include "dashboard_files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cctype>
#include <filesystem>

namespace activesense::api {
namespace {

constexpr std::size_t kMaxNameBytes = 64;
constexpr off_t kMaxFileBytes = off_t{4} << 20;

struct Extension {
  const char* suffix;
  const char* content_type;
};
constexpr std::array<Extension, 6> kExtensions = {{
    {".html", "text/html; charset=utf-8"},
    {".js", "text/javascript; charset=utf-8"},
    {".css", "text/css; charset=utf-8"},
    {".svg", "image/svg+xml"},
    {".png", "image/png"},
    {".ico", "image/x-icon"},
}};

Result<DashboardFile> not_found(const std::string& name) {
  const std::string shown = name.size() > 64 ? name.substr(0, 64) + "..." : name;
  return Result<DashboardFile>::failure("no dashboard file '" + shown + "'", ErrorKind::kNotFound);
}

const char* content_type_of(const std::string& name) {
  for (const Extension& e : kExtensions) {
    const std::string suffix = e.suffix;
    if (name.size() > suffix.size() &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      return e.content_type;
  }
  return nullptr;
}

bool is_plain_name(const std::string& name) {
  if (name.empty() || name.size() > kMaxNameBytes || name[0] == '.') return false;
  for (const char c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-')
      return false;
  return true;
}

// Reads a regular file of bounded size from an open descriptor, which it closes.
Result<std::string> read_all(int fd, const std::string& name) {
  struct stat st {};
  if (fd < 0 || ::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode) || st.st_size > kMaxFileBytes) {
    if (fd >= 0) ::close(fd);
    return Result<std::string>::failure("no dashboard file '" + name + "'", ErrorKind::kNotFound);
  }
  std::string bytes(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::read(fd, bytes.data() + got, bytes.size() - got);
    if (n <= 0) break;
    got += static_cast<std::size_t>(n);
  }
  ::close(fd);
  bytes.resize(got);
  return bytes;
}

}  // namespace

Result<DashboardFile> read_dashboard_file(const DashboardFiles& files, const std::string& name) {
  if (name == "chart.js") {
    if (files.chart_js_path.empty()) return not_found(name);
    auto bytes =
        read_all(::open(files.chart_js_path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC), name);
    if (!bytes) return bytes.error_value();
    return DashboardFile{std::move(bytes.value()), "text/javascript; charset=utf-8"};
  }
  const char* type = content_type_of(name);
  if (files.dir.empty() || !is_plain_name(name) || type == nullptr) return not_found(name);
  const int dir_fd = ::open(files.dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd < 0) return not_found(name);
  const int fd = ::openat(dir_fd, name.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  ::close(dir_fd);
  auto bytes = read_all(fd, name);
  if (!bytes) return not_found(name);
  return DashboardFile{std::move(bytes.value()), type};
}

std::string default_dashboard_dir() {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share/activesense/dashboard";
    if (fs::is_directory(installed, ec)) return installed.string();
  }
  const fs::path source = ACTIVESENSE_DASHBOARD_SOURCE_DIR;
  if (fs::is_directory(source, ec)) return source.string();
  return "";
}

}  // namespace activesense::api
