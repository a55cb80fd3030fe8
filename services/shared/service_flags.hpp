// The flags every DDS service takes (domain, network interface, unicast peers, participant cap, an
// operator's Cyclone configuration file) and a SIGTERM/SIGINT flag for clean shutdown.
// Header-only; services/ only.
#pragma once

#include <atomic>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "dds/dds.hpp"
#include "flags.hpp"
#include "log_repeats.hpp"
#include "policy/policy_file.hpp"

namespace activesense::service {

inline constexpr const char* kDomainFlagsHelp =
    R"(  --config FILE     settings as JSON, {"flag-name": value, ...}; command-line flags win
  --domain N        DDS domain id (default 0)
  --interface NAME  network interface for DDS (default lo)
  --peers LIST      comma-separated unicast peers (no multicast); default none
  --max-participants N
                    participants per host that discovery probes for (default 64)
  --dds-write-window BYTES
                    unacknowledged bytes a reliable writer may have in flight; it
                    resumes at half (default 2000000)
  --dds-receive-buffer BYTES
                    socket receive buffer to ask for (default 4194304; the OS may
                    grant less, see net.core.rmem_max)
  --dds-config FILE Cyclone DDS configuration applied after the flags above (its
                    values win, its peers add to --peers; ${VAR} is expanded), e.g.
                    deploy/cyclonedds/unicast.xml; the file names the interface
                    (not with --interface). CYCLONEDDS_URI is not read
  --dds-security-dir DIR
                    secure mode (DDS Security: authentication, access control,
                    encryption): this identity's files as scripts/make-certs makes
                    them in CERTS/api, CERTS/learner or CERTS/workers/ID
                    (identity_ca.pem, cert.pem, key.pem, permissions_ca.pem,
                    governance.p7s, permissions.p7s); the certificate must be of
                    this service's role, and key.pem its key. Default: none
)";

inline constexpr std::uintmax_t kMaxDdsConfigBytes = std::uintmax_t{1} << 20;

// role: what --dds-security-dir's certificate must name as its OU (api, learner, worker).
inline Result<dds::DomainOptions> domain_options(const cli::Flags& f, const std::string& role) {
  using R = Result<dds::DomainOptions>;
  dds::DomainOptions o;
  if (auto v = f.get("dds-security-dir")) {
    if (v->empty()) return R::failure("--dds-security-dir must not be empty");
    o.security.dir = *v;
    o.security.role = role;
    // Checked here, so a bad directory is refused before anything starts.
    if (Status s = dds::check_security_options(o.security); !s)
      return R::failure("--dds-security-dir: " + s.error());
  }
  if (Status s = cli::read_number<std::uint32_t>(f, "domain", o.domain_id, 0, 230); !s)
    return R::failure(s.error());
  if (auto v = f.get("interface")) {
    if (v->empty()) return R::failure("--interface must not be empty");
    // Pasted into Cyclone's XML: only a name's or an address's characters.
    if (Status s = dds::check_interface_name(*v); !s)
      return R::failure("--interface: " + s.error());
    o.interface = *v;
  }
  if (auto v = f.get("peers")) {
    std::stringstream in(*v);
    for (std::string p; std::getline(in, p, ',');)
      if (!p.empty()) {
        if (Status s = dds::check_peer_address(p); !s) return R::failure("--peers: " + s.error());
        o.peers.push_back(p);
      }
  }
  if (Status s = cli::read_number<int>(f, "max-participants", o.max_participants_per_host, 1, 1000);
      !s)
    return R::failure(s.error());
  if (Status s = cli::read_number<std::uint64_t>(f, "dds-write-window", o.write_window_bytes,
                                                 std::uint64_t{16} << 10, std::uint64_t{1} << 30);
      !s)
    return R::failure(s.error());
  if (Status s = cli::read_number<std::uint64_t>(f, "dds-receive-buffer", o.receive_buffer_bytes,
                                                 std::uint64_t{64} << 10, std::uint64_t{1} << 30);
      !s)
    return R::failure(s.error());
  if (auto v = f.get("dds-config")) {
    std::error_code ec;
    if (v->empty()) return R::failure("--dds-config must not be empty");
    // Cyclone would use both the flag's interface and the file's (two NetworkInterface elements).
    if (f.get("interface"))
      return R::failure(
          "--interface and --dds-config together: Cyclone would use both interfaces; name the "
          "interface in the file (it may read ${VAR}) or drop --dds-config");
    // Cyclone splits its configuration sources at commas.
    if (v->find(',') != std::string::npos)
      return R::failure("--dds-config " + *v + ": the path must not contain a comma");
    if (!std::filesystem::is_regular_file(*v, ec))
      return R::failure("--dds-config " + *v + " is not a file");
    if (!std::ifstream(*v)) return R::failure("--dds-config " + *v + " cannot be read");
    // Cyclone reads the whole file into memory and echoes bad values in full (a 200 MB file was
    // read for 8 s, found in review); a configuration is a few kilobytes.
    if (const auto bytes = std::filesystem::file_size(*v, ec); ec || bytes > kMaxDdsConfigBytes)
      return R::failure("--dds-config " + *v +
                        " is larger than 1 MiB, not a Cyclone configuration");
    // Not lexically_normal(): collapsing "link/.." as text can name another file than the OS
    // would open (found in review).
    o.config_file = std::filesystem::absolute(*v, ec).string();
    if (ec || o.config_file.find(',') != std::string::npos)
      return R::failure("--dds-config " + *v + ": cannot make the path absolute without a comma");
    o.interface.clear();
  }
  return o;
}

inline const std::set<std::string>& domain_flag_names() {
  static const std::set<std::string> names = {
      "config",           "domain",           "interface",          "peers",
      "max-participants", "dds-write-window", "dds-receive-buffer", "dds-config",
      "dds-security-dir"};
  return names;
}

// --config FILE: a JSON object whose keys are the service's flag names without "--" (values are
// strings or numbers; true for a switch). Flags on the command line win over the file.
inline Status merge_config_file(cli::Flags& flags, const std::set<std::string>& with_value,
                                const std::set<std::string>& switches) {
  const auto path = flags.get("config");
  if (!path) return ok_status();
  auto parsed = read_json_file(*path, "service configuration");
  if (!parsed) return parsed.error_value();
  const nlohmann::json& j = parsed.value();
  if (!j.is_object())
    return error_status(*path + " must be a JSON object of flag names and values");
  for (const auto& [key, value] : j.items()) {
    if (switches.count(key)) {
      if (!value.is_boolean()) return error_status(*path + ": " + key + " must be true or false");
      if (value.get<bool>()) flags.switches.insert(key);
    } else if (with_value.count(key) && key != "config") {
      if (flags.values.count(key)) continue;
      if (value.is_string())
        flags.values[key] = value.get<std::string>();
      else if (value.is_number())
        flags.values[key] = value.dump();
      else
        return error_status(*path + ": " + key + " must be a string or a number");
    } else {
      return error_status(*path + ": unknown setting " + key);
    }
  }
  return ok_status();
}

// A service's flags: its own plus the domain flags, then --config FILE merged under them.
inline Result<cli::Flags> parse_service_flags(const std::vector<std::string>& args,
                                              std::set<std::string> with_value,
                                              std::set<std::string> switches) {
  for (const auto& n : domain_flag_names()) with_value.insert(n);
  switches.insert("help");
  auto flags = cli::parse_flags(args, with_value, switches);
  if (!flags) return flags;
  if (Status s = merge_config_file(flags.value(), with_value, switches); !s)
    return Result<cli::Flags>::failure(s.error());
  return flags;
}

// Cyclone's warnings and errors into the service's log as "SERVICE: dds: MESSAGE". With DDS
// Security this is where refusals show (a failed handshake names the certificate's subject and
// why; a participant without a certificate is dropped without a word: Cyclone logs nothing for
// it). Repeats are thinned by LogRepeats: the 1st, 10th, 100th, ... time with the count, and
// beyond its 4,096 distinct messages the new ones share one such count.
class DdsLog {
 public:
  explicit DdsLog(std::string service)
      : service_(std::move(service)), sink_([this](const std::string& m) { write(m); }) {}

 private:
  void write(const std::string& message) {
    std::lock_guard lock(mutex_);
    const auto line = repeats_.occurred(message);
    if (!line) return;
    std::cerr << service_ << ": dds: " << counted_line(message, *line) << '\n';
  }
  std::string service_;
  std::mutex mutex_;
  LogRepeats repeats_;
  dds::LogSink sink_;  // last: set once the rest exists, unset before it goes
};

// Set by SIGTERM or SIGINT; the service's loop polls it.
inline std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}
inline void install_stop_handlers() {
  const auto handler = [](int) { stop_requested().store(true); };
  std::signal(SIGTERM, handler);
  std::signal(SIGINT, handler);
}

}  // namespace activesense::service
