// The only door to Cyclone DDS (C API), transport only: a domain configured from flags (network
// interface, unicast peers, participant cap), RAII handles, typed writers and readers over
// idlc-generated types (optionally in a partition of their own; readers optionally with a
// receive-thread listener that takes into application-owned samples), guard conditions, and QoS
// presets named for their use. It knows no message: which type travels on which topic with which
// QoS, and what a sample means, is common/wire's (wire/topics.hpp specialises Topic<T>). The
// optional secure mode (DDS Security with Cyclone's plugins) is configured here too, and Cyclone's
// log can be routed to the service's. Links only Cyclone, OpenSSL (to read an identity before
// Cyclone does) and common/status. Services never call dds_* themselves.
#pragma once

#include <dds/dds.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "status/result.hpp"

namespace activesense::dds {

// DDS Security (the OMG specification, Cyclone's builtin plugins): the files of one role as
// scripts/make-certs lays them out in DIR/api, DIR/learner, DIR/workers/ID. Empty `dir`: none.
struct SecurityOptions {
  std::string dir;   // identity_ca.pem, cert.pem, key.pem, permissions_ca.pem, governance.p7s,
                     // permissions.p7s
  std::string role;  // what the service is (api, learner, worker): cert.pem's OU must say so
  // Where libdds_security_{auth,ac,crypto}.so are; empty: next to libddsc (Debian keeps them in
  // its libddsc0debian/ subdirectory), else the loader's search path.
  std::string plugin_dir;
  // Who the service is within its role: cert.pem's CN must say so (a worker's id); empty: any.
  std::string identity;
  bool enabled() const { return !dir.empty(); }
};
inline constexpr const char* kSecurityFiles[] = {"identity_ca.pem", "cert.pem",
                                                 "key.pem",         "permissions_ca.pem",
                                                 "governance.p7s",  "permissions.p7s"};

struct DomainOptions {
  std::uint32_t domain_id = 0;
  std::string interface = "lo";    // network interface to bind (always set: see platform notes)
  std::vector<std::string> peers;  // unicast peers; empty: multicast discovery (or lo's unicast)
  int max_participants_per_host = 64;
  // Flow control of the reliable streams. A writer may have write_window_bytes unacknowledged
  // in flight and resumes once half of it is acknowledged; the socket receive buffer asked for
  // is receive_buffer_bytes (the OS may grant less; Linux caps it at net.core.rmem_max).
  // Cyclone's defaults (a window growing from 30 kB to 500 kB that resumes only at 1 kB, and a
  // 1 MiB buffer) let a worker's episode stream stop and wait for each acknowledgement: with these
  // the learner ingested 18 % more (median of five interleaved rounds, scripts/bench). The window
  // alone did nothing and the buffer alone did nothing: a window larger than the buffer loses
  // datagrams to it.
  std::uint64_t write_window_bytes = 2'000'000;
  std::uint64_t receive_buffer_bytes = 4u << 20;
  // An operator's Cyclone configuration file (deploy/cyclonedds/unicast.xml), read by Cyclone after
  // the settings above: its values win, its lists (Peers) add to theirs, and it may use ${ENV}.
  // Cyclone ignores CYCLONEDDS_URI once a domain is created with a configuration, so this is the
  // one way in. With a file and an empty `interface`, the file (or Cyclone) picks the interface:
  // two NetworkInterface elements would make Cyclone use both.
  std::string config_file;
  SecurityOptions security;
};

// Where a domain's traffic goes, for logs: the interface, and the configuration file if any.
std::string network_text(const DomainOptions& o);

// The Cyclone XML configuration these options stand for. The interface and peers are pasted into
// it as attribute text, so they must first pass the checks below (Participant::create applies
// them too).
std::string cyclone_config(const DomainOptions& options);

// An interface name or address as Cyclone takes it: 1-64 of [A-Za-z0-9_.:-] (Linux names, IPv4 and
// IPv6 addresses). Anything else could be markup in the generated XML.
Status check_interface_name(const std::string& name);
// A unicast peer: host, host:port, [IPv6] or [IPv6]:port; a host is 1-253 of [A-Za-z0-9_.-] (a
// name or an IPv4 address), an IPv6 address 2-45 of [0-9A-Fa-f:.], a port 1-65535.
Status check_peer_address(const std::string& peer);
// The security files of a role: each present, a regular readable file under 1 MiB, the
// directory absolute or made so, cert.pem's subject OU equal to `role` and CN to `identity`
// (when set), cert.pem issued by identity_ca.pem, and key.pem the private key of cert.pem (read
// with OpenSSL; Cyclone's own check at participant creation says only "Error"). Names the file
// and what is wrong.
Status check_security_options(const SecurityOptions& security);
// The CN of DIR/cert.pem: the identity's name (api, learner, or a worker's id).
Result<std::string> identity_name(const std::string& dir);
// The checks above over the options, naming the offending value.
Status check_domain_options(const DomainOptions& options);

// What Cyclone logs (warnings and errors; with DDS Security: failed handshakes, refused remote
// endpoints) goes to `sink` instead of stderr, for the process's lifetime or until the returned
// guard is dropped. Cyclone has one log sink per process; the last guard made wins. Messages come
// from Cyclone's threads: the sink must be thread-safe.
class LogSink {
 public:
  explicit LogSink(std::function<void(const std::string&)> sink);
  ~LogSink();
  LogSink(const LogSink&) = delete;
  LogSink& operator=(const LogSink&) = delete;

 private:
  std::function<void(const std::string&)> sink_;
};

// An owned DDS entity, deleted (with its children) when dropped.
class Handle {
 public:
  Handle() = default;
  explicit Handle(dds_entity_t h) : h_(h) {}
  Handle(Handle&& o) noexcept : h_(o.h_) { o.h_ = 0; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) reset(), h_ = o.h_, o.h_ = 0;
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  dds_entity_t get() const { return h_; }
  void reset() {
    if (h_ > 0) dds_delete(h_);
    h_ = 0;
  }

 private:
  dds_entity_t h_ = 0;
};

enum class QosPreset {
  kLatestState,  // reliable, transient-local, keep last 1 per key: policies, statuses, experiments
  kReliableAll,  // reliable, keep all, writers block briefly when readers lag: orders
  kBulkStream,   // kReliableAll, and writes share datagrams until Writer::flush(): episodes
  kLiveness,     // best effort, keep last 1 per key: heartbeats
};

class Participant {
 public:
  static Result<std::unique_ptr<Participant>> create(const DomainOptions& options);
  dds_entity_t get() const { return participant_.get(); }
  // The topic of that name and type (created once per participant).
  Result<dds_entity_t> topic(const dds_topic_descriptor_t* descriptor, const std::string& name,
                             QosPreset qos);

 private:
  Participant() = default;
  Handle domain_;
  Handle participant_;
  std::map<std::string, dds_entity_t> topics_;
};

// A reader or writer and, when it lives in a DDS partition of its own, the publisher or
// subscriber that holds the partition (deleted after the entity).
struct Endpoint {
  Handle group;
  Handle entity;
};

// partition: empty for the default partition; otherwise a name (no wildcards) that only readers
// and writers of the same partition match, so a sample goes to those readers alone. A reader's
// partition may be a pattern (`*`, `?`): it then matches every writer whose partition fits it.
Result<Endpoint> make_writer(Participant& p, const dds_topic_descriptor_t* d,
                             const std::string& name, QosPreset qos,
                             const std::string& partition = "");
// What a reader's on_data callback runs with. Made (and published) by the creating thread before
// the reader exists; Cyclone's receive thread reads it. The hand-over happens inside Cyclone,
// which ThreadSanitizer cannot see (Debian's libddsc is not instrumented), so it is also made
// explicit: `published` is stored with release after construction and loaded with acquire before
// every call (one uncontended atomic load per callback).
// Likewise Cyclone returns from deleting a reader only once no callback runs; each callback ends
// with a release increment of `finished` that the reader's owner acquires after the delete, before
// the context is freed.
class WriterPartitions;
struct ListenerContext {
  std::function<void(dds_entity_t)> on_data;
  // Told of every writer the reader matches, when it matches (SUBSCRIPTION_MATCHED).
  WriterPartitions* senders = nullptr;
  std::atomic<bool> published{false};
  std::atomic<std::uint64_t> finished{0};
};
// The context's on_data, if set, runs on Cyclone's receive thread whenever samples arrive
// (DATA_AVAILABLE), with the reader's entity; its senders, if set, learn each writer's partition
// as the writer is matched. The context must outlive the reader. max_instances > 0 bounds the
// instances (keys) the reader keeps: with a keyed KEEP_LAST topic each key a writer invents stays
// in the reader's cache for as long as that writer lives, taken or not, so a reader of keys that
// others choose needs a bound (samples of further keys are then dropped).
Result<Endpoint> make_reader(Participant& p, const dds_topic_descriptor_t* d,
                             const std::string& name, QosPreset qos,
                             ListenerContext* context = nullptr, const std::string& partition = "",
                             std::int32_t max_instances = 0);

std::string error_text(dds_return_t rc);

// Where a sample came from: the partition of the writer (`publication_handle` of its sample
// info) matched by a reader, read from Cyclone's discovery data once per writer and kept.
// With DDS Security the writer's partition is what its permissions granted (access control
// refuses a remote writer outside its grant), so the partition authenticates the sender; without
// it, the partition is what the sender chose.
// A reader made with this table as its context's `senders` records each writer when it is matched
// (learn()), so a sample taken after its writer is gone (a worker that exits right after writing)
// still has its sender: Cyclone forgets an unmatched writer's discovery data, not its samples.
// Bounded: beyond kMaxWriters the writers recorded first are forgotten first (a writer still
// matched is found again at the cost of one discovery read). Thread-safe: the matched listener
// runs on Cyclone's threads.
class WriterPartitions {
 public:
  static constexpr std::size_t kMaxWriters = 4096;
  // The writer's partition ("" for the default one, and for a writer in several), or nothing when
  // the writer was never recorded and `reader` matches no such writer now.
  std::optional<std::string> find(dds_entity_t reader, dds_instance_handle_t publication);
  // Records every writer `reader` matches now (the matched listener calls it).
  void learn(dds_entity_t reader);
  // The writers `reader` matches now.
  static std::vector<dds_instance_handle_t> matched(dds_entity_t reader);

 private:
  // The partition of a matched writer from discovery data; nothing when it is not matched.
  static std::optional<std::string> discover(dds_entity_t reader,
                                             dds_instance_handle_t publication);
  void keep(dds_instance_handle_t publication, const std::string& partition);  // under mutex_
  std::mutex mutex_;
  std::map<dds_instance_handle_t, std::string> known_;
  std::deque<dds_instance_handle_t> order_;  // known_'s keys, oldest first
};

// A writer of one generated type T.
template <class T>
class Writer {
 public:
  static Result<Writer> create(Participant& p, const dds_topic_descriptor_t* d,
                               const std::string& name, QosPreset qos,
                               const std::string& partition = "") {
    auto h = make_writer(p, d, name, qos, partition);
    if (!h) return Result<Writer>::failure(h.error());
    Writer w;
    w.e_ = std::move(h.value());
    return w;
  }
  Status write(const T& sample) const {
    const dds_return_t rc = dds_write(e_.entity.get(), &sample);
    return rc < 0 ? error_status("dds_write: " + error_text(rc)) : ok_status();
  }
  int matched_readers() const {
    dds_publication_matched_status_t s{};
    return dds_get_publication_matched_status(e_.entity.get(), &s) < 0
               ? 0
               : static_cast<int>(s.current_count);
  }
  // Sends what a kBulkStream writer still holds; call it whenever nothing more is about to follow.
  void flush() const { dds_write_flush(e_.entity.get()); }
  // Flushes first, so nothing held back is waited for in vain.
  Status wait_for_acks(double seconds) const {
    flush();
    const dds_return_t rc =
        dds_wait_for_acks(e_.entity.get(), static_cast<dds_duration_t>(seconds * 1e9));
    return rc < 0 ? error_status("dds_wait_for_acks: " + error_text(rc)) : ok_status();
  }
  dds_entity_t get() const { return e_.entity.get(); }

 private:
  Endpoint e_;
};

// A reader of one generated type T; take() hands every valid sample to a callback while the
// loan is held, so the callback copies what it keeps.
// With on_data, the reader calls it (with its own entity, for take) on Cyclone's receive thread
// each time samples arrive, so they can be taken by the thread that decoded them (as ddsperf's
// subscriber does) instead of waking another thread per sample; it must be quick and synchronise
// with its owner's state.
template <class T>
class Reader {
 public:
  static Result<Reader> create(Participant& p, const dds_topic_descriptor_t* d,
                               const std::string& name, QosPreset qos,
                               std::function<void(dds_entity_t)> on_data = {},
                               const std::string& partition = "",
                               WriterPartitions* senders = nullptr,
                               std::int32_t max_instances = 0) {
    Reader r;
    if (on_data || senders) {
      r.on_data_ = std::make_unique<ListenerContext>();
      r.on_data_->on_data = std::move(on_data);
      r.on_data_->senders = senders;
    }
    auto h = make_reader(p, d, name, qos, r.on_data_.get(), partition, max_instances);
    if (!h) return Result<Reader>::failure(h.error());
    r.e_ = std::move(h.value());
    return r;
  }
  Reader() = default;
  Reader(Reader&&) noexcept = default;
  // The old reader is deleted before its callback context goes (see ListenerContext).
  Reader& operator=(Reader&& o) noexcept {
    if (this != &o) {
      close();
      e_ = std::move(o.e_);
      on_data_ = std::move(o.on_data_);
    }
    return *this;
  }
  ~Reader() { close(); }
  // Takes up to n samples of the reader (e.g. the one an on_data callback names) into the
  // application's own (see OwnedSample); returns how many were filled (or a negative DDS error
  // code), and info says which of them hold valid data.
  static int take_into(dds_entity_t reader, T* const* samples, dds_sample_info_t* info, int n) {
    return dds_take(reader, reinterpret_cast<void**>(const_cast<T**>(samples)), info,
                    static_cast<size_t>(n), static_cast<uint32_t>(n));
  }
  // Returns the number of valid samples taken (or a negative DDS error code).
  int take(const std::function<void(const T&)>& on_sample, int max = 64) const {
    return take([&](const T& sample, const dds_sample_info_t&) { on_sample(sample); }, max);
  }
  // As take(), with each sample's info (its writer: publication_handle).
  int take(const std::function<void(const T&, const dds_sample_info_t&)>& on_sample,
           int max = 64) const {
    const dds_entity_t reader = e_.entity.get();
    constexpr int kMax = 256;
    if (max > kMax) max = kMax;
    void* buf[kMax] = {nullptr};
    dds_sample_info_t info[kMax];
    const dds_return_t n =
        dds_take(reader, buf, info, static_cast<size_t>(max), static_cast<uint32_t>(max));
    if (n < 0) return n;
    int valid = 0;
    for (int i = 0; i < n; ++i)
      if (info[i].valid_data) {
        on_sample(*static_cast<const T*>(buf[i]), info[i]);
        ++valid;
      }
    dds_return_loan(reader, buf, n);
    return valid;
  }
  dds_entity_t get() const { return e_.entity.get(); }

 private:
  void close() {
    e_ = Endpoint{};  // Cyclone returns once no callback of this reader runs
    if (on_data_) (void)on_data_->finished.load(std::memory_order_acquire);
  }
  std::unique_ptr<ListenerContext> on_data_;  // declared first: outlives the reader
  Endpoint e_;
};

// A sample of a generated type that the application owns, for Reader::take_into: Cyclone
// deserialises into it and reuses its sequences and strings when they are large enough, so a
// recycled sample costs no allocation and no copy beyond the one out of the datagram.
template <class T>
class OwnedSample {
 public:
  explicit OwnedSample(const dds_topic_descriptor_t* d) : descriptor_(d) {}
  OwnedSample(const OwnedSample&) = delete;
  OwnedSample& operator=(const OwnedSample&) = delete;
  ~OwnedSample() { dds_sample_free(&value, descriptor_, DDS_FREE_CONTENTS); }
  // Frees what the sample holds (its sequences' and strings' buffers) and zeroes it.
  void clear() {
    dds_sample_free(&value, descriptor_, DDS_FREE_CONTENTS);
    value = T{};
  }
  T value{};

 private:
  const dds_topic_descriptor_t* descriptor_;
};

// A condition raised by hand, from any thread, to wake a WaitSet (e.g. from a reader's on_data).
class GuardCondition {
 public:
  static Result<GuardCondition> create(Participant& p) {
    const dds_entity_t c = dds_create_guardcondition(p.get());
    if (c < 0)
      return Result<GuardCondition>::failure("cannot create guard condition: " + error_text(c));
    GuardCondition g;
    g.h_ = Handle(c);
    return g;
  }
  void raise() const { dds_set_guardcondition(h_.get(), true); }
  void lower() const {
    bool was = false;
    dds_take_guardcondition(h_.get(), &was);
  }
  dds_entity_t get() const { return h_.get(); }

 private:
  Handle h_;
};

// Blocks until one of the attached readers holds data (or the timeout), so an idle service sleeps
// instead of polling.
class WaitSet {
 public:
  static Result<WaitSet> create(Participant& p) {
    const dds_entity_t ws = dds_create_waitset(p.get());
    if (ws < 0) return Result<WaitSet>::failure("cannot create waitset: " + error_text(ws));
    WaitSet w;
    w.ws_ = Handle(ws);
    return w;
  }
  Status attach(const GuardCondition& c) {
    const dds_return_t rc = dds_waitset_attach(ws_.get(), c.get(), 0);
    return rc < 0 ? error_status("cannot attach to waitset: " + error_text(rc)) : ok_status();
  }
  Status attach(dds_entity_t reader) {
    const dds_entity_t c = dds_create_readcondition(reader, DDS_ANY_STATE);
    if (c < 0) return error_status("cannot create read condition: " + error_text(c));
    const dds_return_t rc = dds_waitset_attach(ws_.get(), c, 0);
    if (rc < 0) return error_status("cannot attach to waitset: " + error_text(rc));
    return ok_status();
  }
  // True if something triggered, false on timeout.
  bool wait(double seconds) const {
    return dds_waitset_wait(ws_.get(), nullptr, 0, static_cast<dds_duration_t>(seconds * 1e9)) > 0;
  }

 private:
  Handle ws_;  // read conditions belong to their readers
};

// Each message type's topic: its type descriptor, name and QoS, so endpoints open by type alone.
// Declared here, specialised by the contract (wire/topics.hpp) for every message type.
template <class T>
struct Topic;

template <class T>
Result<Reader<T>> open_reader(Participant& p, std::function<void(dds_entity_t)> on_data = {},
                              const std::string& partition = "",
                              WriterPartitions* senders = nullptr, std::int32_t max_instances = 0) {
  return Reader<T>::create(p, Topic<T>::descriptor(), Topic<T>::name, Topic<T>::qos,
                           std::move(on_data), partition, senders, max_instances);
}
template <class T>
Result<Writer<T>> open_writer(Participant& p, const std::string& partition = "") {
  return Writer<T>::create(p, Topic<T>::descriptor(), Topic<T>::name, Topic<T>::qos, partition);
}

// Points a generated sequence at existing memory for writing (nothing is copied or freed).
template <class Seq, class V>
Seq borrow_sequence(const std::vector<V>& v) {
  Seq s{};
  s._length = s._maximum = static_cast<std::uint32_t>(v.size());
  s._buffer = const_cast<V*>(v.data());
  s._release = false;
  return s;
}
template <class Seq, class V, std::size_t N>
Seq borrow_sequence(const std::array<V, N>& v) {
  Seq s{};
  s._length = s._maximum = static_cast<std::uint32_t>(N);
  s._buffer = const_cast<V*>(v.data());
  s._release = false;
  return s;
}
inline char* borrow_string(const std::string& s) { return const_cast<char*>(s.c_str()); }
// A string literal or another NUL-terminated text that outlives the sample.
inline char* borrow_string(const char* s) { return const_cast<char*>(s); }

}  // namespace activesense::dds
