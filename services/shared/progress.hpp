// A progress bar on stderr for long commands: a bar, counts, the elapsed time, an estimate of the
// time left and a short note. Redraws at most ten times a second; one line when stderr is a file.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <string>

namespace activesense::cli {

class ProgressBar {
 public:
  ProgressBar(std::string label, long total)
      : label_(std::move(label)), total_(total > 0 ? total : 1), tty_(isatty(STDERR_FILENO)) {}

  void update(long done) {
    std::lock_guard lock(mutex_);
    done_ = done;
    const auto now = std::chrono::steady_clock::now();
    if (tty_ && now - last_draw_ < std::chrono::milliseconds(100) && done_ < total_) return;
    last_draw_ = now;
    if (tty_) draw(now);
  }
  void set_note(std::string note) {
    std::lock_guard lock(mutex_);
    note_ = std::move(note);
    const auto now = std::chrono::steady_clock::now();
    if (tty_)
      draw(now);
    else
      std::cerr << label_ << ": " << note_ << '\n';
  }
  void finish() {
    std::lock_guard lock(mutex_);
    if (tty_) std::cerr << '\n';
  }

 private:
  void draw(std::chrono::steady_clock::time_point now) {
    const double fraction = static_cast<double>(done_) / total_;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double left = fraction > 0 ? elapsed * (1.0 - fraction) / fraction : 0.0;
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    char line[256];
    std::snprintf(line, sizeof line, "\r%s [%s%s] %ld/%ld  %.0f s, ~%.0f s left  ", label_.c_str(),
                  std::string(filled, '#').c_str(), std::string(kWidth - filled, '.').c_str(),
                  done_, total_, elapsed, left);
    std::cerr << line << note_ << "\033[K" << std::flush;
  }

  std::string label_;
  long total_;
  long done_ = 0;
  bool tty_;
  std::string note_;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace activesense::cli
