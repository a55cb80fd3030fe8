// The fuzz input as a file on disk, for the readers that take a path (configuration, policy):
// they are fuzzed through the very code a user's file goes through (size checks, reading, parsing).
// One file per process, rewritten per input, removed at exit.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>

namespace activesense::fuzz {

class InputFile {
 public:
  explicit InputFile(const std::string& name) {
    const char* dir = std::getenv("TMPDIR");
    path_ = std::string(dir && *dir ? dir : "/tmp") + "/activesense-fuzz-" + name + "-" +
            std::to_string(::getpid()) + ".json";
  }
  ~InputFile() { ::unlink(path_.c_str()); }
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  const std::string& write(const std::uint8_t* data, std::size_t size) {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    return path_;
  }

 private:
  std::string path_;
};

}  // namespace activesense::fuzz
