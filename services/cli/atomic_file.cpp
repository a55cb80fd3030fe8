// Atomic file replacement; see atomic_file.hpp.
#include "atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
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

}  // namespace activesense::cli
