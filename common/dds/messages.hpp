// Conversions between this project's types and the generated DDS messages, with the validation
// every incoming sample gets (dimensions, finite values, ranges): a bad message is an error value
// the receiver counts, never a crash. Topic names live here so every service spells them alike.
#pragma once

#include <string>
#include <vector>

#include "activesense.h"
#include "dds/dds.hpp"
#include "episode/episode.hpp"
#include "policy/sensing_policy.hpp"
#include "status/result.hpp"

namespace activesense::dds {

inline constexpr const char* kExperimentTopic = "activesense_Experiment";
inline constexpr const char* kWorkOrderTopic = "activesense_WorkOrder";
inline constexpr const char* kPolicyTopic = "activesense_Policy";
inline constexpr const char* kEpisodeTopic = "activesense_EpisodeResult";
inline constexpr const char* kBatchReportTopic = "activesense_BatchReport";
inline constexpr const char* kStatusTopic = "activesense_ExperimentStatus";
inline constexpr const char* kHeartbeatTopic = "activesense_Heartbeat";

// Each message type's topic: its type descriptor, name and QoS, so endpoints open by type alone.
template <class T>
struct Topic;
#define ACTIVESENSE_TOPIC(TYPE, NAME, QOS)                                     \
  template <>                                                                  \
  struct Topic<TYPE> {                                                         \
    static const dds_topic_descriptor_t* descriptor() { return &TYPE##_desc; } \
    static constexpr const char* name = NAME;                                  \
    static constexpr QosPreset qos = QOS;                                      \
  };
ACTIVESENSE_TOPIC(activesense_msg_Experiment, kExperimentTopic, QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_WorkOrder, kWorkOrderTopic, QosPreset::kReliableAll)
ACTIVESENSE_TOPIC(activesense_msg_Policy, kPolicyTopic, QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_EpisodeResult, kEpisodeTopic, QosPreset::kBulkStream)
ACTIVESENSE_TOPIC(activesense_msg_BatchReport, kBatchReportTopic, QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_ExperimentStatus, kStatusTopic, QosPreset::kLatestState)
ACTIVESENSE_TOPIC(activesense_msg_Heartbeat, kHeartbeatTopic, QosPreset::kLiveness)
#undef ACTIVESENSE_TOPIC

template <class T>
Result<Reader<T>> open_reader(Participant& p, std::function<void(dds_entity_t)> on_data = {},
                              const std::string& partition = "") {
  return Reader<T>::create(p, Topic<T>::descriptor(), Topic<T>::name, Topic<T>::qos,
                           std::move(on_data), partition);
}
template <class T>
Result<Writer<T>> open_writer(Participant& p, const std::string& partition = "") {
  return Writer<T>::create(p, Topic<T>::descriptor(), Topic<T>::name, Topic<T>::qos, partition);
}

// The partition of one worker's work orders: each order reaches only the worker it names,
// not every worker (an order carries the configuration, ~4.5 kB, and a cluster has many
// workers). Wildcard characters in the id are replaced.
std::string order_partition(const std::string& worker_id);

// The augmented state flattened: 7 scalars, 9 target pans, 3 opponent scalars, ball_held (0/1).
inline constexpr int kStateWidth = 20;
void flatten_state(const AugmentedState& s, double* out);
AugmentedState unflatten_state(const double* in);

// An episode ready to write: owns the flat arrays the message points into.
struct EpisodeMessage {
  std::string experiment_id, worker_id;
  std::vector<double> states, rewards;
  std::vector<std::uint8_t> actions;
  activesense_msg_EpisodeResult msg{};
};
void encode_episode(const std::string& experiment_id, std::uint64_t episode_index,
                    const std::string& worker_id, std::int64_t policy_version,
                    const EpisodeResult& e, EpisodeMessage& out);

// Checks a received episode (dimensions, finite values, ranges); the learner stores it as it came.
Status check_episode(const activesense_msg_EpisodeResult& m);

// The policy a worker acts with for a Policy message (version 0: random).
struct PolicyMessage {
  std::string experiment_id, basis_id;
  std::vector<double> weights;
  activesense_msg_Policy msg{};
};
void encode_policy(const std::string& experiment_id, std::int64_t version,
                   const LinearPolicyData* policy, PolicyMessage& out);
Result<std::unique_ptr<SensingPolicy>> decode_policy(const activesense_msg_Policy& m);

}  // namespace activesense::dds
