// Writing a file a robot may be reading at that moment: the bytes go to a temporary file in the
// same directory, are synced, and are renamed over the target, so a reader sees the old file or
// the whole new one, never a part.
#pragma once

#include <string>

#include "status/result.hpp"

namespace activesense::cli {

Status write_atomically(const std::string& path, const std::string& bytes);

// Removes temporary files write_atomically left beside `path` when its process was killed
// mid-write (".NAME.tmp-XXXXXX"), if older than `min_age_s`: a write takes milliseconds, so an
// older one belongs to no writer still running. Returns how many it removed.
int remove_stale_temporaries(const std::string& path, double min_age_s);

}  // namespace activesense::cli
