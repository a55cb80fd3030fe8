// Atomic file replacement; see atomic_file.hpp.
#include "atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

namespace activesense::cli {

Status write_atomically(const std::string& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  // Appended piece by piece: GCC 12 warns a false -Wrestrict on "." + name + "..." here.
  std::string tmp_name(1, '.');
  tmp_name.append(target.filename().string()).append(".tmp-XXXXXX");
  std::string tmp = (dir / tmp_name).string();
  const int fd = mkstemp(tmp.data());
  if (fd < 0)
    return error_status(
        "cannot create a temporary file next to " + path + ": " + std::strerror(errno),
        ErrorKind::kUnavailable);
  const auto fail = [&](const std::string& what) {
    const std::string why = std::strerror(errno);
    close(fd);
    unlink(tmp.c_str());
    return error_status(what + " " + path + ": " + why, ErrorKind::kUnavailable);
  };
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return fail("cannot write");
    written += static_cast<std::size_t>(n);
  }
  if (fchmod(fd, 0644) != 0 || fsync(fd) != 0) return fail("cannot write");
  if (close(fd) != 0) {
    unlink(tmp.c_str());
    return error_status("cannot write " + path + ": " + std::strerror(errno),
                        ErrorKind::kUnavailable);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    unlink(tmp.c_str());
    return error_status("cannot rename the temporary file to " + path + ": " + why,
                        ErrorKind::kUnavailable);
  }
  return ok_status();
}

int remove_stale_temporaries(const std::string& path, double min_age_s) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  std::string prefix(1, '.');  // piece by piece, as above (GCC 12's false -Wrestrict)
  prefix.append(target.filename().string()).append(".tmp-");
  std::error_code ec;
  int removed = 0;
  const auto now = fs::file_time_type::clock::now();
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    // mkstemp's suffix is exactly six characters.
    if (name.size() != prefix.size() + 6 || name.compare(0, prefix.size(), prefix) != 0) continue;
    std::error_code e2;
    if (!it->is_regular_file(e2) || e2) continue;
    const auto written = it->last_write_time(e2);
    if (e2 || std::chrono::duration<double>(now - written).count() < min_age_s) continue;
    if (fs::remove(it->path(), e2) && !e2) ++removed;
  }
  return removed;
}

}  // namespace activesense::cli
