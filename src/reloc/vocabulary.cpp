#include "flyvo/reloc/vocabulary.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include "splitmix64.h"

namespace flyvo::reloc {
namespace {

using detail::SplitMix64;

// Bitwise majority of a set of descriptors (ties -> 0, as DBoW2).
OrbDescriptor majority(const OrbDescriptor* const* members, std::size_t n, std::array<std::uint32_t, 256>& counts) {
  counts.fill(0);
  for (std::size_t m = 0; m < n; ++m) {
    const OrbDescriptor& d = *members[m];
    for (int w = 0; w < 4; ++w) {
      const std::uint64_t bits = d[static_cast<std::size_t>(w)];
      for (int b = 0; b < 64; ++b)
        counts[static_cast<std::size_t>(w * 64 + b)] += static_cast<std::uint32_t>((bits >> b) & 1u);
    }
  }
  OrbDescriptor out{};
  for (int j = 0; j < 256; ++j) {
    if (2u * counts[static_cast<std::size_t>(j)] > n) out[static_cast<std::size_t>(j >> 6)] |= 1ull << (j & 63);
  }
  return out;
}

// The first of the closest centres in Hamming distance.
int nearestCentre(const OrbDescriptor& d, const OrbDescriptor* centres, int n_centres) {
  int best = 0;
  int best_d = hammingDistance(d, centres[0]);
  for (int c = 1; c < n_centres; ++c) {
    const int h = hammingDistance(d, centres[c]);
    if (h < best_d) {
      best_d = h;
      best = c;
    }
  }
  return best;
}

}  // namespace

Status VocabularyTrainConfig::validate() const {
  if (k < 2 || k > 64) return {Errc::kInvalid, "vocabulary k = " + std::to_string(k) + ": must be 2..64"};
  if (levels < 1 || levels > 8)
    return {Errc::kInvalid, "vocabulary levels = " + std::to_string(levels) + ": must be 1..8"};
  if (max_iterations < 1 || max_iterations > 1000)
    return {Errc::kInvalid, "vocabulary max_iterations = " + std::to_string(max_iterations) + ": must be 1..1000"};
  return Status::ok();
}

// Builds the tree breadth-first: each node owns a contiguous range of a permutation of the
// training descriptors; clustering a node reorders its range by cluster, so the children's
// ranges follow, and appending children in processing order keeps them contiguous and the
// node array breadth-first without any per-node containers.
struct VocabularyBuilder {
  struct Range {
    std::uint32_t begin, end;
  };

  std::span<const OrbDescriptor> descs;
  const VocabularyTrainConfig& config;
  const int k;
  Vocabulary v;
  std::vector<Range> ranges;  // parallel to the nodes
  std::vector<std::uint32_t> perm, scratch, assign;
  // Scratch of the node being clustered.
  std::vector<OrbDescriptor> centres;
  std::vector<std::uint32_t> cluster_size, cluster_start;
  std::vector<double> d2;
  std::vector<const OrbDescriptor*> members;
  std::array<std::uint32_t, 256> counts{};

  VocabularyBuilder(std::span<const OrbDescriptor> training, const VocabularyTrainConfig& train_config)
      : descs(training),
        config(train_config),
        k(train_config.k),
        perm(training.size()),
        scratch(training.size()),
        assign(training.size()),
        centres(static_cast<std::size_t>(k)),
        cluster_size(static_cast<std::size_t>(k)),
        cluster_start(static_cast<std::size_t>(k)) {
    for (std::size_t i = 0; i < perm.size(); ++i) perm[i] = static_cast<std::uint32_t>(i);
  }

  static Status checkInput(std::span<const OrbDescriptor> descs, std::span<const std::uint32_t> offsets,
                           const VocabularyTrainConfig& config) {
    if (Status s = config.validate(); !s) return s;
    if (offsets.size() < 2) return Status(Errc::kInvalid, "vocabulary training: no images");
    if (offsets.front() != 0 || offsets.back() != descs.size())
      return Status(Errc::kInvalid, "vocabulary training: image_offsets must start at 0 and end at " +
                                        std::to_string(descs.size()) + " (the descriptor count)");
    for (std::size_t i = 1; i < offsets.size(); ++i) {
      if (offsets[i] < offsets[i - 1])
        return Status(Errc::kInvalid, "vocabulary training: image_offsets decrease at image " + std::to_string(i - 1));
    }
    if (descs.size() < static_cast<std::size_t>(config.k))
      return Status(Errc::kInvalid, "vocabulary training: " + std::to_string(descs.size()) +
                                        " descriptors, need at least k = " + std::to_string(config.k));
    if (descs.size() > std::numeric_limits<std::uint32_t>::max() / 2)
      return Status(Errc::kInvalid, "vocabulary training: too many descriptors");
    return Status::ok();
  }

  void addNode(const OrbDescriptor& d, std::uint8_t level, Range r) {
    v.node_desc_.push_back(d);
    v.child_count_.push_back(0);
    v.node_level_.push_back(level);
    ranges.push_back(r);
  }

  // Too few to cluster: every descriptor is its own child (as DBoW2), duplicates merged.
  int distinctCentres(Range r) {
    int n_centres = 0;
    for (std::uint32_t i = r.begin; i < r.end; ++i) {
      const OrbDescriptor& d = descs[perm[i]];
      bool seen = false;
      for (int c = 0; c < n_centres && !seen; ++c) seen = centres[static_cast<std::size_t>(c)] == d;
      if (!seen) centres[static_cast<std::size_t>(n_centres++)] = d;
    }
    return n_centres;
  }

  // k-means++ seeding: the next centre is drawn with probability proportional to the
  // squared distance to the nearest centre chosen so far.
  int seedCentres(Range r, SplitMix64& rng) {
    const std::uint32_t size = r.end - r.begin;
    d2.assign(size, 0.0);
    centres[0] = descs[perm[r.begin + rng.below(size)]];
    int n_centres = 1;
    for (std::uint32_t i = 0; i < size; ++i) {
      const double h = hammingDistance(descs[perm[r.begin + i]], centres[0]);
      d2[i] = h * h;
    }
    while (n_centres < k) {
      double total = 0.0;
      for (double x : d2) total += x;
      if (total <= 0.0) break;  // all remaining descriptors coincide with a centre
      double pick = rng.unit() * total;
      std::uint32_t chosen = size - 1;
      for (std::uint32_t i = 0; i < size; ++i) {
        pick -= d2[i];
        if (pick < 0.0 && d2[i] > 0.0) {
          chosen = i;
          break;
        }
      }
      while (d2[chosen] <= 0.0 && chosen > 0) --chosen;  // guard against rounding at the end
      const OrbDescriptor c = descs[perm[r.begin + chosen]];
      centres[static_cast<std::size_t>(n_centres++)] = c;
      for (std::uint32_t i = 0; i < size; ++i) {
        const double h = hammingDistance(descs[perm[r.begin + i]], c);
        d2[i] = std::min(d2[i], h * h);
      }
    }
    return n_centres;
  }

  // k-majority iterations.
  void refineCentres(Range r, int n_centres) {
    for (std::uint32_t i = r.begin; i < r.end; ++i) assign[i] = std::numeric_limits<std::uint32_t>::max();
    for (int it = 0; it < config.max_iterations; ++it) {
      bool changed = false;
      for (std::uint32_t i = r.begin; i < r.end; ++i) {
        const int best = nearestCentre(descs[perm[i]], centres.data(), n_centres);
        if (assign[i] != static_cast<std::uint32_t>(best)) {
          assign[i] = static_cast<std::uint32_t>(best);
          changed = true;
        }
      }
      if (!changed) break;
      // New centres; an emptied cluster keeps its centre (it may win members back).
      for (int c = 0; c < n_centres; ++c) {
        members.clear();
        for (std::uint32_t i = r.begin; i < r.end; ++i)
          if (assign[i] == static_cast<std::uint32_t>(c)) members.push_back(&descs[perm[i]]);
        if (!members.empty()) centres[static_cast<std::size_t>(c)] = majority(members.data(), members.size(), counts);
      }
    }
  }

  // Final assignment, then reorder the node's range by cluster (stable counting sort) and
  // append the non-empty clusters as its children.
  void splitNode(std::size_t node, int n_centres) {
    const Range r = ranges[node];
    std::fill(cluster_size.begin(), cluster_size.end(), 0u);
    for (std::uint32_t i = r.begin; i < r.end; ++i) {
      const int best = nearestCentre(descs[perm[i]], centres.data(), n_centres);
      assign[i] = static_cast<std::uint32_t>(best);
      ++cluster_size[static_cast<std::size_t>(best)];
    }
    std::uint32_t pos = r.begin;
    for (int c = 0; c < n_centres; ++c) {
      cluster_start[static_cast<std::size_t>(c)] = pos;
      pos += cluster_size[static_cast<std::size_t>(c)];
    }
    std::vector<std::uint32_t> cursor(cluster_start.begin(), cluster_start.begin() + n_centres);
    for (std::uint32_t i = r.begin; i < r.end; ++i) scratch[cursor[assign[i]]++] = perm[i];
    std::copy(scratch.begin() + r.begin, scratch.begin() + r.end, perm.begin() + r.begin);

    int children = 0;
    const std::uint32_t first = static_cast<std::uint32_t>(ranges.size());
    for (int c = 0; c < n_centres; ++c) {
      const std::uint32_t cs = cluster_size[static_cast<std::size_t>(c)];
      if (cs == 0) continue;  // empty clusters are dropped
      addNode(centres[static_cast<std::size_t>(c)], static_cast<std::uint8_t>(v.node_level_[node] + 1),
              Range{cluster_start[static_cast<std::size_t>(c)], cluster_start[static_cast<std::size_t>(c)] + cs});
      ++children;
    }
    if (children <= 1) {
      // Every descriptor landed in one cluster: undo, the node stays a word.
      v.node_desc_.resize(first);
      v.child_count_.resize(first);
      v.node_level_.resize(first);
      ranges.resize(first);
      return;
    }
    v.child_count_[node] = static_cast<std::uint8_t>(children);
  }

  void grow() {
    addNode(OrbDescriptor{}, 0, Range{0, static_cast<std::uint32_t>(descs.size())});
    for (std::size_t node = 0; node < ranges.size(); ++node) {
      const Range r = ranges[node];
      const std::uint32_t size = r.end - r.begin;
      if (v.node_level_[node] >= config.levels || size <= 1) continue;
      SplitMix64 rng{config.seed ^ (0xD1B54A32D192ED03ull * (node + 1))};
      int n_centres = 0;
      if (size <= static_cast<std::uint32_t>(k)) {
        n_centres = distinctCentres(r);
      } else {
        n_centres = seedCentres(r, rng);
        refineCentres(r, n_centres);
      }
      if (n_centres <= 1) continue;  // nothing to split: this node is a word
      splitNode(node, n_centres);
    }
  }

  // idf per word: ln(N / n_i), n_i = images with at least one descriptor in the word.
  void weighWords(std::span<const std::uint32_t> offsets) {
    const int n_images = static_cast<int>(offsets.size()) - 1;
    std::vector<std::uint32_t> image_of(descs.size());
    for (int i = 0; i < n_images; ++i) {
      for (std::uint32_t d = offsets[static_cast<std::size_t>(i)]; d < offsets[static_cast<std::size_t>(i) + 1]; ++d)
        image_of[d] = static_cast<std::uint32_t>(i);
    }
    std::vector<std::int32_t> stamp(static_cast<std::size_t>(n_images), -1);
    v.word_weight_.assign(v.word_node_.size(), 0.0f);
    for (std::size_t w = 0; w < v.word_node_.size(); ++w) {
      const Range r = ranges[v.word_node_[w]];
      int n_i = 0;
      for (std::uint32_t i = r.begin; i < r.end; ++i) {
        const std::uint32_t img = image_of[perm[i]];
        if (stamp[img] != static_cast<std::int32_t>(w)) {
          stamp[img] = static_cast<std::int32_t>(w);
          ++n_i;
        }
      }
      v.word_weight_[w] = n_i > 0 ? static_cast<float>(std::log(static_cast<double>(n_images) / n_i)) : 0.0f;
    }
  }

  static Result<Vocabulary> run(std::span<const OrbDescriptor> descs, std::span<const std::uint32_t> offsets,
                                const VocabularyTrainConfig& config) {
    if (Status s = checkInput(descs, offsets, config); !s) return s;
    VocabularyBuilder b(descs, config);
    b.v.k_ = config.k;
    b.v.levels_ = config.levels;
    b.v.training_images_ = static_cast<int>(offsets.size()) - 1;
    b.v.training_descriptors_ = static_cast<std::int64_t>(descs.size());
    b.grow();
    if (Status s = b.v.rebuildIndex("training"); !s) return s;
    b.weighWords(offsets);
    return std::move(b.v);
  }
};

Result<Vocabulary> Vocabulary::train(std::span<const OrbDescriptor> descriptors,
                                     std::span<const std::uint32_t> image_offsets,
                                     const VocabularyTrainConfig& config) {
  return VocabularyBuilder::run(descriptors, image_offsets, config);
}

Status Vocabulary::rebuildIndex(const std::string& origin) {
  const std::size_t n = child_count_.size();
  if (n == 0) return {Errc::kInvalid, origin + ": vocabulary has no nodes"};
  first_child_.assign(n, 0);
  node_level_.assign(n, 0);
  node_word_.assign(n, -1);
  word_node_.clear();
  std::size_t next = 1;  // breadth-first: node i's children follow all earlier nodes' children
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t c = child_count_[i];
    if (c == 0) {
      if (i == 0 && n > 1) return {Errc::kInvalid, origin + ": root has no children but nodes follow"};
      node_word_[i] = static_cast<std::int32_t>(word_node_.size());
      word_node_.push_back(static_cast<NodeId>(i));
      continue;
    }
    if (c > static_cast<std::size_t>(k_))
      return {Errc::kInvalid, origin + ": node " + std::to_string(i) + " has " + std::to_string(c) +
                                  " children, more than k = " + std::to_string(k_)};
    if (next + c > n)
      return {Errc::kInvalid,
              origin + ": node " + std::to_string(i) + "'s children run past the node count " + std::to_string(n)};
    if (node_level_[i] >= levels_)
      return {Errc::kInvalid, origin + ": node " + std::to_string(i) + " at level " + std::to_string(node_level_[i]) +
                                  " has children; depth L = " + std::to_string(levels_)};
    first_child_[i] = static_cast<std::uint32_t>(next);
    for (std::size_t j = 0; j < c; ++j) node_level_[next + j] = static_cast<std::uint8_t>(node_level_[i] + 1);
    next += c;
  }
  if (next != n)
    return {Errc::kInvalid,
            origin + ": the tree reaches " + std::to_string(next) + " nodes, header says " + std::to_string(n)};
  return Status::ok();
}

std::size_t Vocabulary::bytes() const {
  const auto size = [](const auto& v) { return v.size() * sizeof(v[0]); };
  return size(node_desc_) + size(first_child_) + size(child_count_) + size(node_level_) + size(node_word_) +
         size(word_node_) + size(word_weight_);
}

VocabularyStats Vocabulary::stats() const {
  VocabularyStats s;
  s.k = k_;
  s.levels = levels_;
  s.nodes = nodes();
  s.words = words();
  s.training_images = training_images_;
  s.training_descriptors = training_descriptors_;
  s.shallowest_leaf_level = levels_;
  double sum = 0.0;
  for (std::size_t w = 0; w < word_node_.size(); ++w) {
    const int l = node_level_[word_node_[w]];
    s.deepest_leaf_level = std::max(s.deepest_leaf_level, l);
    s.shallowest_leaf_level = std::min(s.shallowest_leaf_level, l);
    sum += static_cast<double>(word_weight_[w]);
    if (word_weight_[w] <= 0.0f) ++s.zero_weight_words;
  }
  s.mean_weight = word_node_.empty() ? 0.0 : sum / static_cast<double>(word_node_.size());
  return s;
}

WordId Vocabulary::wordOf(const OrbDescriptor& d, int direct_level, NodeId* node_at_level) const {
  NodeId node = 0;
  NodeId at_level = 0;
  while (child_count_[node] != 0) {
    const NodeId first = first_child_[node];
    const NodeId last = first + child_count_[node];
    NodeId best = first;
    int best_d = hammingDistance(d, node_desc_[first]);
    for (NodeId c = first + 1; c < last; ++c) {
      const int h = hammingDistance(d, node_desc_[c]);
      if (h < best_d) {
        best_d = h;
        best = c;
      }
    }
    node = best;
    if (node_level_[node] <= direct_level) at_level = node;
  }
  if (node_at_level != nullptr) *node_at_level = at_level;
  return static_cast<WordId>(node_word_[node]);
}

Status Vocabulary::transform(std::span<const OrbDescriptor> descriptors, BowVector* bow, FeatureVector* fv,
                             int direct_level, int fv_features) const {
  if (bow == nullptr) return {Errc::kInvalid, "Vocabulary::transform: bow is null"};
  if (empty()) return {Errc::kInvalid, "Vocabulary::transform: empty vocabulary"};
  const int n = static_cast<int>(descriptors.size());
  if (n > bow->capacity())
    return {Errc::kFull, "Vocabulary::transform: " + std::to_string(n) + " descriptors, BowVector capacity " +
                             std::to_string(bow->capacity())};
  const int n_fv = fv_features < 0 ? n : std::min(fv_features, n);
  if (fv != nullptr) {
    if (n_fv > fv->capacity())
      return {Errc::kFull, "Vocabulary::transform: " + std::to_string(n_fv) + " descriptors, FeatureVector capacity " +
                               std::to_string(fv->capacity())};
    if (direct_level < 1 || direct_level > levels_)
      return {Errc::kInvalid, "Vocabulary::transform: direct_level " + std::to_string(direct_level) + " outside 1.." +
                                  std::to_string(levels_)};
    fv->level_ = direct_level;
  }
  BowEntry* e = bow->entries_.data();
  for (int i = 0; i < n; ++i) {
    NodeId at = 0;
    const bool indexed = fv != nullptr && i < n_fv;
    const WordId w = wordOf(descriptors[static_cast<std::size_t>(i)], indexed ? direct_level : 0, &at);
    e[i] = BowEntry{w, word_weight_[w]};
    if (indexed) fv->entries_[static_cast<std::size_t>(i)] = FeatureNodeEntry{at, static_cast<std::uint32_t>(i)};
  }
  // In-place introsort: no allocation. Merge repeats (tf), drop idf-0 words, L1-normalise.
  std::sort(e, e + n, [](const BowEntry& a, const BowEntry& b) { return a.word < b.word; });
  int out = 0;
  double total = 0.0;
  for (int i = 0; i < n;) {
    const WordId w = e[i].word;
    float sum = 0.0f;
    for (; i < n && e[i].word == w; ++i) sum += e[i].weight;
    if (sum > 0.0f) {
      e[out++] = BowEntry{w, sum};
      total += static_cast<double>(sum);
    }
  }
  bow->size_ = out;
  if (total > 0.0) {
    const float inv = static_cast<float>(1.0 / total);
    for (int i = 0; i < out; ++i) e[i].weight *= inv;
  }
  if (fv != nullptr) {
    FeatureNodeEntry* f = fv->entries_.data();
    std::sort(f, f + n_fv, [](const FeatureNodeEntry& a, const FeatureNodeEntry& b) {
      return a.node != b.node ? a.node < b.node : a.feature < b.feature;
    });
    fv->size_ = n_fv;
  }
  return Status::ok();
}

double l1Score(const BowVector& a, const BowVector& b) {
  // Both vectors are L1-normalised and non-negative: 1 - 0.5 |a - b|_1 = sum_w min(a_w, b_w).
  double s = 0.0;
  const BowEntry* ia = a.begin();
  const BowEntry* ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (ia->word < ib->word) {
      ++ia;
    } else if (ib->word < ia->word) {
      ++ib;
    } else {
      s += static_cast<double>(std::min(ia->weight, ib->weight));
      ++ia;
      ++ib;
    }
  }
  return s;
}

}  // namespace flyvo::reloc
