#pragma once
// The memory a pipeline's pools take, from the configured capacities: each figure is the
// bytes() of the module that allocates the pool, so the budget cannot drift from the code.
// What it leaves out is what no capacity sets: the binary and its libraries, thread stacks,
// the camera backend's buffers, the vocabulary file read while loading, the scratch of the
// relocaliser's ORB extractors and queries.

#include <cstddef>
#include <string>
#include <vector>

#include "flyvo/camera/camera_model.h"
#include "flyvo/pipeline/pipeline.h"
#include "flyvo/reloc/vocabulary.h"

namespace flyvo::pipeline {

struct MemoryPool {
  std::string name;
  std::string what;
  std::size_t bytes = 0;
};

// The pools of a pipeline of `config` over frames of `cam`; `vocabulary` is the loaded
// vocabulary of config.vocabulary_path (null without relocalisation).
std::vector<MemoryPool> memoryBudget(const PipelineConfig& config, const CameraModel& cam,
                                     const reloc::Vocabulary* vocabulary);
std::size_t totalBytes(const std::vector<MemoryPool>& pools);

}  // namespace flyvo::pipeline
