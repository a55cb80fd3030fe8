// Writing a file a robot may be reading at that moment: the bytes go to a temporary file in the
// same directory, are synced, and are renamed over the target, so a reader sees the old file or
// the whole new one, never a part.
#pragma once

#include <string>

#include "status/result.hpp"

namespace activesense::cli {

Status write_atomically(const std::string& path, const std::string& bytes);

}  // namespace activesense::cli
