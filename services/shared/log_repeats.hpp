// Which repeats of a log message are written: a peer that keeps failing repeats its message every
// second, so each distinct message is written the 1st, 10th, 100th, ... time with its count. The
// table of counted messages is bounded (Cyclone's messages carry peers' GUIDs, so a stream of new
// peers makes ever new ones): beyond kMaxDistinct, every further new message shares one overflow
// count and is written when that count reaches 1, 10, 100, ..., saying so. Memory stays under
// kMaxDistinct messages and the log grows by the powers of ten, never by the flood.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>

namespace activesense::service {

class LogRepeats {
 public:
  static constexpr std::size_t kMaxDistinct = 4096;
  struct Line {
    std::uint64_t count = 1;  // this message's (or, when overflow, the overflow's) count
    bool overflow = false;    // one of the messages beyond kMaxDistinct
  };
  // Whether this occurrence of `message` is written, and with which count.
  std::optional<Line> occurred(const std::string& message) {
    Line line;
    if (auto it = seen_.find(message); it != seen_.end()) {
      line.count = ++it->second;
    } else if (seen_.size() < kMaxDistinct) {
      seen_.emplace(message, 1);
    } else {
      line.count = ++overflow_;
      line.overflow = true;
    }
    for (std::uint64_t p = 1; p <= line.count; p *= 10)
      if (p == line.count) return line;
    return std::nullopt;
  }

 private:
  std::map<std::string, std::uint64_t> seen_;
  std::uint64_t overflow_ = 0;
};

// The line of a message that LogRepeats let through: the message and how often it occurred.
inline std::string counted_line(const std::string& message, const LogRepeats::Line& line) {
  if (line.overflow)
    return message + " (new message " + std::to_string(line.count) + " beyond the " +
           std::to_string(LogRepeats::kMaxDistinct) + " distinct ones counted; others not shown)";
  if (line.count > 1) return message + " (" + std::to_string(line.count) + " times)";
  return message;
}

}  // namespace activesense::service
