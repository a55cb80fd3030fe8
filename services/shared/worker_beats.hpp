// Workers' heartbeats, read so that no identity can displace another's liveness. The Heartbeat
// topic keeps the last sample per key (process_id) in a reader's cache, and the key is whatever
// the writer puts in it: in one reader of every worker's partition (activesense.worker.*),
// worker-0 writing beats keyed "worker-1" replaces worker-1's unread beat, and the reader then
// refuses the forgery (wrong partition) with worker-1's real beat gone: flooded, worker-1 looked
// dead. So each worker partition that has a writer gets a reader of its own, which only that
// partition's writers match (in the secure mode: only that worker's identity, by its permissions)
// and whose cache no one else can touch. The one reader of every partition stays, to discover
// the writers (its matched publications) and to hear a worker before its own reader is matched;
// beats it holds from a worker that has a reader of its own are left to that reader, so each beat
// is handled once. Keying the instance by the writer instead is impossible (the key is sample
// data, chosen by the writer), and liveness from the matched writer alone would lag by the
// participant lease (seconds) and lose episodes_done. Each key a writer invents stays in a
// reader's cache while that writer lives, taken or not (the review of #17: 200,000 invented keys
// held 160 MB), so the readers keep a bounded number of keys: a worker's own reader a few (an
// honest worker beats under one key, its id), the shared reader twice the workers with readers
// of their own; samples of further keys are dropped, which costs an honest worker nothing once
// its own reader is up. Main thread only; the partition table is shared with the readers'
// matched listeners.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>

#include "wire/messages.hpp"
#include "wire/topics.hpp"

namespace activesense::service {

class WorkerBeats {
 public:
  // Workers with a reader of their own, at most: beyond, a worker is read through the shared
  // reader alone (and can be displaced there), and overflowed() says so. In the secure mode the
  // writers are bounded by the identities; without it anyone may open partitions.
  static constexpr std::size_t kMaxWorkerReaders = 1024;
  // Keys (process ids) each reader keeps at most.
  static constexpr std::int32_t kOwnReaderKeys = 4;
  static constexpr std::int32_t kSharedReaderKeys = 2 * static_cast<std::int32_t>(kMaxWorkerReaders);
  using OnBeat = std::function<void(const activesense_msg_Heartbeat&, const std::string& sender)>;

  static Result<WorkerBeats> open(dds::Participant& p) {
    WorkerBeats b;
    b.participant_ = &p;
    b.partitions_ = std::make_unique<dds::WriterPartitions>();
    auto all = dds::open_reader<activesense_msg_Heartbeat>(p, {}, wire::kWorkerPartitions,
                                                           b.partitions_.get(), kSharedReaderKeys);
    if (!all) return Result<WorkerBeats>::failure(all.error());
    b.all_ = std::move(all.value());
    return b;
  }

  // The reader of every worker's partition (for a wait set: it sees every beat first).
  dds_entity_t get() const { return all_.get(); }
  // The workers that have a reader of their own.
  std::set<std::string> workers() const {
    std::set<std::string> w;
    for (const auto& [id, r] : own_) w.insert(id);
    return w;
  }
  bool overflowed() const { return overflowed_; }
  // The writers that the worker's own reader matches (0 without one).
  int matched_writers(const std::string& worker) const {
    const auto it = own_.find(worker);
    dds_subscription_matched_status_t s{};
    if (it == own_.end() || dds_get_subscription_matched_status(it->second.get(), &s) < 0) return 0;
    return static_cast<int>(s.current_count);
  }

  // Hands every beat taken to on_beat with its sender: the worker whose partition its writer is
  // in ("" for none). The caller decides what a beat whose claim differs from its sender means.
  // Returns a failure when a worker's reader cannot be opened (the worker is then read through
  // the shared reader); beats are taken all the same.
  Status take(const OnBeat& on_beat) {
    Status opened = follow_writers();
    const auto sender_of = [&](dds_entity_t reader, const dds_sample_info_t& info) {
      const auto p = partitions_->find(reader, info.publication_handle);
      return p ? wire::worker_of_partition(*p) : std::string();
    };
    // A bounded number of rounds: a flood cannot keep the caller here.
    constexpr int kMax = 256, kRounds = 16;
    for (int round = 0; round < kRounds; ++round) {
      const int n = all_.take(
          [&](const activesense_msg_Heartbeat& m, const dds_sample_info_t& info) {
            const std::string sender = sender_of(all_.get(), info);
            if (own_.count(sender) == 0) on_beat(m, sender);
          },
          kMax);
      if (n < kMax) break;
    }
    // Not a structured binding: clang 14 (the fuzz build) cannot capture one in the lambda.
    for (auto& entry : own_) {
      auto& reader = entry.second;
      for (int round = 0; round < kRounds; ++round) {
        const int n = reader.take(
            [&](const activesense_msg_Heartbeat& m, const dds_sample_info_t& info) {
              on_beat(m, sender_of(reader.get(), info));
            },
            kMax);
        if (n < kMax) break;
      }
    }
    return opened;
  }

 private:
  WorkerBeats() = default;

  // One reader per worker partition with a matched writer, none for a partition without: read
  // again whenever the shared reader's matches change.
  Status follow_writers() {
    dds_subscription_matched_status_t s{};
    if (dds_get_subscription_matched_status(all_.get(), &s) < 0) return ok_status();
    if (s.total_count == seen_total_ && s.current_count == seen_current_) return ok_status();
    seen_total_ = s.total_count;
    seen_current_ = s.current_count;
    std::set<std::string> live;
    for (const dds_instance_handle_t h : dds::WriterPartitions::matched(all_.get()))
      if (const auto p = partitions_->find(all_.get(), h))
        if (std::string w = wire::worker_of_partition(*p); !w.empty()) live.insert(std::move(w));
    for (auto it = own_.begin(); it != own_.end();)
      it = live.count(it->first) ? std::next(it) : own_.erase(it);
    Status result = ok_status();
    for (const std::string& w : live) {
      if (own_.count(w)) continue;
      if (own_.size() >= kMaxWorkerReaders) {
        // Said to the caller (who logs it, throttled) each time the writers change while over.
        overflowed_ = true;
        result = error_status("worker '" + w + "' and others beyond the " +
                              std::to_string(kMaxWorkerReaders) +
                              " workers with a heartbeat reader of their own are read through "
                              "the shared reader alone, where another worker's beats can displace "
                              "theirs");
        break;
      }
      auto r = dds::open_reader<activesense_msg_Heartbeat>(
          *participant_, {}, wire::worker_partition(w), partitions_.get(), kOwnReaderKeys);
      if (!r) {
        result = error_status("heartbeats of worker '" + w + "': " + r.error());
        seen_total_ = 0;  // tried again at the next take
        continue;
      }
      own_.emplace(w, std::move(r.value()));
    }
    return result;
  }

  dds::Participant* participant_ = nullptr;
  // Declared before the readers that record into it; on the heap, so a moved WorkerBeats keeps
  // the address the readers' listeners hold.
  std::unique_ptr<dds::WriterPartitions> partitions_;
  dds::Reader<activesense_msg_Heartbeat> all_;                         // wire::kWorkerPartitions
  std::map<std::string, dds::Reader<activesense_msg_Heartbeat>> own_;  // per worker partition
  std::uint32_t seen_total_ = 0, seen_current_ = 0;
  bool overflowed_ = false;
};

}  // namespace activesense::service
