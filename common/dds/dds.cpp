// The Cyclone DDS wrapper; see dds.hpp.
#include "dds/dds.hpp"

#include <sstream>

namespace activesense::dds {

std::string error_text(dds_return_t rc) { return dds_strretcode(rc); }

std::string cyclone_config(const DomainOptions& o) {
  const bool network_from_sources = !o.config_sources.empty();
  std::ostringstream x;
  x << "<CycloneDDS><Domain id=\"any\"><General>";
  if (!network_from_sources) {
    x << "<Interfaces><NetworkInterface name=\"" << o.interface << "\"/></Interfaces>";
    if (!o.peers.empty()) x << "<AllowMulticast>false</AllowMulticast>";
  }
  x << "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    << "<MaxAutoParticipantIndex>" << o.max_participants_per_host << "</MaxAutoParticipantIndex>";
  if (!network_from_sources && !o.peers.empty()) {
    x << "<Peers>";
    for (const auto& p : o.peers) x << "<Peer address=\"" << p << "\"/>";
    x << "</Peers>";
  }
  x << "</Discovery><Internal><SocketReceiveBufferSize max=\"" << o.receive_buffer_bytes
    << "B\"/><Watermarks><WhcLow>" << o.write_window_bytes / 2 << "B</WhcLow><WhcHigh>"
    << o.write_window_bytes << "B</WhcHigh><WhcHighInit>" << o.write_window_bytes
    << "B</WhcHighInit></Watermarks></Internal></Domain></CycloneDDS>";
  // Cyclone reads comma-separated sources in order; a later one wins for single settings.
  if (network_from_sources) x << "," << o.config_sources;
  return x.str();
}

std::string network_text(const DomainOptions& o) {
  if (!o.config_sources.empty()) return "CYCLONEDDS_URI " + o.config_sources.substr(0, 200);
  std::string t = o.interface;
  for (std::size_t i = 0; i < o.peers.size(); ++i) t += (i ? "," : ", peers ") + o.peers[i];
  return t;
}

Result<std::unique_ptr<Participant>> Participant::create(const DomainOptions& o) {
  using R = Result<std::unique_ptr<Participant>>;
  std::unique_ptr<Participant> p(new Participant);
  const std::string xml = cyclone_config(o);
  const dds_entity_t domain = dds_create_domain(o.domain_id, xml.c_str());
  // An existing domain of this id in the process (a second participant) is fine.
  if (domain < 0 && domain != DDS_RETCODE_PRECONDITION_NOT_MET)
    return R::failure("cannot create DDS domain " + std::to_string(o.domain_id) +
                      (o.config_sources.empty() ? " on interface " + o.interface
                                                : " with CYCLONEDDS_URI " +
                                                      o.config_sources.substr(0, 200)) +
                      ": " + error_text(domain) + " (Cyclone's log on stderr says why)");
  if (domain > 0) p->domain_ = Handle(domain);
  const dds_entity_t participant = dds_create_participant(o.domain_id, nullptr, nullptr);
  if (participant < 0)
    return R::failure("cannot create DDS participant: " + error_text(participant));
  p->participant_ = Handle(participant);
  return R(std::move(p));
}

namespace {

dds_qos_t* make_qos(QosPreset preset) {
  dds_qos_t* q = dds_create_qos();
  switch (preset) {
    case QosPreset::kLatestState:
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case QosPreset::kReliableAll:
    case QosPreset::kBulkStream:
      dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_history(q, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
      break;
    case QosPreset::kLiveness:
      dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
      break;
  }
  return q;
}

}  // namespace

Result<dds_entity_t> Participant::topic(const dds_topic_descriptor_t* d, const std::string& name,
                                        QosPreset preset) {
  if (auto it = topics_.find(name); it != topics_.end()) return it->second;
  dds_qos_t* q = make_qos(preset);
  const dds_entity_t t = dds_create_topic(participant_.get(), d, name.c_str(), q, nullptr);
  dds_delete_qos(q);
  if (t < 0)
    return Result<dds_entity_t>::failure("cannot create topic " + name + ": " + error_text(t));
  topics_[name] = t;  // owned by the participant
  return t;
}

namespace {
// The publisher or subscriber of a partition (none for the default one).
Result<Handle> partition_group(Participant& p, const std::string& partition, bool publisher) {
  if (partition.empty()) return Handle();
  if (partition.find_first_of("*?[]\\") != std::string::npos)
    return Result<Handle>::failure("partition name '" + partition + "' has wildcard characters");
  dds_qos_t* q = dds_create_qos();
  dds_qset_partition1(q, partition.c_str());
  const dds_entity_t g = publisher ? dds_create_publisher(p.get(), q, nullptr)
                                   : dds_create_subscriber(p.get(), q, nullptr);
  dds_delete_qos(q);
  if (g < 0)
    return Result<Handle>::failure("cannot create a " +
                                   std::string(publisher ? "publisher" : "subscriber") +
                                   " for partition " + partition + ": " + error_text(g));
  return Handle(g);
}
}  // namespace

Result<Endpoint> make_writer(Participant& p, const dds_topic_descriptor_t* d,
                             const std::string& name, QosPreset preset,
                             const std::string& partition) {
  using R = Result<Endpoint>;
  auto t = p.topic(d, name, preset);
  if (!t) return R::failure(t.error());
  auto group = partition_group(p, partition, true);
  if (!group) return R::failure(group.error());
  const dds_entity_t parent = group.value().get() > 0 ? group.value().get() : p.get();
  dds_qos_t* q = make_qos(preset);
  // Cyclone takes write batching from a process-wide switch when a writer is created; it is on
  // only while this writer is made. Packing several 4.5 kB episodes into one datagram halves the
  // CPU per episode on both ends (ddsperf's publisher packs the same way).
  const bool batched = preset == QosPreset::kBulkStream;
  if (batched) dds_write_set_batch(true);
  const dds_entity_t w = dds_create_writer(parent, t.value(), q, nullptr);
  if (batched) dds_write_set_batch(false);
  dds_delete_qos(q);
  if (w < 0) return R::failure("cannot create writer for " + name + ": " + error_text(w));
  return Endpoint{std::move(group.value()), Handle(w)};
}

Result<Endpoint> make_reader(Participant& p, const dds_topic_descriptor_t* d,
                             const std::string& name, QosPreset preset, ListenerContext* on_data,
                             const std::string& partition) {
  using R = Result<Endpoint>;
  auto t = p.topic(d, name, preset);
  if (!t) return R::failure(t.error());
  auto group = partition_group(p, partition, false);
  if (!group) return R::failure(group.error());
  const dds_entity_t parent = group.value().get() > 0 ? group.value().get() : p.get();
  dds_qos_t* q = make_qos(preset);
  // Set at creation, so no sample arrives before the listener is in place.
  dds_listener_t* l = nullptr;
  if (on_data) {
    on_data->published.store(true, std::memory_order_release);
    l = dds_create_listener(on_data);
    dds_lset_data_available(l, [](dds_entity_t reader, void* arg) {
      auto* context = static_cast<ListenerContext*>(arg);
      if (context->published.load(std::memory_order_acquire)) context->on_data(reader);
      context->finished.fetch_add(1, std::memory_order_release);
    });
  }
  const dds_entity_t r = dds_create_reader(parent, t.value(), q, l);
  if (l) dds_delete_listener(l);
  dds_delete_qos(q);
  if (r < 0) return R::failure("cannot create reader for " + name + ": " + error_text(r));
  return Endpoint{std::move(group.value()), Handle(r)};
}

}  // namespace activesense::dds
