// The Cyclone DDS wrapper; see dds.hpp.
#include "dds/dds.hpp"

#include <dlfcn.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <cctype>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

namespace activesense::dds {

std::string error_text(dds_return_t rc) { return dds_strretcode(rc); }

namespace {

bool all_of_chars(const std::string& s, const char* extra) {
  for (const char ch : s) {
    const bool alnum =
        (ch >= '0' && ch <= '9') || (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z');
    // strchr finds the terminator for a NUL: refused explicitly.
    if (!alnum && (ch == '\0' || std::strchr(extra, ch) == nullptr)) return false;
  }
  return true;
}

bool is_port(const std::string& s) {
  if (s.empty() || s.size() > 5) return false;
  for (const char ch : s)
    if (ch < '0' || ch > '9') return false;
  const long port = std::stol(s);
  return port >= 1 && port <= 65535;
}

}  // namespace

Status check_interface_name(const std::string& name) {
  if (name.empty() || name.size() > 64 || !all_of_chars(name, "_.:-"))
    return error_status("interface '" + name +
                        "' is not an interface name or address (1-64 of A-Z a-z 0-9 _ . : -)");
  return ok_status();
}

Status check_peer_address(const std::string& peer) {
  const auto refused = [&] {
    return error_status("peer '" + peer +
                        "' is not host, host:port, [IPv6] or [IPv6]:port (a host is letters, "
                        "digits, _ . -; a port 1-65535)");
  };
  std::string host, port;
  bool has_port = false;
  if (!peer.empty() && peer[0] == '[') {
    const auto close = peer.find(']');
    if (close == std::string::npos) return refused();
    host = peer.substr(1, close - 1);
    if (host.size() < 2 || host.size() > 45) return refused();
    for (const char ch : host)
      if (!std::isxdigit(static_cast<unsigned char>(ch)) && ch != ':' && ch != '.')
        return refused();
    const std::string rest = peer.substr(close + 1);
    if (!rest.empty()) {
      if (rest[0] != ':') return refused();
      has_port = true;
      port = rest.substr(1);
    }
  } else {
    const auto colon = peer.find(':');
    host = peer.substr(0, colon);
    if (colon != std::string::npos) {
      has_port = true;
      port = peer.substr(colon + 1);
    }
    if (host.empty() || host.size() > 253 || !all_of_chars(host, "_.-")) return refused();
  }
  if (has_port && !is_port(port)) return refused();
  return ok_status();
}

namespace {
// OpenSSL's default would prompt for an encrypted key's passphrase on a terminal and block the
// service; Cyclone takes no passphrase, so an encrypted key is refused at once instead.
int no_passphrase(char*, int, int, void*) { return 0; }
}  // namespace

namespace {

constexpr std::uintmax_t kMaxSecurityFileBytes = std::uintmax_t{1} << 20;

using X509Ptr = std::unique_ptr<X509, decltype(&X509_free)>;

Result<X509Ptr> read_certificate(const std::string& path) {
  std::unique_ptr<FILE, decltype(&std::fclose)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) return Result<X509Ptr>::failure(path + " cannot be read");
  X509Ptr c(PEM_read_X509(f.get(), nullptr, nullptr, nullptr), &X509_free);
  if (!c) return Result<X509Ptr>::failure(path + " is not a PEM certificate");
  return Result<X509Ptr>(std::move(c));
}

std::string name_entry(X509* c, int nid) {
  char text[256] = {0};
  const int n =
      X509_NAME_get_text_by_NID(X509_get_subject_name(c), nid, text, static_cast<int>(sizeof text));
  return n > 0 ? std::string(text, static_cast<std::size_t>(n)) : std::string();
}

// The directory of libddsc itself (dladdr on one of its functions).
std::string ddsc_dir() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&dds_create_participant), &info) == 0 || !info.dli_fname)
    return {};
  return std::filesystem::path(info.dli_fname).parent_path().string();
}

// Where the security plugins are: the option, else beside libddsc (Debian: libddsc0debian/).
std::string plugin_path(const SecurityOptions& s, const std::string& plugin) {
  const std::string file = "libdds_security_" + plugin + ".so";
  if (!s.plugin_dir.empty()) return (std::filesystem::path(s.plugin_dir) / file).string();
  const std::string dir = ddsc_dir();
  std::error_code ec;
  for (const auto& candidate :
       {std::filesystem::path(dir) / "libddsc0debian" / file, std::filesystem::path(dir) / file})
    if (!dir.empty() && std::filesystem::is_regular_file(candidate, ec)) return candidate.string();
  return "dds_security_" + plugin;  // the loader's search path
}

}  // namespace

Status check_security_options(const SecurityOptions& s) {
  if (!s.enabled()) return ok_status();
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(s.dir, ec))
    return error_status("DDS security directory " + s.dir + " is not a directory");
  for (const char* name : kSecurityFiles) {
    const fs::path p = fs::path(s.dir) / name;
    if (!fs::is_regular_file(p, ec))
      return error_status("DDS security: " + p.string() +
                          " is missing (scripts/make-certs DIR makes it in DIR/api, DIR/learner "
                          "and DIR/workers/ID)");
    if (!std::ifstream(p)) return error_status("DDS security: " + p.string() + " cannot be read");
    const auto bytes = fs::file_size(p, ec);
    if (ec || bytes == 0 || bytes > kMaxSecurityFileBytes)
      return error_status("DDS security: " + p.string() + " is empty or larger than 1 MiB");
  }
  const std::string cert_path = (fs::path(s.dir) / "cert.pem").string();
  auto cert = read_certificate(cert_path);
  if (!cert) return error_status("DDS security: " + cert.error());
  auto ca = read_certificate((fs::path(s.dir) / "identity_ca.pem").string());
  if (!ca) return error_status("DDS security: " + ca.error());
  const std::string ou = name_entry(cert.value().get(), NID_organizationalUnitName);
  const std::string cn = name_entry(cert.value().get(), NID_commonName);
  if (!s.role.empty() && ou != s.role)
    return error_status("DDS security: " + cert_path + " is the identity of '" + cn +
                        "' in the role '" + ou + "', not of the role " + s.role +
                        (ou.empty()
                             ? " (made by an older scripts/make-certs: make new ones with --force)"
                         : s.role == "worker" ? " (give this service DIR/workers/ID)"
                                              : " (give this service DIR/" + s.role + ")"));
  if (!s.identity.empty() && cn != s.identity)
    return error_status("DDS security: " + cert_path + " is the identity of " + s.role + " '" + cn +
                        "', not of '" + s.identity + "'");
  EVP_PKEY* ca_key = X509_get0_pubkey(ca.value().get());
  if (ca_key == nullptr || X509_verify(cert.value().get(), ca_key) != 1)
    return error_status("DDS security: " + cert_path + " is not signed by " +
                        (fs::path(s.dir) / "identity_ca.pem").string());
  // Cyclone refuses a key of another certificate only at participant creation, saying "Error".
  const std::string key_path = (fs::path(s.dir) / "key.pem").string();
  std::unique_ptr<FILE, decltype(&std::fclose)> kf(std::fopen(key_path.c_str(), "rb"),
                                                   &std::fclose);
  if (!kf) return error_status("DDS security: " + key_path + " cannot be read");
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(
      PEM_read_PrivateKey(kf.get(), nullptr, no_passphrase, nullptr), &EVP_PKEY_free);
  if (!key)
    return error_status("DDS security: " + key_path +
                        " is not a PEM private key (or is encrypted: Cyclone takes no passphrase)");
  if (X509_check_private_key(cert.value().get(), key.get()) != 1)
    return error_status("DDS security: " + key_path + " is not the private key of " + cert_path +
                        " (the two files come from different identities)");
  return ok_status();
}

Result<std::string> identity_name(const std::string& dir) {
  auto cert = read_certificate((std::filesystem::path(dir) / "cert.pem").string());
  if (!cert) return Result<std::string>::failure("DDS security: " + cert.error());
  return name_entry(cert.value().get(), NID_commonName);
}

Status check_domain_options(const DomainOptions& o) {
  if (Status s = check_security_options(o.security); !s) return s;
  if (!o.interface.empty())
    if (Status s = check_interface_name(o.interface); !s) return s;
  for (const auto& p : o.peers)
    if (Status s = check_peer_address(p); !s) return s;
  return ok_status();
}

std::string cyclone_config(const DomainOptions& o) {
  std::ostringstream x;
  x << "<CycloneDDS><Domain id=\"any\"><General>";
  if (!o.interface.empty())
    x << "<Interfaces><NetworkInterface name=\"" << o.interface << "\"/></Interfaces>";
  if (!o.peers.empty()) x << "<AllowMulticast>false</AllowMulticast>";
  x << "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    << "<MaxAutoParticipantIndex>" << o.max_participants_per_host << "</MaxAutoParticipantIndex>";
  if (!o.peers.empty()) {
    x << "<Peers>";
    for (const auto& p : o.peers) x << "<Peer address=\"" << p << "\"/>";
    x << "</Peers>";
  }
  x << "</Discovery><Internal><SocketReceiveBufferSize max=\"" << o.receive_buffer_bytes
    << "B\"/><Watermarks><WhcLow>" << o.write_window_bytes / 2 << "B</WhcLow><WhcHigh>"
    << o.write_window_bytes << "B</WhcHigh><WhcHighInit>" << o.write_window_bytes
    << "B</WhcHighInit></Watermarks></Internal></Domain></CycloneDDS>";
  // Cyclone reads a comma-separated list of sources in order, later values winning.
  if (!o.config_file.empty()) x << ",file://" << o.config_file;
  return x.str();
}

LogSink::LogSink(std::function<void(const std::string&)> sink) : sink_(std::move(sink)) {
  dds_set_log_sink(
      [](void* self, const dds_log_data_t* d) {
        std::string line(d->message, d->size);
        while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
        if (!line.empty()) static_cast<LogSink*>(self)->sink_(line);
      },
      this);
}

// Cyclone returns once no thread uses the old sink.
LogSink::~LogSink() { dds_set_log_sink(nullptr, nullptr); }

std::string network_text(const DomainOptions& o) {
  if (o.config_file.empty()) return o.interface;
  return (o.interface.empty() ? std::string("the interface of ") : o.interface + " and ") +
         o.config_file;
}

Result<std::unique_ptr<Participant>> Participant::create(const DomainOptions& o) {
  using R = Result<std::unique_ptr<Participant>>;
  if (Status s = check_domain_options(o); !s) return R::failure(s.error());
  std::unique_ptr<Participant> p(new Participant);
  const std::string xml = cyclone_config(o);
  const dds_entity_t domain = dds_create_domain(o.domain_id, xml.c_str());
  // An existing domain of this id in the process (a second participant) is fine.
  if (domain < 0 && domain != DDS_RETCODE_PRECONDITION_NOT_MET)
    return R::failure("cannot create DDS domain " + std::to_string(o.domain_id) +
                      (o.interface.empty() ? "" : " on interface " + o.interface) +
                      (o.config_file.empty() ? "" : " with " + o.config_file) + ": " +
                      error_text(domain));
  if (domain > 0) p->domain_ = Handle(domain);
  // Security through the participant's QoS properties (dds.sec.*, the names of the OMG
  // specification that Cyclone reads), not the domain's XML: the identity is the participant's,
  // and the XML would give every participant of the process the same one.
  dds_qos_t* qos = nullptr;
  if (o.security.enabled()) {
    qos = dds_create_qos();
    const auto file = [&](const char* name) {
      std::error_code ec;
      return "file:" +
             std::filesystem::absolute(std::filesystem::path(o.security.dir) / name, ec).string();
    };
    const std::pair<const char*, std::string> props[] = {
        {"dds.sec.auth.library.path", plugin_path(o.security, "auth")},
        {"dds.sec.auth.library.init", "init_authentication"},
        {"dds.sec.auth.library.finalize", "finalize_authentication"},
        {"dds.sec.crypto.library.path", plugin_path(o.security, "crypto")},
        {"dds.sec.crypto.library.init", "init_crypto"},
        {"dds.sec.crypto.library.finalize", "finalize_crypto"},
        {"dds.sec.access.library.path", plugin_path(o.security, "ac")},
        {"dds.sec.access.library.init", "init_access_control"},
        {"dds.sec.access.library.finalize", "finalize_access_control"},
        {"dds.sec.auth.identity_ca", file("identity_ca.pem")},
        {"dds.sec.auth.identity_certificate", file("cert.pem")},
        {"dds.sec.auth.private_key", file("key.pem")},
        {"dds.sec.access.permissions_ca", file("permissions_ca.pem")},
        {"dds.sec.access.governance", file("governance.p7s")},
        {"dds.sec.access.permissions", file("permissions.p7s")},
    };
    for (const auto& [name, value] : props) dds_qset_prop(qos, name, value.c_str());
  }
  const dds_entity_t participant = dds_create_participant(o.domain_id, qos, nullptr);
  if (qos) dds_delete_qos(qos);
  if (participant < 0)
    return R::failure("cannot create DDS participant" +
                      (o.security.enabled() ? " with the DDS security files of " + o.security.dir +
                                                  " (Cyclone refused them: expired, not signed "
                                                  "by the CAs, or not granting this domain)"
                                            : std::string()) +
                      ": " + error_text(participant));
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
  if (publisher && partition.find_first_of("*?[]\\") != std::string::npos)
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

std::optional<std::string> WriterPartitions::discover(dds_entity_t reader,
                                                      dds_instance_handle_t publication) {
  dds_builtintopic_endpoint_t* e = dds_get_matched_publication_data(reader, publication);
  if (e == nullptr) return std::nullopt;
  std::string first;
  uint32_t n = 0;
  char** names = nullptr;
  if (e->qos != nullptr && dds_qget_partition(e->qos, &n, &names) && names != nullptr) {
    // A writer in several partitions is nobody's: "" (no worker's partition).
    if (n == 1 && names[0] != nullptr) first = names[0];
    for (uint32_t i = 0; i < n; ++i) dds_free(names[i]);
    dds_free(names);
  }
  dds_builtintopic_free_endpoint(e);
  return first;
}

void WriterPartitions::keep(dds_instance_handle_t publication, const std::string& partition) {
  if (!known_.emplace(publication, partition).second) return;
  order_.push_back(publication);
  while (order_.size() > kMaxWriters) {
    known_.erase(order_.front());
    order_.pop_front();
  }
}

// Cyclone is never called under mutex_: the listener thread that calls learn() may hold Cyclone's
// locks, so holding mutex_ while waiting for one of them could deadlock.
std::optional<std::string> WriterPartitions::find(dds_entity_t reader,
                                                  dds_instance_handle_t publication) {
  {
    std::lock_guard lock(mutex_);
    if (auto it = known_.find(publication); it != known_.end()) return it->second;
  }
  auto found = discover(reader, publication);
  if (found) {
    std::lock_guard lock(mutex_);
    keep(publication, *found);
  }
  return found;
}

std::vector<dds_instance_handle_t> WriterPartitions::matched(dds_entity_t reader) {
  // The count may grow between the calls: ask again with room for more.
  std::vector<dds_instance_handle_t> handles(16);
  for (;;) {
    const dds_return_t n = dds_get_matched_publications(reader, handles.data(), handles.size());
    if (n < 0) return {};
    if (static_cast<std::size_t>(n) <= handles.size()) {
      handles.resize(static_cast<std::size_t>(n));
      return handles;
    }
    handles.resize(static_cast<std::size_t>(n) + 16);
  }
}

void WriterPartitions::learn(dds_entity_t reader) {
  std::vector<std::pair<dds_instance_handle_t, std::string>> found;
  {
    const auto handles = matched(reader);
    std::vector<dds_instance_handle_t> unknown;
    {
      std::lock_guard lock(mutex_);
      for (const dds_instance_handle_t h : handles)
        if (known_.count(h) == 0) unknown.push_back(h);
    }
    for (const dds_instance_handle_t h : unknown)
      if (auto p = discover(reader, h)) found.emplace_back(h, std::move(*p));
  }
  std::lock_guard lock(mutex_);
  for (const auto& [h, p] : found) keep(h, p);
}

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
                             const std::string& partition, std::int32_t max_instances) {
  using R = Result<Endpoint>;
  auto t = p.topic(d, name, preset);
  if (!t) return R::failure(t.error());
  auto group = partition_group(p, partition, false);
  if (!group) return R::failure(group.error());
  const dds_entity_t parent = group.value().get() > 0 ? group.value().get() : p.get();
  dds_qos_t* q = make_qos(preset);
  // Instances bounded; samples per instance stay as the history keeps them.
  if (max_instances > 0)
    dds_qset_resource_limits(q, DDS_LENGTH_UNLIMITED, max_instances, DDS_LENGTH_UNLIMITED);
  // Set at creation, so no sample arrives before the listener is in place.
  dds_listener_t* l = nullptr;
  if (on_data) {
    on_data->published.store(true, std::memory_order_release);
    l = dds_create_listener(on_data);
    if (on_data->on_data)
      dds_lset_data_available(l, [](dds_entity_t reader, void* arg) {
        auto* context = static_cast<ListenerContext*>(arg);
        if (context->published.load(std::memory_order_acquire)) context->on_data(reader);
        context->finished.fetch_add(1, std::memory_order_release);
      });
    // Cyclone matches a writer before it delivers the writer's first sample, so the sender of
    // every sample is recorded before the sample can be taken.
    if (on_data->senders != nullptr)
      dds_lset_subscription_matched(
          l, [](dds_entity_t reader, const dds_subscription_matched_status_t, void* arg) {
            auto* context = static_cast<ListenerContext*>(arg);
            if (context->published.load(std::memory_order_acquire)) context->senders->learn(reader);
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
