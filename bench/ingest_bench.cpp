// Learner ingest: how many transitions per second go from a publisher of episodes, over DDS on
// loopback, through the learner's validation into its SQLite store. The learner runs as its own
// process (started by scripts/bench) on an experiment whose batch never completes; this program
// publishes N whole episodes (real simulated ones, re-indexed) and waits until the learner's
// status reports them stored. Prints the message size, so ddsperf can be run with the same.
// With RATE (episodes/s, > 0) the episodes are paced to it, as N workers each delivering RATE/N
// would (scripts/bench_scale): whether the learner holds that rate is then the store's count
// when the last is written (the lag) and how long it takes to drain.
// With FIRST, its episodes are FIRST..FIRST+N-1 and it waits for WAIT_FOR stored (default
// FIRST+N): several publishers side by side, each its own writer as workers are.
// With BENCH_DDS_SECURITY_DIR set (a worker's directory of scripts/make-certs) it joins in the
// secure mode.
//   bench_ingest DOMAIN STATUS_JSON EXPERIMENT_ID SEED N [RATE [FIRST [WAIT_FOR]]]
#include <dds/ddsc/dds_statistics.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>

#include "dds/dds.hpp"
#include "episode/batch.hpp"
#include "episode/episode_wire.hpp"
#include "wire/topics.hpp"

using namespace activesense;

namespace {

// The CDR size of an episode as Cyclone sends it (XCDR1, each primitive aligned to its size;
// without the 4-byte encapsulation header), for ddsperf's `size`, which counts its own sample
// the same way (seq, key, and the length and bytes of its octet sequence).
std::size_t cdr_bytes(const activesense_msg_EpisodeResult& m) {
  std::size_t at = 0;
  const auto align = [&](std::size_t a) { at = (at + a - 1) / a * a; };
  const auto string = [&](const char* s) { align(4), at += 4 + std::strlen(s) + 1; };
  const auto prim = [&](std::size_t size) { align(size), at += size; };
  const auto seq = [&](std::size_t length, std::size_t size) {
    prim(4);
    if (length > 0) align(size), at += length * size;
  };
  string(m.experiment_id);
  prim(8);  // episode_index
  string(m.worker_id);
  prim(8), prim(8), prim(1);  // policy_version, seed, outcome
  prim(8), prim(8), prim(8);  // miss_distance_cm, total_return, duration_s
  prim(4);                    // state_width
  seq(m.states._length, 8), seq(m.actions._length, 1), seq(m.rewards._length, 8);
  prim(4);  // task
  return at;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 6 || argc > 9) {
    std::fprintf(stderr,
                 "usage: bench_ingest DOMAIN STATUS_JSON EXPERIMENT_ID SEED N [RATE [FIRST "
                 "[WAIT_FOR]]]\n");
    return 2;
  }
  dds::DomainOptions o;
  std::uint64_t seed = 0;
  int n = 0;
  double rate = 0;
  long first = 0, wait_for = 0;
  try {  // std::sto* throw on text that is no number
    o.domain_id = static_cast<std::uint32_t>(std::stoul(argv[1]));
    seed = std::stoull(argv[4]);
    n = std::stoi(argv[5]);
    if (argc >= 7) rate = std::stod(argv[6]);
    if (argc >= 8) first = std::stol(argv[7]);
    wait_for = argc >= 9 ? std::stol(argv[8]) : first + n;
  } catch (const std::exception&) {
    return std::fprintf(stderr, "bench_ingest: DOMAIN, SEED, N and RATE must be numbers\n"), 2;
  }
  if (o.domain_id > 230 || n < 1 || !(rate >= 0 && rate <= 1e7) || first < 0 ||
      first > (1L << 40) || wait_for < 1 || wait_for > (1L << 41))
    return std::fprintf(stderr,
                        "bench_ingest: DOMAIN 0-230, N >= 1, RATE 0-1e7 episodes/s, FIRST >= 0, "
                        "WAIT_FOR >= 1\n"),
           2;
  const std::string status_path = argv[2], id = argv[3];
  // A pool of real episodes, reused under new indices (the learner checks the seed per index).
  EpisodeConfig cfg;
  auto policy = make_always_policy(SensingAction::kLookAtBall);
  const auto pool = run_episodes(cfg, *policy, 99, 0, 40, 2).value();
  // Each message is written from the pool under its own index and seed: the publisher's data is
  // hot in its cache, as a worker's just-finished episode is (and as ddsperf's one buffer is).
  std::vector<wire::EpisodeMessage> messages(pool.size());
  for (std::size_t i = 0; i < pool.size(); ++i)
    encode_episode({id, i, "bench", 0}, pool[i], messages[i]);
  long transitions = 0;
  std::size_t payload = 0;  // CDR bytes
  for (int i = 0; i < n; ++i) {
    const auto& m = messages[i % messages.size()];
    transitions += static_cast<long>(m.actions.size());
    payload += cdr_bytes(m.msg);
  }
  const std::size_t bytes = (payload + static_cast<std::size_t>(n) / 2) / static_cast<std::size_t>(n);
  // The secure mode's cost (scripts/bench_secure): the worker identity "bench"'s directory.
  if (const char* dir = std::getenv("BENCH_DDS_SECURITY_DIR"); dir && *dir)
    o.security = {dir, "worker", "", "bench"};
  auto p = dds::Participant::create(o);
  if (!p) return std::fprintf(stderr, "%s\n", p.error().c_str()), 1;
  // As worker "bench" sends: in its partition, which the learner reads as the sender.
  auto w =
      dds::open_writer<activesense_msg_EpisodeResult>(*p.value(), wire::worker_partition("bench"));
  if (!w) return std::fprintf(stderr, "%s\n", w.error().c_str()), 1;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (w->matched_readers() == 0) {
    if (std::chrono::steady_clock::now() > give_up)
      return std::fprintf(stderr, "bench_ingest: no learner on domain %s\n", argv[1]), 1;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  const auto stored_now = [&] {
    std::ifstream in(status_path);
    const auto j = nlohmann::json::parse(in, nullptr, false);
    return j.is_object() ? j.value("episodes_stored", 0L) : 0L;
  };
  for (int i = 0; i < n; ++i) {
    if (rate > 0)  // paced: episode i leaves at i / RATE (a late one leaves at once)
      std::this_thread::sleep_until(t0 +
                                    std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                        std::chrono::duration<double>(i / rate)));
    activesense_msg_EpisodeResult& m = messages[i % messages.size()].msg;
    m.episode_index = static_cast<std::uint64_t>(first + i);
    m.seed = episode_seed(seed, static_cast<std::uint64_t>(first + i));
    if (!w->write(m)) return 1;
  }
  w->flush();
  double publish_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // The status is written every --status-interval-s: the lag is at most that interval's
  // arrivals too high.
  const long stored_at_last_write = stored_now();
  const double publisher_cpu_s = double(std::clock() - c0) / CLOCKS_PER_SEC;
  // How long the writer waited for the learner's acknowledgements (its history was full).
  double throttled_s = 0;
  if (dds_statistics* st = dds_create_statistics(w->get())) {
    dds_refresh_statistics(st);
    if (const auto* kv = dds_lookup_statistic(st, "time_throttle"))
      throttled_s = static_cast<double>(kv->u.u64) * 1e-9;
    dds_delete_statistics(st);
  }
  for (;;) {
    if (std::chrono::steady_clock::now() - t0 > std::chrono::seconds(120))
      return std::fprintf(stderr, "bench_ingest: the learner did not store everything\n"), 1;
    if (stored_now() >= wait_for) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "ingest: %d episodes, %ld transitions (%.1f per message, %zu CDR bytes per message on average) "
      "in %.3f s "
      "(publishing %.3f s, %.3f s of it waiting for acknowledgements, %.3f s CPU): %.0f "
      "transitions/s, %.0f episodes/s\n",
      n, transitions, static_cast<double>(transitions) / n, bytes, s, publish_s, throttled_s,
      publisher_cpu_s, transitions / s, n / s);
  if (rate > 0)
    std::printf(
        "paced: offered %.0f episodes/s, published at %.0f episodes/s; stored when the last was "
        "written %ld (lag %ld episodes), all stored %.3f s after the last write\n",
        rate, n / publish_s, stored_at_last_write, wait_for - stored_at_last_write, s - publish_s);
  return 0;
}
