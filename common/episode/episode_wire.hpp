// An EpisodeResult (this room's) on the wire (common/wire's episode message), and back. Here,
// not in common/wire, because the wire must not see the simulator: this small library
// (as_episode_wire) links both rooms, and only processes that run or learn from episodes link it.
#pragma once

#include <cstdint>
#include <string_view>

#include "episode/episode.hpp"
#include "wire/messages.hpp"

namespace activesense {

static_assert(kOutcomeCount == wire::kOutcomeCodes, "the wire's outcome codes are Outcome's");
static_assert(static_cast<std::uint8_t>(Outcome::kMiss) == wire::kOutcomeMiss);

// Who ran an episode, for which experiment and under which policy version.
struct EpisodeAddress {
  std::string_view experiment_id;
  std::uint64_t episode_index = 0;
  std::string_view worker_id;
  std::int64_t policy_version = 0;
  std::uint32_t task = 0;  // 0: training; K >= 1: evaluation task K
};

// Flattens e into out (reused across episodes: no allocation once its arrays are large enough).
void encode_episode(const EpisodeAddress& address, const EpisodeResult& e,
                    wire::EpisodeMessage& out);
// The episode a decoded message holds (its outcome code is valid: decoding checked it).
EpisodeResult episode_result(const wire::EpisodeView& v);

}  // namespace activesense
