// common/dds on a real Cyclone DDS domain (loopback): partitions keep one worker's orders from the
// others, a reader's on_data listener takes into application-owned samples whose buffers Cyclone
// reuses, bad partition names are refused with a message, only a worker's own partition names a
// worker, a writer's partition is known once it is matched (and nothing for what names no writer),
// and an operator's Cyclone configuration file (--dds-config) is applied after the generated
// settings.
#include "dds/dds.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include "support/eventually.hpp"
#include "wire/messages.hpp"
#include "wire/topics.hpp"

namespace activesense::dds {
namespace {

using Clock = std::chrono::steady_clock;

std::unique_ptr<Participant> participant(std::uint32_t domain) {
  DomainOptions o;
  o.domain_id = domain;
  auto p = Participant::create(o);
  EXPECT_TRUE(p) << p.error();
  return p ? std::move(p.value()) : nullptr;
}

constexpr testing_support::Eventually eventually{10, std::chrono::milliseconds(5)};

TEST(Dds, AnOrderPartitionReachesOnlyItsWorker) {
  auto p = participant(121);
  ASSERT_TRUE(p);
  auto to_a = open_writer<activesense_msg_WorkOrder>(*p, wire::worker_partition("a"));
  auto reader_a = open_reader<activesense_msg_WorkOrder>(*p, {}, wire::worker_partition("a"));
  auto reader_b = open_reader<activesense_msg_WorkOrder>(*p, {}, wire::worker_partition("b"));
  ASSERT_TRUE(to_a && reader_a && reader_b);
  ASSERT_TRUE(eventually([&] { return to_a->matched_readers() >= 1; }));
  EXPECT_EQ(to_a->matched_readers(), 1);  // b's reader is in another partition
  activesense_msg_WorkOrder m{};
  const std::string experiment = "x", worker = "a", config = "{}";
  m.experiment_id = borrow_string(experiment);
  m.worker_id = borrow_string(worker);
  m.config_json = borrow_string(config);
  m.order_id = 7;
  ASSERT_TRUE(to_a->write(m));
  std::uint64_t got_a = 0;
  ASSERT_TRUE(eventually([&] {
    reader_a->take([&](const activesense_msg_WorkOrder& o) { got_a = o.order_id; });
    return got_a != 0;
  }));
  EXPECT_EQ(got_a, 7u);
  EXPECT_EQ(reader_b->take([](const activesense_msg_WorkOrder&) {}), 0);
}

TEST(Dds, PartitionNamesWithWildcardsAreRefused) {
  auto p = participant(121);
  ASSERT_TRUE(p);
  auto w = open_writer<activesense_msg_WorkOrder>(*p, "orders.*");
  ASSERT_FALSE(w);
  EXPECT_NE(w.error().find("wildcard"), std::string::npos) << w.error();
  // Worker ids are made safe rather than refused.
  EXPECT_EQ(wire::worker_partition("w*1?"), "activesense.worker.w_1_");
}

// The worker a partition names: only one worker_partition makes from a valid worker id; every
// malformed partition names no one (its samples are then nobody's, and rejected).
TEST(Dds, OnlyAWorkersOwnPartitionNamesAWorker) {
  EXPECT_EQ(wire::worker_of_partition("activesense.worker.w1"), "w1");
  EXPECT_EQ(wire::worker_of_partition(wire::worker_partition("worker-0")), "worker-0");
  EXPECT_EQ(wire::worker_of_partition("activesense.worker." + std::string(128, 'a')),
            std::string(128, 'a'));
  for (const std::string& bad : {
           std::string(),
           std::string("activesense.worker."),
           std::string("activesense.worker"),
           std::string("activesense.workerw1"),
           std::string("Activesense.worker.w1"),
           std::string("activesense.role.learner"),
           std::string("activesense.worker.../x"),
           std::string("activesense.worker.w1/../w2"),
           std::string("activesense.worker.*"),
           std::string("activesense.worker.w?"),
           std::string("activesense.worker.w1 "),
           std::string("activesense.worker. w1"),
           std::string("activesense.worker.-w1"),
           std::string("activesense.worker." + std::string(129, 'a')),
           std::string("activesense.worker." + std::string(1 << 20, 'a')),
           std::string("activesense.worker.w1\0w2", 25),
           std::string("activesense.worker.\0", 20),
           std::string("activesense.worker.w\xc3\xa9"),
           std::string("x.activesense.worker.w1"),
       })
    EXPECT_EQ(wire::worker_of_partition(bad), "") << "'" << bad.substr(0, 60) << "'";
}

// dds::WriterPartitions on a real domain (64, used by no other test): a writer matched by the
// reader is known (when matched, through the listener); a handle that names no writer, a reader
// that is no reader, and a writer in two partitions name no partition, and nothing crashes.
TEST(Dds, WriterPartitionsNameMatchedWritersOnly) {
  auto p = participant(64);
  ASSERT_TRUE(p);
  WriterPartitions table;
  auto reader = open_reader<activesense_msg_Heartbeat>(*p, {}, wire::kWorkerPartitions, &table);
  ASSERT_TRUE(reader) << reader.error();
  EXPECT_FALSE(table.find(reader->get(), 0));
  EXPECT_FALSE(table.find(reader->get(), 0x123456789abcdefULL));
  EXPECT_FALSE(table.find(-1, 1));
  EXPECT_FALSE(table.find(0, 1));
  table.learn(-1);
  table.learn(0);
  EXPECT_TRUE(WriterPartitions::matched(-1).empty());
  EXPECT_TRUE(WriterPartitions::matched(reader->get()).empty());

  auto w1 = open_writer<activesense_msg_Heartbeat>(*p, wire::worker_partition("w1"));
  ASSERT_TRUE(w1);
  // A writer in two partitions (both fit the reader's pattern) is nobody's.
  dds_qos_t* q = dds_create_qos();
  const char* two[] = {"activesense.worker.w2", "activesense.worker.w3"};
  dds_qset_partition(q, 2, two);
  const dds_entity_t pub = dds_create_publisher(p->get(), q, nullptr);
  dds_delete_qos(q);
  ASSERT_GT(pub, 0);
  auto topic = p->topic(&activesense_msg_Heartbeat_desc, Topic<activesense_msg_Heartbeat>::name,
                        Topic<activesense_msg_Heartbeat>::qos);
  ASSERT_TRUE(topic);
  const dds_entity_t both = dds_create_writer(pub, topic.value(), nullptr, nullptr);
  ASSERT_GT(both, 0);
  ASSERT_TRUE(eventually([&] { return WriterPartitions::matched(reader->get()).size() == 2; }));
  std::map<std::string, int> partitions;
  for (const dds_instance_handle_t h : WriterPartitions::matched(reader->get())) {
    const auto found = table.find(-1, h);  // recorded when matched: no reader needed
    ASSERT_TRUE(found);
    ++partitions[*found];
  }
  EXPECT_EQ(partitions, (std::map<std::string, int>{{"", 1}, {"activesense.worker.w1", 1}}));
  dds_delete(pub);
}

TEST(Dds, TheListenerTakesIntoOwnedSamplesWhoseBuffersAreReused) {
  auto p = participant(122);
  ASSERT_TRUE(p);
  // Only the receive thread touches these until it is done (the main thread waits on `taken`).
  OwnedSample<activesense_msg_EpisodeResult> sample(&activesense_msg_EpisodeResult_desc);
  std::vector<const double*> buffers;
  std::vector<std::uint64_t> indices;
  std::atomic<int> taken{0};
  auto r = open_reader<activesense_msg_EpisodeResult>(*p, [&](dds_entity_t reader) {
    activesense_msg_EpisodeResult* into[1] = {&sample.value};
    dds_sample_info_t info[1];
    while (Reader<activesense_msg_EpisodeResult>::take_into(reader, into, info, 1) == 1)
      if (info[0].valid_data) {
        buffers.push_back(sample.value.states._buffer);
        indices.push_back(sample.value.episode_index);
        taken.fetch_add(1);
      }
  });
  auto w = open_writer<activesense_msg_EpisodeResult>(*p);
  ASSERT_TRUE(r && w);
  ASSERT_TRUE(eventually([&] { return w->matched_readers() == 1; }));
  wire::EpisodeMessage m;
  m.experiment_id = "x";
  m.worker_id = "w";
  m.states.assign(2 * wire::kStateWidth, 1.5);
  m.actions = {0};
  m.rewards = {-0.05};
  m.msg.experiment_id = borrow_string(m.experiment_id);
  m.msg.worker_id = borrow_string(m.worker_id);
  m.msg.state_width = wire::kStateWidth;
  m.msg.states = borrow_sequence<dds_sequence_double>(m.states);
  m.msg.actions = borrow_sequence<dds_sequence_octet>(m.actions);
  m.msg.rewards = borrow_sequence<dds_sequence_double>(m.rewards);
  for (std::uint64_t i = 1; i <= 3; ++i) {
    m.msg.episode_index = i;
    ASSERT_TRUE(w->write(m.msg));
    w->flush();
    ASSERT_TRUE(eventually([&] { return taken.load() == static_cast<int>(i); }));
  }
  EXPECT_EQ(indices, (std::vector<std::uint64_t>{1, 2, 3}));
  ASSERT_EQ(buffers.size(), 3u);
  EXPECT_EQ(buffers[1], buffers[0]);  // same size: deserialised into the same buffer
  EXPECT_EQ(buffers[2], buffers[0]);
  EXPECT_EQ(sample.value.states._length, 2u * wire::kStateWidth);
  EXPECT_EQ(sample.value.states._buffer[3], 1.5);
}

// The Policy message (a nested basis struct, sequences of strings and doubles) survives Cyclone's
// serialisation: what a worker takes decodes to the policy the learner wrote, bit for bit.
TEST(Dds, APolicyWithItsWholeBasisCrossesTheDomain) {
  auto p = participant(124);
  ASSERT_TRUE(p);
  auto w = open_writer<activesense_msg_Policy>(*p);
  auto r = open_reader<activesense_msg_Policy>(*p);
  ASSERT_TRUE(w && r);
  ASSERT_TRUE(eventually([&] { return w->matched_readers() == 1; }));
  LinearPolicyData d;
  d.basis.opponent = true;
  d.basis.held_block = true;
  d.basis.tiling_one_edges_cm = {12, 24, 36, 48, 60};
  d.basis.opponent_distance_scale = 0.01;
  d.epsilon = 0.25;
  for (int i = 0; i < d.basis.size(); ++i) d.weights.push_back(0.001 * i - 0.2);
  const wire::Policy sent{wire::ExperimentId::parse("exp").value(), 5, d};
  wire::PolicyScratch scratch;
  ASSERT_TRUE(w->write(wire::to_message(sent, scratch)));
  std::optional<wire::Policy> got;
  ASSERT_TRUE(eventually([&] {
    r->take([&](const activesense_msg_Policy& m) {
      auto decoded = wire::decode_policy(m);
      EXPECT_TRUE(decoded) << decoded.error();
      if (decoded) got = std::move(decoded.value());
    });
    return got.has_value();
  }));
  EXPECT_EQ(got->version, 5);
  ASSERT_TRUE(got->linear);
  EXPECT_EQ(got->linear->basis.id(), d.basis.id());
  EXPECT_EQ(got->linear->basis.tiling_one_edges_cm, d.basis.tiling_one_edges_cm);
  EXPECT_EQ(got->linear->basis.opponent_distance_scale, 0.01);
  EXPECT_EQ(got->linear->epsilon, 0.25);
  EXPECT_EQ(got->linear->weights, d.weights);
}

TEST(Dds, FlowControlSettingsReachCycloneAndTheDomainStillCarriesData) {
  DomainOptions o;
  o.domain_id = 123;
  o.write_window_bytes = 64 << 10;
  o.receive_buffer_bytes = 128 << 10;
  const std::string xml = cyclone_config(o);
  EXPECT_NE(xml.find("<WhcHigh>65536B</WhcHigh>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<WhcLow>32768B</WhcLow>"), std::string::npos) << xml;
  EXPECT_NE(xml.find("<SocketReceiveBufferSize max=\"131072B\"/>"), std::string::npos) << xml;
  // Cyclone rejects watermarks it cannot use (a low mark above the high one, say) at creation.
  auto p = Participant::create(o);
  ASSERT_TRUE(p) << p.error();
  auto w = open_writer<activesense_msg_Heartbeat>(*p.value());
  auto r = open_reader<activesense_msg_Heartbeat>(*p.value());
  ASSERT_TRUE(w && r);
  ASSERT_TRUE(eventually([&] { return w->matched_readers() == 1; }));
  const std::string id = "p", role = "worker";
  activesense_msg_Heartbeat hb{};
  hb.process_id = borrow_string(id);
  hb.role = borrow_string(role);
  hb.sequence_number = 42;
  std::uint64_t got = 0;
  ASSERT_TRUE(eventually([&] {
    EXPECT_TRUE(w->write(hb).ok());
    r->take([&](const activesense_msg_Heartbeat& m) { got = m.sequence_number; });
    return got == 42;
  }));
}

// The interface and the peers become XML attribute text: what is not a name, an address or
// host[:port] is refused before Cyclone sees it, by the domain itself as by the flags (review of
// #16). No domain is created (domain 102 named, never opened).
TEST(Dds, InterfaceAndPeerValuesThatCouldBeMarkupAreRefused) {
  for (const char* ok : {"lo", "eth0", "br-1a2b.100", "192.168.1.2", "fe80::1", "veth_x:1"})
    EXPECT_TRUE(check_interface_name(ok)) << ok;
  for (const std::string& bad :
       std::vector<std::string>{std::string(), std::string("lo\""), std::string("<lo>"),
                                std::string("../lo"), std::string("lo lo"), std::string("lo&amp;"),
                                std::string(65, 'e'), std::string("lo\0x", 4)})
    EXPECT_FALSE(check_interface_name(bad)) << bad;
  for (const char* ok : {"localhost", "10.0.0.2", "10.0.0.2:7410", "api.example-1.org", "[::1]",
                         "[fe80::1]:7400", "h:65535", "h:1"})
    EXPECT_TRUE(check_peer_address(ok)) << ok;
  for (const std::string& bad : std::vector<std::string>{
           "", "a\"b", "<x/>", "../etc", "h:", "h:0", "h:65536", "h:7400x", "h:1:2", "[::1",
           "[::1]x", "[zz::1]", "[]", ":7400", "h/x", std::string(254, 'h')})
    EXPECT_FALSE(check_peer_address(bad)) << bad;
  DomainOptions o;
  o.domain_id = 102;
  o.interface = "lo\"/><Peers><Peer address=\"evil";
  auto p = Participant::create(o);
  ASSERT_FALSE(p);
  EXPECT_NE(p.error().find("is not an interface name"), std::string::npos) << p.error();
  o.interface = "lo";
  o.peers = {"localhost", "x\"y"};
  auto q = Participant::create(o);
  ASSERT_FALSE(q);
  EXPECT_NE(q.error().find("peer 'x\"y'"), std::string::npos) << q.error();
}

// deploy/'s unicast configuration reaches Cyclone through --dds-config: the file is read after the
// generated settings (its values win), ${VAR} is expanded, and without an interface of ours the
// file's is the only one (two would make Cyclone use both). Cyclone's own trace, written where the
// file says, shows what it applied. DDS domain 220.
TEST(Dds, AnOperatorsConfigurationFileIsAppliedAfterTheFlags) {
  const std::string dir = testing::TempDir() + "/dds-config-test";
  std::filesystem::create_directories(dir);
  const std::string trace = dir + "/trace.log", file = dir + "/operator.xml";
  std::filesystem::remove(trace);
  {
    std::ofstream out(file);
    out << "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface "
           "name=\"${ACTIVESENSE_TEST_DDS_INTERFACE}\"/></Interfaces></General><Discovery>"
           "<MaxAutoParticipantIndex>${ACTIVESENSE_TEST_DDS_MAX:-77}</MaxAutoParticipantIndex>"
           "</Discovery><Tracing><Verbosity>config</Verbosity><OutputFile>"
        << trace << "</OutputFile></Tracing></Domain></CycloneDDS>";
  }
  ::setenv("ACTIVESENSE_TEST_DDS_INTERFACE", "lo", 1);
  DomainOptions o;
  o.domain_id = 220;
  o.interface.clear();
  o.max_participants_per_host = 64;
  o.config_file = file;
  const std::string xml = cyclone_config(o);
  EXPECT_EQ(xml.find("NetworkInterface"), std::string::npos) << xml;
  EXPECT_NE(xml.find(",file://" + file), std::string::npos) << xml;
  EXPECT_EQ(network_text(o), "the interface of " + file);
  {
    auto p = Participant::create(o);
    ASSERT_TRUE(p) << p.error();
  }
  std::ifstream in(trace);
  ASSERT_TRUE(in) << "Cyclone wrote no trace: the file was not applied";
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("MaxAutoParticipantIndex/#text: 77"), std::string::npos) << text;
  EXPECT_NE(text.find("NetworkInterface[@name]: lo"), std::string::npos) << text;
  EXPECT_EQ(text.find("NetworkInterface[@name]: lo {0}"), std::string::npos)
      << "the generated settings named an interface too:\n"
      << text;
}

// A value Cyclone cannot read, an element it does not know, another program's XML, an ELF
// binary, a truncated document and an empty file: each fails the domain with a message naming the
// file, and nothing crashes. A ${VAR} that expands to markup stays one attribute's text.
TEST(Dds, AConfigurationFileCycloneRefusesFailsTheDomainWithItsName) {
  const std::string file = testing::TempDir() + "/dds-config-bad.xml";
  for (const std::string& text : std::vector<std::string>{
           "<CycloneDDS><Domain id=\"any\"><Discovery><MaxAutoParticipantIndex>many"
           "</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>",
           "<CycloneDDS><Domain id=\"any\"><Discovery><MaxAutoParticipantIndex>"
           "${ACTIVESENSE_TEST_DDS_UNSET}</MaxAutoParticipantIndex></Discovery></Domain>"
           "</CycloneDDS>",
           "<CycloneDDS><Domain id=\"any\"><Bogus>1</Bogus></Domain></CycloneDDS>",
           "<html><body>not a configuration</body></html>",
           // An ELF header's first ten bytes (the literal holds no more: ASan caught a 12).
           std::string("\x7f"
                       "ELF\x02\x01\x01\0\0\0",
                       10),
           "<CycloneDDS><Domain id=\"any\"><General>", ""}) {
    {
      std::ofstream out(file, std::ios::binary | std::ios::trunc);
      out << text;
    }
    DomainOptions o;
    o.domain_id = 220;
    o.config_file = file;
    auto p = Participant::create(o);
    if (text.empty()) {
      // Cyclone reads an empty source as no settings at all: the domain is the flags' one.
      EXPECT_TRUE(p) << p.error();
      continue;
    }
    ASSERT_FALSE(p) << text;
    EXPECT_NE(p.error().find("with " + file), std::string::npos) << p.error();
  }
  {
    std::ofstream out(file, std::ios::trunc);
    out << "<CycloneDDS><Domain id=\"any\"><Discovery><Peers><Peer address=\""
           "${ACTIVESENSE_TEST_DDS_PEER}\"/></Peers></Discovery></Domain></CycloneDDS>";
  }
  ::setenv("ACTIVESENSE_TEST_DDS_PEER", "127.0.0.1\"/><Peer address=\"10.0.0.1", 1);
  DomainOptions o;
  o.domain_id = 220;
  o.config_file = file;
  auto p = Participant::create(o);
  EXPECT_TRUE(p) << p.error();  // the odd address is skipped with Cyclone's warning
}

}  // namespace
}  // namespace activesense::dds
