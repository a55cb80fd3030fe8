// The learner's inbox: episodes taken on Cyclone's receive thread wait here for the main thread,
// which owns the store. The ingest hot path (scripts/bench_services `ingest` measures it): the
// receive thread takes each sample as Cyclone holds it (its serialised form, read in place),
// checks it there, and wakes the main thread once per burst rather than once per sample (the
// waitset path cost twice the CPU per episode and contended for the reader's lock). Bounded: when
// full, samples stay in the reader and the main thread takes them itself.
#pragma once

#include <chrono>
#include <cstddef>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "activesense.h"
#include "dds/dds.hpp"
#include "dds/received_cdr.hpp"
#include "status/result.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

namespace activesense::learner {

class Inbox {
 public:
  // A received sample and its check (wire::decode_episode), made on the thread that took it:
  // the receive thread has just received the sample and reads it from its own cache, and the
  // main thread (the one that stores) is spared the pass.
  //
  // The sample is taken as Cyclone holds it (dds_takecdr) and read in place
  // (wire::view_episode_cdr): Cyclone's copy into a sample of ours and its allocations for it
  // (dds_take was 16 % of the learner's CPU profile) are spared; the store writes the arrays
  // from Cyclone's buffer. What the view cannot read (another byte order or encoding) Cyclone
  // deserialises into `sample` as before.
  struct Arrival {
    explicit Arrival(const dds_topic_descriptor_t* d) : sample(d) {}
    dds::ReceivedCdr cdr;                     // the sample as received, until recycle()
    activesense_msg_EpisodeResult message{};  // views into cdr, or sample.value's
    dds::OwnedSample<activesense_msg_EpisodeResult> sample;  // only when Cyclone deserialised it
    std::optional<Result<wire::EpisodeView>> decoded;        // views into message
    // The worker whose partition the sample came in (wire::worker_partition; in the secure mode
    // the identity that sent it); empty when it came from no worker's partition.
    std::string sender;
  };
  // While episodes stream in, the main thread takes them every kDrainEvery, or at once when
  // kWakeBatch are waiting.
  static constexpr auto kDrainEvery = std::chrono::milliseconds(4);
  static constexpr std::size_t kWakeBatch = 64;
  // The most samples that exist at once (arrived, being stored, or spare): a fixed pool, never
  // freed while the learner runs. Freeing the surplus after a burst and making new ones for the
  // next (malloc on the receive thread, free on the main thread; 10,700 made per 200,000
  // episodes) showed as heap growth and page faults on the receive thread; the fixed pool took
  // ~10 % off its CPU per episode and ~15 % off the main thread's.
  static constexpr std::size_t kEpisodes = 4096;
  // A recycled sample keeps its arrays only up to this size (a default 90 s episode, 180
  // decisions, takes about 30 kB): Cyclone grows a reused sample's arrays for a long episode and
  // never shrinks them, so without the bound a sender of episodes at the wire's transition limit
  // could leave every pooled sample holding ~160 MB. Its two strings likewise (an id longer than
  // the wire allows is refused only after Cyclone grew the sample's string for it).
  static constexpr std::size_t kKeptArrayBytes = 64 * 1024;

  // `wake` is raised when the main thread should look; it must outlive the inbox's use, and be
  // set before the reader whose listener calls take() exists.
  void set_wake(const dds::GuardCondition* wake) { wake_ = wake; }

  // Takes what the reader holds into the inbox (the receive thread's listener; the main thread
  // too, for a backlog).
  void take(dds_entity_t reader);

  // The main thread's share: what arrived since the last call (taking the reader's backlog, or
  // after a quiet spell anything the listener missed, first). Its samples stay valid until
  // recycle(); the store reads their arrays in place until then.
  const std::vector<std::unique_ptr<Arrival>>& collect(dds_entity_t reader, bool timed_out);
  // Hands the main thread's share back as spares, whose buffers Cyclone reuses (those within
  // kKeptArrayBytes).
  void recycle();
  // The bytes the spares' arrays hold (their capacity, not their length). A spare holds no
  // serialised sample: recycle() releases it on the main thread. (Released on the receive thread
  // when it reused the spare instead, it cost that thread, the pipeline's serial stage, 0.2 us
  // more per episode than the main thread saved: 6 rounds.)
  std::size_t spare_array_bytes();
  // Samples Cyclone deserialised because wire::view_episode_cdr could not read them in place.
  std::size_t deserialised() {
    std::lock_guard lock(mutex_);
    return deserialised_;
  }

  Inbox() = default;
  Inbox(const Inbox&) = delete;
  Inbox& operator=(const Inbox&) = delete;
  // Releases the samples it holds; the participant must still exist (the reader may be gone).
  ~Inbox();

  // The table of the episode reader's writers: the reader is made with it (open_reader's
  // `senders`), so each writer's partition is recorded when it is matched and a sample of a
  // writer gone since still names its sender.
  dds::WriterPartitions& senders() { return writers_; }

  // The main thread's last look found nothing: it may sleep longer.
  bool quiet() {
    std::lock_guard lock(mutex_);
    return quiet_;
  }

 private:
  const dds::GuardCondition* wake_ = nullptr;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Arrival>> arrived_;
  std::vector<std::unique_ptr<Arrival>> spare_;
  std::size_t made_ = 0;  // samples in existence: arrived, spare, or the main thread's share
  bool backlog_ = false;  // the reader still holds samples the inbox had no room for
  bool quiet_ = true;     // the main thread's last look found nothing: wake it on an arrival
  bool woken_ = false;    // raised since the main thread's last look
  std::size_t deserialised_ = 0;
  // The episode type, referenced from the first sample on: held samples outlive the reader.
  ddsi_sertype* type_ = nullptr;
  std::vector<std::unique_ptr<Arrival>> handling_;  // the main thread's share
  // The sender of a sample by its writer (under mutex_): per sample one look-up in a table of the
  // writers seen and a short string copy; per writer one discovery read.
  const std::string& sender_of(dds_entity_t reader, dds_instance_handle_t writer);
  dds::WriterPartitions writers_;
  std::map<dds_instance_handle_t, std::string> senders_;
  std::string unknown_;  // the empty sender of a writer not (or no longer) matched
};

}  // namespace activesense::learner
