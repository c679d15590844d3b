#pragma once
// Vocabulary tree for 256-bit binary descriptors (after Galvez-Lopez & Tardos, DBoW2) and the
// sparse bag-of-words vectors it produces.
//
//   Training   hierarchical k-majority clustering (k-means with Hamming distance and
//              bitwise-majority centres), k-means++ seeding from a seeded generator of our own,
//              branching k, depth L. Deterministic: the same descriptors and seed give the same
//              tree bit for bit on any platform. Leaves are the words; each gets a tf-idf
//              weight idf = ln(N_images / N_images_containing_word).
//   Transform  descriptors -> BoW vector (word id -> weight, L1-normalised, sorted by word id),
//              and optionally a direct index (node at a chosen level -> feature ids), into
//              fixed-capacity buffers: no allocation per call.
//   File       compact little-endian binary (see vocabulary_io.cpp): magic, version, k, L,
//              node count, word count, the tree, descriptors, weights, FNV-1a-64 checksum.
//
// Nodes are stored breadth-first with each node's children contiguous; node 0 is the root.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "flyvo/core/status.h"
#include "flyvo/reloc/orb.h"

namespace flyvo::reloc {

using WordId = std::uint32_t;
using NodeId = std::uint32_t;

struct BowEntry {
  WordId word = 0;
  float weight = 0.0f;
};

// Sparse BoW vector with a fixed capacity: entries sorted by word id, weights sum to 1 (or the
// vector is empty). Allocates only in the constructor / reserve().
class BowVector {
 public:
  explicit BowVector(int capacity = 0) { reserve(capacity); }
  void reserve(int capacity) {
    if (capacity > this->capacity()) entries_.resize(static_cast<std::size_t>(capacity));
  }
  int capacity() const { return static_cast<int>(entries_.size()); }
  int size() const { return size_; }
  bool empty() const { return size_ == 0; }
  void clear() { size_ = 0; }
  const BowEntry& operator[](int i) const { return entries_[static_cast<std::size_t>(i)]; }
  const BowEntry* begin() const { return entries_.data(); }
  const BowEntry* end() const { return entries_.data() + size_; }

 private:
  friend class Vocabulary;
  std::vector<BowEntry> entries_;
  int size_ = 0;
};

// Direct index: which features fell under which node at one tree level. Entries are sorted by
// (node, feature), so the features of one node are a contiguous run; matching two frames
// only compares features that share a node (the DBoW2/ORB-SLAM speed-up).
struct FeatureNodeEntry {
  NodeId node = 0;
  std::uint32_t feature = 0;
};

class FeatureVector {
 public:
  explicit FeatureVector(int capacity = 0) { reserve(capacity); }
  void reserve(int capacity) {
    if (capacity > this->capacity()) entries_.resize(static_cast<std::size_t>(capacity));
  }
  int capacity() const { return static_cast<int>(entries_.size()); }
  int size() const { return size_; }
  int level() const { return level_; }
  void clear() { size_ = 0; }
  const FeatureNodeEntry& operator[](int i) const { return entries_[static_cast<std::size_t>(i)]; }
  const FeatureNodeEntry* begin() const { return entries_.data(); }
  const FeatureNodeEntry* end() const { return entries_.data() + size_; }

 private:
  friend class Vocabulary;
  std::vector<FeatureNodeEntry> entries_;
  int size_ = 0;
  int level_ = 0;
};

struct VocabularyTrainConfig {
  int k = 10;               // branching factor, 2..64
  int levels = 5;           // depth L (the root is level 0, words are at most at level L), 1..8
  std::uint64_t seed = 1;   // seeds k-means++; same seed and input -> same tree
  int max_iterations = 10;  // k-majority iterations per node (stops earlier once stable)

  Status validate() const;
};

struct VocabularyStats {
  int k = 0;
  int levels = 0;
  int nodes = 0;
  int words = 0;
  int training_images = 0;
  std::int64_t training_descriptors = 0;
  int deepest_leaf_level = 0;
  int shallowest_leaf_level = 0;
  double mean_weight = 0.0;
  int zero_weight_words = 0;  // words seen in every training image (idf 0)
};

class Vocabulary {
 public:
  Vocabulary() = default;

  // `descriptors` of all training images back to back; image i owns
  // [image_offsets[i], image_offsets[i+1]). image_offsets has (images + 1) entries, starts at
  // 0 and ends at descriptors.size().
  static Result<Vocabulary> train(std::span<const OrbDescriptor> descriptors,
                                  std::span<const std::uint32_t> image_offsets, const VocabularyTrainConfig& config);

  // The largest vocabulary file load() reads: the whole file is read before its header is
  // checked, so this bounds what a file can make it allocate (a k = 10, L = 6 tree fits).
  static constexpr std::uintmax_t kMaxFileBytes = std::uintmax_t{256} << 20;

  // Binary file round trip. load() names the check that failed: a path that is no regular
  // file or is over kMaxFileBytes, magic (foreign file), version, header fields, size
  // (truncated or trailing bytes), checksum (corrupt), structure.
  static Result<Vocabulary> load(const std::string& path);
  static Result<Vocabulary> fromBytes(std::span<const std::uint8_t> bytes, const std::string& origin);
  Status save(const std::string& path) const;
  std::vector<std::uint8_t> toBytes() const;

  bool empty() const { return words() == 0; }
  int k() const { return k_; }
  int levels() const { return levels_; }
  int nodes() const { return static_cast<int>(child_count_.size()); }
  int words() const { return static_cast<int>(word_node_.size()); }
  float wordWeight(WordId w) const { return word_weight_[w]; }
  int nodeLevel(NodeId n) const { return node_level_[n]; }
  VocabularyStats stats() const;
  // Bytes the loaded tree holds.
  std::size_t bytes() const;

  // The word a single descriptor falls into (and the node it passed at `direct_level`).
  WordId wordOf(const OrbDescriptor& d, int direct_level = 0, NodeId* node_at_level = nullptr) const;

  // descriptors -> L1-normalised tf-idf BoW vector; words of weight 0 are left out. When `fv`
  // is given it receives the direct index at `direct_level` (1..levels; a feature whose leaf
  // is shallower is filed under its leaf); with fv_features >= 0 only the first fv_features
  // descriptors go into it (one tree descent serves both, where a caller indexes a subset).
  // Fails with kFull if a buffer's capacity is below descriptors.size() (fv: below the count
  // it receives); allocates nothing.
  Status transform(std::span<const OrbDescriptor> descriptors, BowVector* bow, FeatureVector* fv = nullptr,
                   int direct_level = 2, int fv_features = -1) const;

 private:
  int k_ = 0;
  int levels_ = 0;
  int training_images_ = 0;
  std::int64_t training_descriptors_ = 0;
  std::vector<OrbDescriptor> node_desc_;    // per node (root's is unused)
  std::vector<std::uint32_t> first_child_;  // per node; valid when child_count_ > 0
  std::vector<std::uint8_t> child_count_;   // per node; 0 = leaf
  std::vector<std::uint8_t> node_level_;    // per node
  std::vector<std::int32_t> node_word_;     // per node; -1 for inner nodes
  std::vector<NodeId> word_node_;           // per word
  std::vector<float> word_weight_;          // per word (idf)

  Status rebuildIndex(const std::string& origin);  // derives first_child/level/words from counts
  friend struct VocabularyBuilder;
};

// DBoW2's L1 score of two L1-normalised BoW vectors:
//   s = 1 - 0.5 * | a/|a| - b/|b| |_1, in [0, 1],
// which for non-negative weights equals the sum over shared words of min(a_w, b_w).
double l1Score(const BowVector& a, const BowVector& b);

}  // namespace flyvo::reloc
