#include "flyvo/reloc/keyframe_database.h"

#include <algorithm>
#include <string>

namespace flyvo::reloc {

Status KeyframeDatabaseConfig::validate() const {
  if (word_count < 1)
    return {Errc::kInvalid, "keyframe database word_count = " + std::to_string(word_count) +
                                ": must be >= 1 (the vocabulary's words())"};
  if (max_keyframes < 1 || max_keyframes > 10'000'000)
    return {Errc::kInvalid, "keyframe database max_keyframes = " + std::to_string(max_keyframes) + ": must be 1..1e7"};
  if (max_postings < 1 || max_postings > 200'000'000)
    return {Errc::kInvalid, "keyframe database max_postings = " + std::to_string(max_postings) + ": must be 1..2e8"};
  return Status::ok();
}

KeyframeDatabase::KeyframeDatabase(const KeyframeDatabaseConfig& config) : config_(config) {}
KeyframeDatabase::~KeyframeDatabase() = default;

Result<std::unique_ptr<KeyframeDatabase>> KeyframeDatabase::create(const KeyframeDatabaseConfig& config) {
  if (Status s = config.validate(); !s) return s;
  std::unique_ptr<KeyframeDatabase> db(new KeyframeDatabase(config));
  const auto slots = static_cast<std::size_t>(config.max_keyframes);
  db->word_head_.assign(static_cast<std::size_t>(config.word_count), -1);
  db->postings_.resize(static_cast<std::size_t>(config.max_postings));
  db->slots_.resize(slots);
  db->acc_.assign(slots, 0.0f);
  db->common_.assign(slots, 0);
  db->stamp_.assign(slots, 0u);
  db->touched_.assign(slots, 0);
  db->candidates_.resize(slots);
  db->clear();
  return db;
}

std::size_t KeyframeDatabase::bytes(const KeyframeDatabaseConfig& config) {
  const auto slots = static_cast<std::size_t>(config.max_keyframes);
  return static_cast<std::size_t>(config.word_count) * sizeof(std::int32_t) +
         static_cast<std::size_t>(config.max_postings) * sizeof(Posting) +
         slots *
             (sizeof(Slot) + sizeof(float) + 2 * sizeof(std::int32_t) + sizeof(std::uint32_t) + sizeof(QueryResult));
}

void KeyframeDatabase::clear() {
  std::fill(word_head_.begin(), word_head_.end(), -1);
  const auto n = static_cast<std::int32_t>(postings_.size());
  for (std::int32_t i = 0; i < n; ++i)
    postings_[static_cast<std::size_t>(i)] = Posting{-1, 0.0f, -1, -1, i + 1 < n ? i + 1 : -1, 0};
  free_head_ = n > 0 ? 0 : -1;
  free_postings_ = n;
  for (Slot& s : slots_) s = Slot{};
  live_ = 0;
}

int KeyframeDatabase::findSlot(KeyframeId id) const {
  // A linear scan over the slots: ~1 us for 1000 keyframes, and no hash table to size.
  for (std::size_t i = 0; i < slots_.size(); ++i)
    if (slots_[i].used && slots_[i].id == id) return static_cast<int>(i);
  return -1;
}

int KeyframeDatabase::oldestSlot() const {
  int best = -1;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    if (slots_[i].used && (best < 0 || slots_[i].sequence < slots_[static_cast<std::size_t>(best)].sequence))
      best = static_cast<int>(i);
  }
  return best;
}

void KeyframeDatabase::releaseSlot(int slot) {
  Slot& s = slots_[static_cast<std::size_t>(slot)];
  std::int32_t p = s.first_posting;
  while (p >= 0) {
    Posting& post = postings_[static_cast<std::size_t>(p)];
    const std::int32_t next = post.kf_next;
    if (post.word_prev >= 0) {
      postings_[static_cast<std::size_t>(post.word_prev)].word_next = post.word_next;
    } else {
      word_head_[post.word] = post.word_next;
    }
    if (post.word_next >= 0) postings_[static_cast<std::size_t>(post.word_next)].word_prev = post.word_prev;
    post = Posting{-1, 0.0f, -1, -1, free_head_, 0};
    free_head_ = p;
    ++free_postings_;
    p = next;
  }
  s = Slot{};
  --live_;
}

Status KeyframeDatabase::add(KeyframeId id, std::int64_t t_ns, const BowVector& bow, std::span<KeyframeId> evicted,
                             int* evicted_count) {
  if (evicted_count != nullptr) *evicted_count = 0;
  if (bow.size() > config_.max_postings)
    return {Errc::kInvalid, "KeyframeDatabase::add: keyframe " + std::to_string(id) + " has " +
                                std::to_string(bow.size()) +
                                " words, more than max_postings = " + std::to_string(config_.max_postings)};
  for (const BowEntry& e : bow) {
    if (e.word >= static_cast<WordId>(config_.word_count))
      return {Errc::kInvalid, "KeyframeDatabase::add: keyframe " + std::to_string(id) + " has word " +
                                  std::to_string(e.word) + ", vocabulary has " + std::to_string(config_.word_count)};
  }
  if (findSlot(id) >= 0)
    return {Errc::kInvalid, "KeyframeDatabase::add: keyframe " + std::to_string(id) + " is already in the database"};

  int n_evicted = 0;
  while (live_ == config_.max_keyframes || free_postings_ < bow.size()) {
    if (config_.eviction == EvictionPolicy::kReject)
      return {Errc::kFull, "KeyframeDatabase::add: full (" + std::to_string(live_) + " keyframes, " +
                               std::to_string(free_postings_) + " free postings) and eviction is off"};
    const int old = oldestSlot();
    if (static_cast<std::size_t>(n_evicted) < evicted.size())
      evicted[static_cast<std::size_t>(n_evicted)] = slots_[static_cast<std::size_t>(old)].id;
    ++n_evicted;
    releaseSlot(old);
  }
  if (evicted_count != nullptr) *evicted_count = n_evicted;

  int slot = -1;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    if (!slots_[i].used) {
      slot = static_cast<int>(i);
      break;
    }
  }
  Slot& s = slots_[static_cast<std::size_t>(slot)];
  s.used = true;
  s.id = id;
  s.t_ns = t_ns;
  s.sequence = next_sequence_++;
  s.first_posting = -1;
  s.postings = bow.size();
  for (const BowEntry& e : bow) {
    const std::int32_t p = free_head_;
    Posting& post = postings_[static_cast<std::size_t>(p)];
    free_head_ = post.kf_next;
    --free_postings_;
    // Push at the head of the word's list: O(1), and the order inside a list does not matter.
    const std::int32_t head = word_head_[e.word];
    post = Posting{slot, e.weight, -1, head, s.first_posting, e.word};
    if (head >= 0) postings_[static_cast<std::size_t>(head)].word_prev = p;
    word_head_[e.word] = p;
    s.first_posting = p;
  }
  ++live_;
  return Status::ok();
}

bool KeyframeDatabase::remove(KeyframeId id) {
  const int slot = findSlot(id);
  if (slot < 0) return false;
  releaseSlot(slot);
  return true;
}

int KeyframeDatabase::score(const BowVector& query, const QueryParams& params) {
  if (++current_stamp_ == 0) {  // wrapped: clear the stamps once every 2^32 queries
    std::fill(stamp_.begin(), stamp_.end(), 0u);
    current_stamp_ = 1;
  }
  int touched = 0;
  for (const BowEntry& e : query) {
    if (e.word >= static_cast<WordId>(config_.word_count)) continue;
    const float qv = e.weight;
    for (std::int32_t p = word_head_[e.word]; p >= 0;) {
      const Posting& post = postings_[static_cast<std::size_t>(p)];
      const auto s = static_cast<std::size_t>(post.slot);
      if (stamp_[s] != current_stamp_) {
        stamp_[s] = current_stamp_;
        acc_[s] = 0.0f;
        common_[s] = 0;
        touched_[static_cast<std::size_t>(touched++)] = post.slot;
      }
      // For L1-normalised non-negative vectors DBoW2's 1 - 0.5|a-b|_1 is the sum of minima.
      acc_[s] += std::min(qv, post.weight);
      ++common_[s];
      p = post.word_next;
    }
  }
  const float norm = params.reference_score > 0.0f ? 1.0f / params.reference_score : 1.0f;
  int n = 0;
  for (int t = 0; t < touched; ++t) {
    const auto s = static_cast<std::size_t>(touched_[static_cast<std::size_t>(t)]);
    const Slot& slot = slots_[s];
    if (slot.id > params.max_id || common_[s] < params.min_common_words) continue;
    const float sc = acc_[s] * norm;
    if (sc < params.min_score) continue;
    candidates_[static_cast<std::size_t>(n++)] = QueryResult{slot.id, slot.t_ns, sc, common_[s]};
  }
  return n;
}

int KeyframeDatabase::query(const BowVector& query, const QueryParams& params, std::span<QueryResult> out) {
  const int n = score(query, params);
  const int m = std::min(n, static_cast<int>(out.size()));
  auto better = [](const QueryResult& a, const QueryResult& b) {
    return a.score != b.score ? a.score > b.score : a.id < b.id;
  };
  std::partial_sort(candidates_.begin(), candidates_.begin() + m, candidates_.begin() + n, better);
  std::copy(candidates_.begin(), candidates_.begin() + m, out.begin());
  return m;
}

int KeyframeDatabase::queryIslands(const BowVector& query, const QueryParams& params, const IslandParams& islands,
                                   std::span<Island> out) {
  const int n = score(query, params);
  if (n == 0 || out.empty()) return 0;
  const bool by_time = islands.max_gap_ns > 0;
  std::sort(candidates_.begin(), candidates_.begin() + n, [by_time](const QueryResult& a, const QueryResult& b) {
    if (by_time && a.t_ns != b.t_ns) return a.t_ns < b.t_ns;
    return a.id < b.id;
  });
  // Sweep in id (or time) order, closing an island at each gap; `out` keeps the best islands
  // so far, sorted, by insertion (out is small: a handful of islands).
  int count = 0;
  Island cur;
  auto flush = [&](const Island& isl) {
    auto better = [](const Island& a, const Island& b) {
      return a.score != b.score ? a.score > b.score : a.best_id < b.best_id;
    };
    int pos = count;
    if (count < static_cast<int>(out.size())) {
      ++count;
    } else if (!better(isl, out[static_cast<std::size_t>(count - 1)])) {
      return;
    } else {
      pos = count - 1;
    }
    while (pos > 0 && better(isl, out[static_cast<std::size_t>(pos - 1)])) {
      out[static_cast<std::size_t>(pos)] = out[static_cast<std::size_t>(pos - 1)];
      --pos;
    }
    out[static_cast<std::size_t>(pos)] = isl;
  };
  for (int i = 0; i < n; ++i) {
    const QueryResult& r = candidates_[static_cast<std::size_t>(i)];
    bool joins = false;
    if (i > 0) {
      const QueryResult& prev = candidates_[static_cast<std::size_t>(i - 1)];
      joins = by_time ? (r.t_ns - prev.t_ns <= islands.max_gap_ns) : (r.id - prev.id <= islands.max_id_gap);
    }
    if (!joins) {
      if (i > 0) flush(cur);
      cur = Island{r.id, r.id, r.id, r.score, 0.0f, 0};
    }
    cur.last_id = r.id;
    cur.score += r.score;
    ++cur.members;
    if (r.score > cur.best_score) {
      cur.best_score = r.score;
      cur.best_id = r.id;
    }
  }
  flush(cur);
  return count;
}

}  // namespace flyvo::reloc
