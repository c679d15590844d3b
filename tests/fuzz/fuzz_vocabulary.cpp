// libFuzzer harness for the vocabulary file (src/reloc/vocabulary_io): Vocabulary::fromBytes()
// on the input as it is, and on a copy whose last 8 bytes are replaced by the checksum of the
// rest, so that mutations reach the checks behind the checksum. An accepted file must write
// back to the same bytes, and descend: a few descriptors taken from the input go through the
// tree to words and a BoW vector, as a relocalisation query does.

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <span>
#include <vector>

#include "flyvo/reloc/vocabulary.h"

namespace {

// The file's checksum (vocabulary_io.cpp): FNV-1a-64, stored little-endian.
void putChecksum(std::vector<std::uint8_t>& bytes) {
  if (bytes.size() < 8) return;
  std::uint64_t h = 0xCBF29CE484222325ull;
  for (std::size_t i = 0; i + 8 < bytes.size(); ++i) {
    h ^= bytes[i];
    h *= 0x100000001B3ull;
  }
  for (std::size_t i = 0; i < 8; ++i) bytes[bytes.size() - 8 + i] = static_cast<std::uint8_t>(h >> (8 * i));
}

void check(const std::uint8_t* data, std::size_t size) {
  using flyvo::reloc::Vocabulary;
  flyvo::Result<Vocabulary> voc = Vocabulary::fromBytes(std::span(data, size), "fuzz input");
  if (!voc) {
    if (voc.status().message().empty()) std::abort();  // every error names the check that failed
    return;
  }
  const std::vector<std::uint8_t> bytes = voc->toBytes();
  if (bytes.size() != size || !std::equal(bytes.begin(), bytes.end(), data)) std::abort();

  // Descriptors from the input's bytes (the file's own node descriptors among them).
  std::vector<flyvo::reloc::OrbDescriptor> descriptors(
      std::min<std::size_t>(8, size / sizeof(flyvo::reloc::OrbDescriptor)));
  std::memcpy(descriptors.data(), data, descriptors.size() * sizeof(flyvo::reloc::OrbDescriptor));
  for (const auto& d : descriptors) {
    const flyvo::reloc::WordId w = voc->wordOf(d, voc->levels());
    if (w >= static_cast<flyvo::reloc::WordId>(voc->words())) std::abort();
  }
  flyvo::reloc::BowVector bow(static_cast<int>(descriptors.size()));
  flyvo::reloc::FeatureVector fv(static_cast<int>(descriptors.size()));
  if (!voc->transform(descriptors, &bow, &fv, std::max(1, voc->levels() / 2))) std::abort();
  (void)voc->stats();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  check(data, size);
  std::vector<std::uint8_t> fixed(data, data + size);
  putChecksum(fixed);
  check(fixed.data(), fixed.size());
  return 0;
}
