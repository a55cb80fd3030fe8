// The flags every DDS service takes (domain, network interface, unicast peers, participant cap)
// and a SIGTERM/SIGINT flag for clean shutdown. Header-only; services/ only.
#pragma once

#include <atomic>
#include <csignal>
#include <sstream>

#include "dds/dds.hpp"
#include "flags.hpp"

namespace activesense::service {

inline constexpr const char* kDomainFlagsHelp =
    R"(  --domain N        DDS domain id (default 0)
  --interface NAME  network interface for DDS (default lo)
  --peers LIST      comma-separated unicast peers (no multicast); default none
  --max-participants N
                    participants per host that discovery probes for (default 64)
)";

inline Result<dds::DomainOptions> domain_options(const cli::Flags& f) {
  using R = Result<dds::DomainOptions>;
  dds::DomainOptions o;
  if (Status s = cli::read_number<std::uint32_t>(f, "domain", o.domain_id, 0, 230); !s)
    return R::failure(s.error());
  if (auto v = f.get("interface")) {
    if (v->empty()) return R::failure("--interface must not be empty");
    o.interface = *v;
  }
  if (auto v = f.get("peers")) {
    std::stringstream in(*v);
    for (std::string p; std::getline(in, p, ',');)
      if (!p.empty()) o.peers.push_back(p);
  }
  if (Status s = cli::read_number<int>(f, "max-participants", o.max_participants_per_host, 1, 1000);
      !s)
    return R::failure(s.error());
  return o;
}

inline const std::set<std::string>& domain_flag_names() {
  static const std::set<std::string> names = {"domain", "interface", "peers", "max-participants"};
  return names;
}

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
