// The wire contract: every DDS message's C++ type, its encoding to the idlc-generated C type, and
// its decoding, which validates everything a sender could get wrong (ids through ExperimentId,
// states as ExperimentState, every double finite, sizes and ranges bounded) and names the field it
// refuses. A bad message is an error value the receiver logs or counts, never a crash. Topic names
// and QoS are in wire/topics.hpp. The room links common/status, common/policy (augmented states,
// actions, the basis), the proto types, nlohmann-json and the DDS transport, and nothing of the
// simulator, the filter or Eigen: the REST API links it alone.
//
// Design decisions:
// - Encoding borrows: to_message(x) returns a C struct whose strings and sequences point into x
//   (valid while x lives unchanged), so writing costs no copy; to_message of a temporary is
//   deleted, as its message would dangle. Only an episode is flattened, into
//   an EpisodeMessage that owns the flat arrays and is reused from episode to episode.
// - Decoding an episode (the learner's ingest hot path) returns an EpisodeView: views into the
//   received sample, checked in place, with no allocation and no copy; the store writes the
//   sample's arrays as they came. The learner's sample is Cyclone's own serialised form
//   (view_episode_cdr reads its XCDR1 in place, bounds-checked), so Cyclone never copies the
//   arrays out of it either. The owning wire::Episode is for everything off that path.
// - The conversion between the episode room's EpisodeResult and this wire form lives in
//   common/episode/episode_wire.hpp (library as_episode_wire, which links both): the wire never
//   sees the simulator. It static_asserts that the outcome codes agree.
// - An episode's miss distance may be +infinity with outcome "miss" (the ball never reached the
//   goal line, as EpisodeResult says); NaN, -infinity and infinity with any other outcome are
//   refused. Every other double of every message must be finite.
// - A policy carries its whole basis (flags, tilings, scales, feature count) and its action
//   names, as the policy file does: decoding rebuilds the Basis and refuses one that disagrees
//   with itself (an id that does not match the flags, a feature count or weight count that does
//   not match the flags, edges not increasing, a scale that is not finite and positive), NaN
//   weights, and actions other than the nine in their order. Version 0 is the random policy and
//   carries no basis and no weights; any other version must carry both.
// - Bounds (a hostile sender cannot make a receiver allocate without limit beyond what Cyclone
//   already received): configurations and reports up to 1 MiB, warm starts up to 64 MiB, an
//   policies and evaluation results up to 1 MiB, an
//   episode up to 2^20 transitions, an order up to 10,000 episodes, episode indices below 2^40
//   (the store's keys), worker ids as process ids (ExperimentId's characters, up to 128).
// - Claims: an Experiment names the learner assigned (kAnyLearner "*" in the single-learner
//   direct mode of submit-dds and --experiment files; empty: unassigned, no learner runs it) and
//   the attempt (>= 1); its state is only RUNNING (run it) or STOPPED (stop it). Statuses, batch
//   reports and evaluations carry the learner and attempt that produced them, so the API keeps
//   only what the learner it assigned sends. A status may name no learner (attempt 0) only as a
//   refusal's answer.
// - A batch report carries the policy file learned after its batch: the decoder parses it
//   (policy_from_json) and refuses one of another experiment or of a version other than batch + 1,
//   as a robot will download exactly these bytes. The warm start (last batch only) and an
//   evaluation's results are bounded but not parsed here (the warm start needs the training room;
//   results are the evaluation room's); a task's JSON likewise belongs to the worker.
// - An episode of an evaluation task (task >= 1) may carry zero transitions, and then no states:
//   only its facts. A training episode (task 0) needs at least one transition.
// - A submission whose id is no ExperimentId is answered by a Refusal: a FAILED status under the
//   id as sent (at most 256 bytes), on DDS only; no decoder accepts it as a status.
// - Topic names and QoS are bound per type in wire/topics.hpp (specialising dds::Topic), so the
//   transport opens endpoints by type and knows no message. A configure-time check in
//   common/CMakeLists.txt keeps as_dds and as_wire off the simulator, filter, episode room and
//   Eigen.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "activesense.h"
#include "policy/augmented_state.hpp"
#include "policy/sensing_policy.hpp"
#include "status/result.hpp"
#include "wire/experiment_id.hpp"
#include "wire/experiment_state.hpp"

namespace activesense::wire {

inline constexpr std::size_t kMaxConfigBytes = std::size_t{1} << 20;
inline constexpr std::size_t kMaxWarmStartBytes = std::size_t{64} << 20;
inline constexpr std::size_t kMaxReportBytes = std::size_t{1} << 20;
inline constexpr std::size_t kMaxErrorBytes = std::size_t{64} << 10;
inline constexpr std::size_t kMaxTransitions = std::size_t{1} << 20;
inline constexpr std::size_t kMaxOrderEpisodes = 10'000;
inline constexpr std::uint64_t kMaxEpisodeIndex = (std::uint64_t{1} << 40) - 1;
inline constexpr std::size_t kMaxPolicyBytes = std::size_t{1} << 20;
inline constexpr std::size_t kMaxResultsBytes = std::size_t{1} << 20;
inline constexpr std::size_t kMaxTaskBytes = std::size_t{1} << 20;
// The learner id of the direct mode: any learner runs it (one learner only; see the header).
inline constexpr std::string_view kAnyLearner = "*";

// "" (none), kAnyLearner, or a process id, as an Experiment may name its learner.
Status check_assigned_learner(std::string_view text, std::string_view field = "learner_id");

// ---- Experiment: an experiment to run (the `activesense train` configuration as JSON, and an
// optional warm start in the warm_start.json format; empty for none), and its claim. The
// defaults are the direct mode's (submit-dds): any learner, attempt 1, RUNNING.
struct Experiment {
  ExperimentId id;
  std::string config_json;
  std::string warm_start_json;
  std::string learner_id = std::string(kAnyLearner);  // "", "*" or a process id
  std::int32_t attempt = 1;                           // >= 1
  ExperimentState state = ExperimentState::kRunning;  // kRunning or kStopped only
};
activesense_msg_Experiment to_message(const Experiment& e);
activesense_msg_Experiment to_message(const Experiment&& e) = delete;  // would dangle
Result<Experiment> decode_experiment(const activesense_msg_Experiment& m);

// ---- WorkOrder: episodes one worker is to run under one policy version.
struct WorkOrder {
  ExperimentId experiment;
  std::string worker_id;
  std::uint64_t order_id = 0;  // > 0, increasing per learner
  std::int64_t policy_version = 0;
  std::string config_json;
  std::vector<std::uint64_t> episode_indices;  // 1 to kMaxOrderEpisodes, each <= kMaxEpisodeIndex
  std::string task_json = {};  // empty: training; else an evaluation task (at most kMaxTaskBytes)
};
activesense_msg_WorkOrder to_message(const WorkOrder& o);
activesense_msg_WorkOrder to_message(const WorkOrder&& o) = delete;
Result<WorkOrder> decode_work_order(const activesense_msg_WorkOrder& m);

// ---- Policy: the sensing policy of an experiment at one version.
struct Policy {
  ExperimentId experiment;
  std::int64_t version = 0;
  std::optional<LinearPolicyData> linear;  // none: the random policy (version 0 only)
};
// Borrows from the policy and from `scratch`, which must outlive the message.
struct PolicyScratch {
  std::string basis_id;
};
activesense_msg_Policy to_message(const Policy& p, PolicyScratch& scratch);
activesense_msg_Policy to_message(const Policy&& p, PolicyScratch& scratch) = delete;
Result<Policy> decode_policy(const activesense_msg_Policy& m);
// The policy a worker acts with.
std::unique_ptr<SensingPolicy> make_sensing_policy(const Policy& p);
// A basis that can compute features: finite, increasing tiling edges, finite positive weight and
// scales. (The flags can be anything; the size follows from them.)
Status check_basis(const Basis& b);

// ---- EpisodeResult: one whole episode, all its transitions.
// The augmented state flattened: 7 scalars, 9 target pans, 3 opponent scalars, ball_held (0/1).
inline constexpr int kStateWidth = 20;
void flatten_state(const AugmentedState& s, double* out);
AugmentedState unflatten_state(const double* in);
// Outcome codes, as common/episode's Outcome: goal, miss, kick failure, lost ball, time limit.
inline constexpr std::uint8_t kOutcomeCodes = 5;
inline constexpr std::uint8_t kOutcomeMiss = 1;

// Who ran which episode, and how it ended: everything of an episode but its transitions.
struct EpisodeFacts {
  std::string_view experiment_id;
  std::uint64_t episode_index = 0;
  std::string_view worker_id;
  std::int64_t policy_version = 0;
  std::uint64_t seed = 0;
  std::uint8_t outcome = 0;
  double miss_distance_cm = 0.0;
  double total_return = 0.0;
  double duration_s = 0.0;
  std::uint32_t task = 0;  // 0: training; K >= 1: evaluation task K
};

// A decoded episode: views into the received sample (valid while it is), every check passed.
struct EpisodeView {
  EpisodeFacts facts;
  std::span<const double> states;  // (transitions + 1) × kStateWidth; empty when no transitions
  std::span<const std::uint8_t> actions;
  std::span<const double> rewards;
  std::size_t transitions() const { return actions.size(); }
  AugmentedState state(std::size_t t) const {
    return unflatten_state(states.data() + t * kStateWidth);
  }
  SensingAction action(std::size_t t) const { return action_at(actions[t]); }
};
// Checks a received episode; on success the view points into m.
Result<EpisodeView> decode_episode(const activesense_msg_EpisodeResult& m);
// Reads an EpisodeResult in the form Cyclone keeps a received sample in (XCDR1, native byte
// order: `cdr` is what follows the 4-byte encapsulation header) into `out`, whose strings and
// sequences then point into `cdr` (valid while it is; decode_episode checks it as any sample).
// False, with `out` unspecified, when the bytes are not such a message as a whole: a length past
// the end, a string without its terminating NUL, bytes left over, or states and rewards not at
// 8-byte aligned addresses (a misaligned double* would be undefined behaviour); the caller then
// has Cyclone deserialise the sample instead. Nothing is copied and nothing allocated.
bool view_episode_cdr(std::span<const unsigned char> cdr, activesense_msg_EpisodeResult& out);

// An episode ready to write: owns the copies of the ids and the flat arrays the message points
// into. Reused, it allocates only when an episode is longer than any before.
struct EpisodeMessage {
  std::string experiment_id, worker_id;
  std::vector<double> states, rewards;
  std::vector<std::uint8_t> actions;
  activesense_msg_EpisodeResult msg{};
};
// states.size() must be actions.size() + 1 and rewards.size() actions.size() (the sender's
// invariant; the receiver checks it again), or all three empty for an evaluation episode sent as
// its facts only (facts.task >= 1).
void encode_episode(const EpisodeFacts& facts, std::span<const AugmentedState> states,
                    std::span<const SensingAction> actions, std::span<const double> rewards,
                    EpisodeMessage& out);

// The view of an encoded message, unchecked (the sender's own: for storing what one encoded).
EpisodeView view_of(const EpisodeMessage& m);

// The owning form of an episode, for everything off the ingest path (tests, tools, the API).
struct Episode {
  ExperimentId experiment;
  std::uint64_t episode_index = 0;
  std::string worker_id;
  std::int64_t policy_version = 0;
  std::uint64_t seed = 0;
  std::uint8_t outcome = 0;
  double miss_distance_cm = 0.0;
  double total_return = 0.0;
  double duration_s = 0.0;
  std::vector<AugmentedState> states;
  std::vector<SensingAction> actions;
  std::vector<double> rewards;
  std::uint32_t task = 0;
};
Episode to_episode(const EpisodeView& v);
void encode_episode(const Episode& e, EpisodeMessage& out);

// ---- BatchReport: the learning-curve row of one batch (the JSON of learning_curve.jsonl), who
// learned it, the policy file learned after it and, on the last batch, the warm start.
struct BatchReport {
  ExperimentId experiment;
  std::int32_t batch = 0;  // >= 0
  std::string report_json;
  std::string learner_id = {};       // a process id
  std::int32_t attempt = 1;          // >= 1
  std::string policy_json = {};      // the policy file learned after the batch; <= kMaxPolicyBytes
  std::string warm_start_json = {};  // last batch only (else empty); <= kMaxWarmStartBytes
  // Filled in by decoding, from policy_json: batch + 1, or batch + 2 when the experiment was
  // warm-started (its version 1 is the warm start).
  std::int64_t policy_version = 0;
};
activesense_msg_BatchReport to_message(const BatchReport& r);
activesense_msg_BatchReport to_message(const BatchReport&& r) = delete;
Result<BatchReport> decode_batch_report(const activesense_msg_BatchReport& m);

// ---- ExperimentStatus: the learner's view of an experiment.
struct ExperimentStatus {
  ExperimentId experiment;
  ExperimentState state = ExperimentState::kPending;
  std::int32_t batches_done = 0;  // 0 <= done <= total
  std::int32_t batches_total = 0;
  std::int64_t policy_version = 0;  // >= 0
  std::uint64_t episodes_stored = 0;
  std::uint64_t rejected_samples = 0;
  std::string error;            // why, when FAILED; at most kMaxErrorBytes
  std::string learner_id = {};  // the learner that sent it; empty only in a refusal's answer
  std::int32_t attempt = 0;     // >= 1 with a learner id, 0 without
  Phase phase = Phase::kTraining;
  std::uint64_t phase_episodes_done = 0;  // <= phase_episodes_total
  std::uint64_t phase_episodes_total = 0;
  std::uint64_t unordered_samples = 0;  // since the learner started; apart from the rejected
};
activesense_msg_ExperimentStatus to_message(const ExperimentStatus& s);
activesense_msg_ExperimentStatus to_message(const ExperimentStatus&& s) = delete;
Result<ExperimentStatus> decode_status(const activesense_msg_ExperimentStatus& m);

// A FAILED status for a submission whose id is no ExperimentId, under the id as it was sent, so
// a submitter waiting for that id hears why. On DDS only: it names no file and no row. Ids longer
// than kMaxRefusedIdBytes are not answered (the receiver logs them); decode_status refuses these
// statuses like any other with a bad id (a submitter that checks its ids never waits for one).
inline constexpr std::size_t kMaxRefusedIdBytes = 256;
struct Refusal {
  std::string id_as_sent;
  std::string error;
};
// None when the id is too long to answer; the message borrows from r.
std::optional<activesense_msg_ExperimentStatus> to_message(const Refusal& r);
std::optional<activesense_msg_ExperimentStatus> to_message(const Refusal&& r) = delete;
// The id an undecodable Experiment was sent under (empty for none), for its Refusal.
std::string id_as_sent(const activesense_msg_Experiment& m);

// ---- Evaluation: an experiment's evaluation results (JSON, the evaluation room's format).
struct Evaluation {
  ExperimentId experiment;
  std::string learner_id;  // a process id
  std::int32_t attempt = 1;
  std::string results_json;  // a JSON object, at most kMaxResultsBytes
};
activesense_msg_Evaluation to_message(const Evaluation& e);
activesense_msg_Evaluation to_message(const Evaluation&& e) = delete;
Result<Evaluation> decode_evaluation(const activesense_msg_Evaluation& m);

// ---- Ack: what the results database holds of an experiment (from the API).
struct Ack {
  ExperimentId experiment;
  std::int32_t batches_stored = 0;  // every batch below it is stored; >= 0
  bool evaluation_stored = false;
};
activesense_msg_Ack to_message(const Ack& a);
activesense_msg_Ack to_message(const Ack&& a) = delete;
Result<Ack> decode_ack(const activesense_msg_Ack& m);

// ---- Heartbeat: liveness of a process.
enum class Role { kWorker, kLearner };
struct Heartbeat {
  std::string process_id;
  Role role = Role::kWorker;
  std::uint64_t sequence_number = 0;
  std::uint64_t episodes_done = 0;
};
activesense_msg_Heartbeat to_message(const Heartbeat& h);
activesense_msg_Heartbeat to_message(const Heartbeat&& h) = delete;
Result<Heartbeat> decode_heartbeat(const activesense_msg_Heartbeat& m);

}  // namespace activesense::wire
