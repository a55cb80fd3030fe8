// The lease scheduler: which worker runs which episode index of an experiment's current batch,
// until when. Pure bookkeeping with the time passed in (no clock, no DDS), so tests drive it with
// a fake clock. A worker is alive while its heartbeats keep coming (worker_timeout_s); a lease
// ends when its episode is stored, when its worker falls silent, or at its deadline (lease_s
// after the order was sent) even if the worker is still alive: then the indices are handed out
// again, and whichever copy arrives second is dropped by the store's key.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace activesense::learner {

class LeaseScheduler {
 public:
  using TimePoint = std::chrono::steady_clock::time_point;
  struct Settings {
    double worker_timeout_s = 3.0;  // a worker silent this long is gone; its leases end
    double lease_s = 60.0;          // an order not finished within this is re-issued
    int episodes_per_order = 2;
    // Orders a worker holds at once, so that it never waits for the next one.
    std::size_t orders_in_hand = 2;
  };
  struct Lease {
    std::string worker;
    std::uint64_t order_id = 0;
    TimePoint deadline;
  };
  // One experiment's leases in its current batch: episode index -> lease.
  using Leases = std::map<std::uint64_t, Lease>;
  struct Order {
    std::string worker;
    std::uint64_t order_id = 0;
    std::vector<std::uint64_t> indices;
  };

  // Order ids count up from first_order_id (make it differ across restarts: workers skip orders
  // they have seen).
  LeaseScheduler(Settings settings, std::uint64_t first_order_id)
      : settings_(settings), next_order_id_(first_order_id) {}

  // Order ids from here on are at least `floor`. A worker skips orders of an experiment below the
  // highest id it has seen for that experiment, from any learner (a re-claimed experiment changes
  // learners), so learners keep their ids near the wall clock's microseconds (the learner raises
  // the floor to it before each plan).
  void raise_order_ids(std::uint64_t floor) { next_order_id_ = std::max(next_order_id_, floor); }
  void heard_from(const std::string& worker, TimePoint now) { workers_[worker] = now; }
  bool alive(const std::string& worker, TimePoint now) const;

  // Ends the leases of silent workers and those past their deadline.
  void expire(Leases& leases, TimePoint now);
  // The lease of `index` ends (its episode is stored, or was lost and is open again), and its
  // order too when it was the order's last open index. On the ingest path: one map look-up when
  // nothing was leased.
  void end_lease(Leases& leases, std::uint64_t index);
  // Ends every lease (a batch completed, or the experiment ended).
  void release_all(Leases& leases);

  // Orders for the lowest open indices in [from, end) (neither stored nor leased): at most one
  // per live worker with room for another, for the workers `reachable` accepts. Nothing is leased
  // until sent() says the order went out.
  std::vector<Order> plan(const Leases& leases, std::uint64_t from, std::uint64_t end,
                          const std::function<bool(std::uint64_t)>& stored, TimePoint now,
                          const std::function<bool(const std::string&)>& reachable);
  void sent(Leases& leases, const Order& order, TimePoint now);

  // Orders the worker holds (for tests and operators).
  std::size_t orders_held(const std::string& worker) const;

 private:
  Settings settings_;
  std::uint64_t next_order_id_;
  std::map<std::string, TimePoint> workers_;             // last heartbeat
  std::map<std::string, std::set<std::uint64_t>> busy_;  // worker -> outstanding order ids
};

}  // namespace activesense::learner
