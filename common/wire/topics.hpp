// The topics of the contract: each message type's topic name and QoS preset (the binding
// dds::open_reader / dds::open_writer open endpoints by), and the partition that carries one
// worker's work orders. Every process spells them alike by including this file.
#pragma once

#include <string>

#include "activesense.h"
#include "dds/dds.hpp"

namespace activesense::dds {

#define ACTIVESENSE_TOPIC(TYPE, NAME, QOS)                                     \
  template <>                                                                  \
  struct Topic<TYPE> {                                                         \
    static const dds_topic_descriptor_t* descriptor() { return &TYPE##_desc; } \
    static constexpr const char* name = NAME;                                  \
    static constexpr QosPreset qos = QOS;                                      \
  };
ACTIVESENSE_TOPIC(activesense_msg_Experiment, "activesense_Experiment", QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_WorkOrder, "activesense_WorkOrder", QosPreset::kReliableAll)
ACTIVESENSE_TOPIC(activesense_msg_Policy, "activesense_Policy", QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_EpisodeResult, "activesense_EpisodeResult",
                  QosPreset::kBulkStream)
ACTIVESENSE_TOPIC(activesense_msg_BatchReport, "activesense_BatchReport", QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_ExperimentStatus, "activesense_ExperimentStatus",
                  QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_Heartbeat, "activesense_Heartbeat", QosPreset::kLiveness)
ACTIVESENSE_TOPIC(activesense_msg_Evaluation, "activesense_Evaluation", QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_Ack, "activesense_Ack", QosPreset::kLatestState)
#undef ACTIVESENSE_TOPIC

}  // namespace activesense::dds

namespace activesense::wire {

// The partition of one worker: its work orders (each reaches only the worker it names, not every
// worker: an order carries the configuration, ~4.5 kB, and a cluster has many workers), and the
// episodes and heartbeats it sends. In the secure mode each worker identity is granted its own
// partition alone (scripts/make-certs), so the partition a sample arrived in names its sender
// whatever its worker_id field says; readers of every worker use kWorkerPartitions.
// Worker ids are checked process ids (no wildcard can occur); any other character DDS would read
// as a wildcard is replaced all the same.
std::string worker_partition(const std::string& worker_id);
// The pattern every worker's partition fits (a reader's partition).
inline constexpr const char* kWorkerPartitions = "activesense.worker.*";
// The worker whose partition this is; empty for any other partition.
std::string worker_of_partition(const std::string& partition);
// Learners' heartbeats: granted to the learner identity alone, so a heartbeat read there is a
// learner's (the API's view of live learners, which assignment hands experiments to).
inline constexpr const char* kLearnerPartition = "activesense.role.learner";

}  // namespace activesense::wire
