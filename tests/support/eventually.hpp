// Waiting in a test for what other threads or processes make true: poll_until(done, seconds, poll)
// calls done() every `poll` until it returns true (then true) or `seconds` have passed (then
// false, after one last call). The bound is against a hanging test, not a speed requirement.
// A test file names its own bound and interval once, as `eventually` (files that poll an HTTP API
// poll slower than those that poll a DDS reader):
//   constexpr testing_support::Eventually eventually{30, std::chrono::milliseconds(10)};
//   ASSERT_TRUE(eventually([&] { return reader.matched() > 0; }));       // within 30 s
//   ASSERT_TRUE(eventually([&] { return done(); }, 5));                  // within 5 s
#pragma once

#include <chrono>
#include <thread>

namespace activesense::testing_support {

template <class F>
bool poll_until(F&& done, double seconds, std::chrono::milliseconds poll) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (!done()) {
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(poll);
  }
  return true;
}

struct Eventually {
  double seconds;
  std::chrono::milliseconds poll;

  template <class F>
  bool operator()(F&& done) const {
    return poll_until(done, seconds, poll);
  }
  template <class F>
  bool operator()(F&& done, double within_seconds) const {
    return poll_until(done, within_seconds, poll);
  }
};

}  // namespace activesense::testing_support
