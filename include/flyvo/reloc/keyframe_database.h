#pragma once
// Keyframe database for place recognition: an inverted index (word -> postings of
// (keyframe, weight)) over a fixed pool, scored with DBoW2's L1 score and grouped into islands
// of neighbouring keyframes.
//
// Fixed capacity. Keyframe slots and postings are allocated once in create(); add(), remove()
// and query*() allocate nothing. Eviction policy: when a new keyframe finds no free slot, or
// not enough free postings for its words, the OLDEST keyframe (first added among those still
// present) is evicted and its postings are freed, repeatedly, until the new one fits
// (EvictionPolicy::kEvictOldest). With kReject the add fails with Errc::kFull instead.
//
// One owner: the thread that adds keyframes (the mapper) is also the one that queries, or the
// caller serialises them; query() uses internal scratch buffers.

#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "flyvo/core/status.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {

using KeyframeId = std::uint64_t;

enum class EvictionPolicy { kEvictOldest, kReject };

struct KeyframeDatabaseConfig {
  int word_count = 0;          // the vocabulary's words()
  int max_keyframes = 1000;    // keyframe slots
  int max_postings = 300'000;  // postings shared by all keyframes (one per distinct word)
  EvictionPolicy eviction = EvictionPolicy::kEvictOldest;

  Status validate() const;
};

struct QueryParams {
  int min_common_words = 1;  // a keyframe must share at least this many words to count
  float min_score = 0.0f;    // L1 score threshold (after normalisation, when it applies)
  // Only keyframes with id <= max_id are considered (leave out the recent, adjacent ones).
  KeyframeId max_id = std::numeric_limits<KeyframeId>::max();
  // DBoW2's normalised score eta = s / reference_score, with reference_score the score the
  // query gets against a view known to be the same place (e.g. the previous keyframe). <= 0:
  // raw scores.
  float reference_score = 0.0f;
};

struct QueryResult {
  KeyframeId id = 0;
  std::int64_t t_ns = 0;
  float score = 0.0f;  // L1 score in [0, 1] (or normalised)
  int common_words = 0;
};

struct IslandParams {
  // Keyframes whose ids differ by at most this join one island (DBoW2's temporal islands);
  // when max_gap_ns > 0, timestamps within max_gap_ns join instead.
  KeyframeId max_id_gap = 3;
  std::int64_t max_gap_ns = 0;
};

struct Island {
  KeyframeId first_id = 0;
  KeyframeId last_id = 0;
  KeyframeId best_id = 0;  // highest-scoring keyframe of the island
  float best_score = 0.0f;
  float score = 0.0f;  // sum of the members' scores (DBoW2's island score)
  int members = 0;
};

class KeyframeDatabase {
 public:
  static Result<std::unique_ptr<KeyframeDatabase>> create(const KeyframeDatabaseConfig& config);
  // Bytes create() allocates for `config`.
  static std::size_t bytes(const KeyframeDatabaseConfig& config);
  KeyframeDatabase(const KeyframeDatabase&) = delete;
  KeyframeDatabase& operator=(const KeyframeDatabase&) = delete;
  ~KeyframeDatabase();

  const KeyframeDatabaseConfig& config() const { return config_; }
  int size() const { return live_; }
  int freePostings() const { return free_postings_; }
  bool contains(KeyframeId id) const { return findSlot(id) >= 0; }

  // Adds a keyframe's BoW vector. Fails (kInvalid) on a duplicate id, a word outside the
  // vocabulary or a vector larger than max_postings; kFull when the pool is full and the
  // policy is kReject. `evicted` (optional, may be empty) receives the ids evicted to make
  // room; the count is returned through `evicted_count`.
  Status add(KeyframeId id, std::int64_t t_ns, const BowVector& bow, std::span<KeyframeId> evicted = {},
             int* evicted_count = nullptr);
  // False if the id is not present.
  bool remove(KeyframeId id);
  void clear();

  // The best keyframes for `query`, best first (score descending, then id ascending); returns
  // how many were written to `out`.
  int query(const BowVector& query, const QueryParams& params, std::span<QueryResult> out);
  // The same candidates grouped into islands, best island first; returns the count written.
  int queryIslands(const BowVector& query, const QueryParams& params, const IslandParams& islands,
                   std::span<Island> out);

 private:
  struct Posting {
    std::int32_t slot = -1;
    float weight = 0.0f;
    std::int32_t word_prev = -1;
    std::int32_t word_next = -1;
    std::int32_t kf_next = -1;  // next posting of the same keyframe (or of the free list)
    WordId word = 0;
  };
  struct Slot {
    KeyframeId id = 0;
    std::int64_t t_ns = 0;
    std::uint64_t sequence = 0;  // insertion order, for oldest-first eviction
    std::int32_t first_posting = -1;
    std::int32_t postings = 0;
    bool used = false;
  };

  explicit KeyframeDatabase(const KeyframeDatabaseConfig& config);
  int findSlot(KeyframeId id) const;
  int oldestSlot() const;
  void releaseSlot(int slot);
  int score(const BowVector& query, const QueryParams& params);  // fills candidates_

  KeyframeDatabaseConfig config_;
  std::vector<std::int32_t> word_head_;  // per word: first posting or -1
  std::vector<Posting> postings_;
  std::int32_t free_head_ = -1;
  int free_postings_ = 0;
  std::vector<Slot> slots_;
  int live_ = 0;
  std::uint64_t next_sequence_ = 0;
  // Query scratch, one entry per slot.
  std::vector<float> acc_;
  std::vector<std::int32_t> common_;
  std::vector<std::uint32_t> stamp_;
  std::vector<std::int32_t> touched_;
  std::uint32_t current_stamp_ = 0;
  std::vector<QueryResult> candidates_;
};

}  // namespace flyvo::reloc
