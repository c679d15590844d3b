// The vocabulary file, little-endian throughout:
//
//   offset  size  field
//        0     8  magic "FLYVOVOC"
//        8     4  version (1)
//       12     4  k
//       16     4  L (levels)
//       20     4  node count N (root included)
//       24     4  word count W
//       28     4  descriptor bits (256)
//       32     4  weighting (1 = tf-idf)
//       36     4  training images
//       40     8  training descriptors
//       48     N  children per node, breadth-first (u8; 0 = word)
//     48+N  32(N-1)  node descriptors, nodes 1..N-1 (the root has none)
//        .    4W  word weights (IEEE float32), words in breadth-first leaf order
//        .     8  FNV-1a-64 of every byte before it
//
// The tree's shape follows from the child counts alone (children are contiguous and
// breadth-first), so no pointers are stored: ~33 bytes per node, 3.7 MB for a full k=10, L=5.

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "flyvo/core/file.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::reloc {
namespace {

constexpr char kMagic[8] = {'F', 'L', 'Y', 'V', 'O', 'V', 'O', 'C'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint32_t kDescriptorBits = 256;
constexpr std::uint32_t kWeightingTfIdf = 1;
constexpr std::size_t kHeaderSize = 48;
constexpr std::size_t kChecksumSize = 8;

std::uint64_t fnv1a64(const std::uint8_t* p, std::size_t n) {
  std::uint64_t h = 0xCBF29CE484222325ull;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001B3ull;
  }
  return h;
}

void putU32(std::vector<std::uint8_t>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void putU64(std::vector<std::uint8_t>& b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
std::uint32_t getU32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t getU64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

std::uint64_t expectedSize(std::uint64_t nodes, std::uint64_t words) {
  return kHeaderSize + nodes + 32 * (nodes - 1) + 4 * words + kChecksumSize;
}

}  // namespace

std::vector<std::uint8_t> Vocabulary::toBytes() const {
  std::vector<std::uint8_t> b;
  const std::uint64_t n = child_count_.size();
  const std::uint64_t w = word_weight_.size();
  if (n == 0) return b;
  b.reserve(static_cast<std::size_t>(expectedSize(n, w)));
  for (char c : kMagic) b.push_back(static_cast<std::uint8_t>(c));
  putU32(b, kVersion);
  putU32(b, static_cast<std::uint32_t>(k_));
  putU32(b, static_cast<std::uint32_t>(levels_));
  putU32(b, static_cast<std::uint32_t>(n));
  putU32(b, static_cast<std::uint32_t>(w));
  putU32(b, kDescriptorBits);
  putU32(b, kWeightingTfIdf);
  putU32(b, static_cast<std::uint32_t>(training_images_));
  putU64(b, static_cast<std::uint64_t>(training_descriptors_));
  for (std::uint8_t c : child_count_) b.push_back(c);
  for (std::size_t i = 1; i < n; ++i)
    for (std::uint64_t word : node_desc_[i]) putU64(b, word);
  for (float f : word_weight_) putU32(b, std::bit_cast<std::uint32_t>(f));
  putU64(b, fnv1a64(b.data(), b.size()));
  return b;
}

Status Vocabulary::save(const std::string& path) const {
  if (empty()) return {Errc::kInvalid, path + ": refusing to save an empty vocabulary"};
  const std::vector<std::uint8_t> bytes = toBytes();
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return {Errc::kIo, path + ": cannot open for writing"};
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) return {Errc::kIo, path + ": write failed"};
  return Status::ok();
}

Result<Vocabulary> Vocabulary::load(const std::string& path) {
  if (Status s = checkInputFile(path, "vocabulary file", kMaxFileBytes); !s) return s;
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status(Errc::kIo, path + ": cannot open vocabulary file");
  // Sized from the file, read in one call: a stream error sets a flag rather than throwing.
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return Status(Errc::kIo, path + ": " + ec.message());
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  f.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (f.bad() || static_cast<std::uintmax_t>(f.gcount()) != size) return Status(Errc::kIo, path + ": read failed");
  return fromBytes(bytes, path);
}

Result<Vocabulary> Vocabulary::fromBytes(std::span<const std::uint8_t> bytes, const std::string& origin) {
  const std::size_t size = bytes.size();
  const std::uint8_t* p = bytes.data();
  if (size < sizeof(kMagic) || std::memcmp(p, kMagic, sizeof(kMagic)) != 0)
    return Status(Errc::kUnsupported,
                  origin + ": magic check failed: not a flyvo vocabulary file (expected \"FLYVOVOC\")");
  if (size < kHeaderSize)
    return Status(Errc::kCorrupt, origin + ": size check failed: truncated header (" + std::to_string(size) +
                                      " bytes, header is " + std::to_string(kHeaderSize) + ")");
  const std::uint32_t version = getU32(p + 8);
  if (version != kVersion)
    return Status(Errc::kUnsupported, origin + ": version check failed: file version " + std::to_string(version) +
                                          ", this build reads version " + std::to_string(kVersion));
  const std::uint32_t k = getU32(p + 12), levels = getU32(p + 16), n = getU32(p + 20), w = getU32(p + 24);
  const std::uint32_t bits = getU32(p + 28), weighting = getU32(p + 32);
  if (bits != kDescriptorBits)
    return Status(Errc::kUnsupported,
                  origin + ": header check failed: descriptor bits " + std::to_string(bits) + ", expected 256");
  if (weighting != kWeightingTfIdf)
    return Status(Errc::kUnsupported,
                  origin + ": header check failed: weighting " + std::to_string(weighting) + ", expected 1 (tf-idf)");
  if (k < 2 || k > 64 || levels < 1 || levels > 8)
    return Status(Errc::kCorrupt, origin + ": header check failed: k = " + std::to_string(k) +
                                      ", L = " + std::to_string(levels) + " (need k 2..64, L 1..8)");
  if (n < 1 || w < 1 || w > n)
    return Status(Errc::kCorrupt,
                  origin + ": header check failed: " + std::to_string(n) + " nodes, " + std::to_string(w) + " words");
  const std::uint64_t expected = expectedSize(n, w);
  if (size != expected)
    return Status(Errc::kCorrupt, origin + ": size check failed: " + std::to_string(size) + " bytes, the header (" +
                                      std::to_string(n) + " nodes, " + std::to_string(w) + " words) needs " +
                                      std::to_string(expected) +
                                      (size < expected ? " (truncated)" : " (trailing bytes)"));
  const std::uint64_t stored = getU64(p + size - kChecksumSize);
  const std::uint64_t actual = fnv1a64(p, size - kChecksumSize);
  if (stored != actual)
    return Status(Errc::kCorrupt, origin +
                                      ": checksum check failed: FNV-1a-64 of the content does not match the "
                                      "stored checksum (corrupt file)");

  Vocabulary v;
  v.k_ = static_cast<int>(k);
  v.levels_ = static_cast<int>(levels);
  v.training_images_ = static_cast<int>(getU32(p + 36));
  v.training_descriptors_ = static_cast<std::int64_t>(getU64(p + 40));
  const std::uint8_t* q = p + kHeaderSize;
  v.child_count_.assign(q, q + n);
  q += n;
  v.node_desc_.assign(n, OrbDescriptor{});
  for (std::uint32_t i = 1; i < n; ++i) {
    for (int j = 0; j < 4; ++j, q += 8) v.node_desc_[i][static_cast<std::size_t>(j)] = getU64(q);
  }
  if (Status s = v.rebuildIndex(origin + ": structure check failed"); !s) return s;
  if (v.word_node_.size() != w)
    return Status(Errc::kCorrupt, origin + ": structure check failed: the tree has " +
                                      std::to_string(v.word_node_.size()) + " leaves, header says " +
                                      std::to_string(w) + " words");
  v.word_weight_.resize(w);
  for (std::uint32_t i = 0; i < w; ++i, q += 4) {
    const float f = std::bit_cast<float>(getU32(q));
    if (!std::isfinite(f) || f < 0.0f)
      return Status(Errc::kCorrupt,
                    origin + ": weight check failed: word " + std::to_string(i) + " has weight " + std::to_string(f));
    v.word_weight_[i] = f;
  }
  return v;
}

}  // namespace flyvo::reloc
