// The learner's inbox; see inbox.hpp.
#include "inbox.hpp"

#include <dds/ddsi/ddsi_sertype.h>

#include <algorithm>
#include <cstring>
#include <utility>

namespace activesense::learner {

const std::string& Inbox::sender_of(dds_entity_t reader, dds_instance_handle_t writer) {
  if (auto it = senders_.find(writer); it != senders_.end()) return it->second;
  const auto partition = writers_.find(reader, writer);
  // A writer never recorded and no longer matched (gone before the listener could record it: not
  // seen in tests, where the matched listener always ran first) is not remembered either.
  if (!partition) {
    unknown_.clear();
    return unknown_;
  }
  std::string sender = wire::worker_of_partition(*partition);
  if (senders_.size() >= dds::WriterPartitions::kMaxWriters) senders_.clear();
  return senders_.emplace(writer, std::move(sender)).first->second;
}

void Inbox::take(dds_entity_t reader) {
  constexpr int kChunk = 64;
  std::lock_guard lock(mutex_);
  const bool was_empty = arrived_.empty();
  for (;;) {
    // Room: the spares, and the samples not yet made.
    const std::size_t room = spare_.size() + (kEpisodes - made_);
    if (room == 0) {
      backlog_ = true;
      break;
    }
    const int want = static_cast<int>(std::min<std::size_t>(kChunk, room));
    for (; spare_.size() < static_cast<std::size_t>(want); ++made_)
      spare_.push_back(std::make_unique<Arrival>(&activesense_msg_EpisodeResult_desc));
    // The last `want` spares, newest first, receive the samples.
    ddsi_serdata* got[kChunk];
    dds_sample_info_t info[kChunk];
    const int n = dds::take_cdr(reader, got, info, want);
    if (n <= 0) break;
    // Filled spares with valid data go to the inbox in arrival order; the rest stay spare.
    const auto filled = spare_.end() - n;
    for (int i = 0; i < n; ++i) {
      std::unique_ptr<Arrival>& a = spare_.end()[-1 - i];
      a->cdr.adopt(got[i]);
      if (!info[i].valid_data) {
        a->cdr.reset();
        continue;
      }
      if (type_ == nullptr) type_ = ddsi_sertype_ref(got[i]->type);
      if (!wire::view_episode_cdr(a->cdr.native_xcdr1(), a->message)) {
        ++deserialised_;
        a->message =
            a->cdr.to_sample(&a->sample.value) ? a->sample.value : activesense_msg_EpisodeResult{};
      }
      a->decoded.emplace(wire::decode_episode(a->message));
      a->sender = sender_of(reader, info[i].publication_handle);
      arrived_.push_back(std::move(a));
    }
    spare_.erase(std::remove(filled, spare_.end(), nullptr), spare_.end());
    if (n < want) break;
  }
  // Under a stream the main thread drains on its own every kDrainEvery; it is woken only for a
  // full batch, a backlog, or the first arrival after a quiet spell (a wake-up per episode cost
  // the learner a tenth of a core at 650 episodes/s, taken from the workers on the same cores).
  const bool wake =
      backlog_ || arrived_.size() >= kWakeBatch || (was_empty && !arrived_.empty() && quiet_);
  if (wake && !woken_ && wake_ != nullptr) {  // once per drain: raising takes Cyclone's locks
    woken_ = true;
    wake_->raise();
  }
}

const std::vector<std::unique_ptr<Inbox::Arrival>>& Inbox::collect(dds_entity_t reader,
                                                                   bool timed_out) {
  if (wake_ != nullptr) wake_->lower();  // before looking: an arrival after the swap raises it
  bool backlog = false;
  {
    std::lock_guard lock(mutex_);
    backlog = std::exchange(backlog_, false);
  }
  // Samples the inbox had no room for (or, after a quiet spell, any the listener missed) are
  // taken here, into the inbox too; if it fills again, the flag is raised and no one sleeps.
  if (backlog || (timed_out && quiet())) take(reader);
  {
    std::lock_guard lock(mutex_);
    handling_.swap(arrived_);
    quiet_ = handling_.empty();
    woken_ = false;
  }
  return handling_;
}

namespace {

std::size_t array_bytes(const activesense_msg_EpisodeResult& m) {
  return std::size_t{m.states._maximum} * sizeof(double) + m.actions._maximum +
         std::size_t{m.rewards._maximum} * sizeof(double);
}

// Cyclone grows a reused sample's strings for a longer one too, and never shrinks them; an id
// longer than the wire allows is refused by decode_episode only after it was received. Bounded
// by the text up to its first NUL (a string sent with one inside it is not seen whole here).
std::size_t string_bytes(const activesense_msg_EpisodeResult& m) {
  const auto text = [](const char* s) {
    return s == nullptr ? 0 : ::strnlen(s, Inbox::kKeptArrayBytes + 1);
  };
  return text(m.experiment_id) + text(m.worker_id);
}

}  // namespace

Inbox::~Inbox() {
  // Every sample goes before the type its serdata was made for.
  const auto release = [](std::vector<std::unique_ptr<Arrival>>& v) {
    for (auto& e : v) e->cdr.reset();
  };
  release(arrived_);
  release(handling_);
  release(spare_);
  if (type_ != nullptr) ddsi_sertype_unref(type_);
}

void Inbox::recycle() {
  for (auto& e : handling_) {
    e->decoded.reset();  // its views end with the sample's release
    e->cdr.reset();
    if (array_bytes(e->sample.value) > kKeptArrayBytes ||
        string_bytes(e->sample.value) > kKeptArrayBytes)
      e->sample.clear();
  }
  {
    std::lock_guard lock(mutex_);
    for (auto& e : handling_) spare_.push_back(std::move(e));
  }
  handling_.clear();
}

std::size_t Inbox::spare_array_bytes() {
  std::lock_guard lock(mutex_);
  std::size_t bytes = 0;
  for (const auto& e : spare_) bytes += array_bytes(e->sample.value);
  return bytes;
}

}  // namespace activesense::learner
