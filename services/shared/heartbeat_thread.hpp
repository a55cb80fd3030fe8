// Liveness from a thread of its own: a worker inside a long episode and a learner inside a long
// LSPI solve or a replay must not look dead to those who judge silence (the learner's worker
// timeout, the API's learner timeout). Beats every interval until dropped; a beat that cannot be
// written is logged, and the next one tries again.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "wire/messages.hpp"
#include "wire/topics.hpp"

namespace activesense::service {

class HeartbeatThread {
 public:
  using Clock = std::chrono::steady_clock;
  // `episodes_done` is read at each beat; `log` receives the reason of a beat that failed.
  HeartbeatThread(const dds::Writer<activesense_msg_Heartbeat>& out, std::string id,
                  wire::Role role, double interval_s,
                  const std::atomic<std::uint64_t>& episodes_done,
                  std::function<void(const std::string&)> log)
      : out_(out),
        id_(std::move(id)),
        role_(role),
        interval_(
            std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(interval_s))),
        episodes_done_(episodes_done),
        log_(std::move(log)),
        thread_([this] { loop(); }) {}
  HeartbeatThread(const HeartbeatThread&) = delete;
  HeartbeatThread& operator=(const HeartbeatThread&) = delete;
  ~HeartbeatThread() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }

 private:
  void loop() {
    std::uint64_t beat = 0;
    std::unique_lock lock(mutex_);
    while (!stopping_) {
      try {
        const wire::Heartbeat hb{id_, role_, ++beat, episodes_done_.load()};
        if (Status s = out_.write(wire::to_message(hb)); !s) log_("heartbeat: " + s.error());
      } catch (const std::exception&) {
        // Out of memory for a string: the next beat may do; an escape would end the process.
      }
      wake_.wait_for(lock, interval_, [this] { return stopping_; });
    }
  }
  const dds::Writer<activesense_msg_Heartbeat>& out_;
  const std::string id_;
  const wire::Role role_;
  const Clock::duration interval_;
  const std::atomic<std::uint64_t>& episodes_done_;
  const std::function<void(const std::string&)> log_;
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;  // last: starts once everything it reads is in place
};

}  // namespace activesense::service
