#include "flyvo/mapping/mapper.h"

#include <algorithm>
#include <string>
#include <utility>

namespace flyvo::mapping {

Status MapperConfig::validate() const {
  if (Status s = depth_filter.validate(); !s) return s;
  if (max_seeds_per_keyframe < 1 || max_converged_per_job < 1) {
    return {Errc::kInvalid, "MapperConfig: max_seeds_per_keyframe and max_converged_per_job must be >= 1"};
  }
  if (max_keyframes < 1) return {Errc::kInvalid, "MapperConfig: max_keyframes must be >= 1"};
  if (job_slots < 1 || converged_ring < 1) {
    return {Errc::kInvalid, "MapperConfig: job_slots = " + std::to_string(job_slots) +
                                " and converged_ring = " + std::to_string(converged_ring) + " must be >= 1"};
  }
  if (width <= 0 || height <= 0 || pyramid_levels < 1) {
    return {Errc::kInvalid, "MapperConfig: frame size and pyramid levels must be positive"};
  }
  return Status::ok();
}

namespace {

Status configureJob(MapperJob* job, const MapperConfig& config) {
  job->seed_px.resize(static_cast<std::size_t>(config.max_seeds_per_keyframe));
  job->kf_px.resize(static_cast<std::size_t>(config.max_points_per_keyframe));
  job->kf_pw.resize(static_cast<std::size_t>(config.max_points_per_keyframe));
  job->keyframe_ids.resize(static_cast<std::size_t>(config.max_keyframes));
  return job->pyramid.configure(config.width, config.height, config.pyramid_levels);
}

}  // namespace

Mapper::Mapper(DepthFilter filter, const MapperConfig& config)
    : filter_(std::move(filter)),
      config_(config),
      converged_(static_cast<std::size_t>(config.max_converged_per_job)),
      levels_(static_cast<std::size_t>(config.pyramid_levels)) {}

Result<Mapper> Mapper::create(const MapperConfig& config, const CameraModel& camera) {
  if (Status s = config.validate(); !s) return s;
  auto df = DepthFilter::create(config.depth_filter, camera);
  if (!df) return Status(df.status().code(), "mapper depth filter: " + df.status().message());
  return Mapper(std::move(*df), config);
}

int Mapper::process(const MapperJob& job, std::span<ConvergedMsg> out, RelocMsg* reloc) {
  if (job.world != world_) {
    world_ = job.world;
    if (reloc_ != nullptr) reloc_->clear();
  }
  if (job.relocalise) {
    if (reloc == nullptr) return 0;
    reloc->success = false;
    reloc->n_points = 0;
    reloc->inliers = 0;
    reloc->frame_id = job.frame_id;
    reloc->keyframe_id = FrameId();
    if (reloc_ != nullptr) reloc_->relocalise(job.frame().level(0), reloc);
    reloc->frame_id = job.frame_id;
    return 0;
  }
  if (job.min_keyframe_id > min_keyframe_id_) {
    // A new map: seeds are ordered oldest first, so the old world's come first.
    min_keyframe_id_ = job.min_keyframe_id;
    while (filter_.size() > 0 && filter_.seed(0).ref_keyframe_id < min_keyframe_id_) {
      (void)filter_.removeKeyframe(filter_.seed(0).ref_keyframe_id);
    }
  }
  const vision::ImagePyramid& frame = job.frame();
  const int levels = frame.levels();
  for (int l = 0; l < levels; ++l) levels_[static_cast<std::size_t>(l)] = frame.level(l);
  const std::span<const ImageView8> pyramid(levels_.data(), static_cast<std::size_t>(levels));
  if (job.is_keyframe && job.n_keyframe_ids >= 0) {
    const auto n = std::min(static_cast<std::size_t>(job.n_keyframe_ids), job.keyframe_ids.size());
    (void)filter_.retainKeyframes(std::span<const FrameId>(job.keyframe_ids.data(), n));
  }
  int written = 0;
  if (filter_.size() > 0) {
    const std::size_t cap = std::min(out.size(), converged_.size());
    auto up = filter_.update(pyramid, job.T_w_c, std::span<ConvergedPoint>(converged_.data(), cap));
    if (up) {
      for (int i = 0; i < up->converged_written; ++i) {
        const ConvergedPoint& c = converged_[static_cast<std::size_t>(i)];
        ConvergedMsg& m = out[static_cast<std::size_t>(written++)];
        m = ConvergedMsg{{c.p_w.x(), c.p_w.y(), c.p_w.z()},
                         c.ref_keyframe_id,
                         {static_cast<float>(c.px_ref.x()), static_cast<float>(c.px_ref.y())},
                         c.level};
      }
    }
  }
  if (job.is_keyframe && job.n_seeds > 0 && job.depth_mean > 0.0) {
    const std::size_t n = std::min(static_cast<std::size_t>(job.n_seeds), job.seed_px.size());
    (void)filter_.addKeyframe(job.frame_id, job.T_w_c, pyramid, std::span<const SeedPixel>(job.seed_px.data(), n),
                              job.depth_mean, job.depth_min);
  }
  if (job.is_keyframe && reloc_ != nullptr && job.n_kf_points > 0) {
    const auto n = std::min(static_cast<std::size_t>(job.n_kf_points), job.kf_px.size());
    reloc_->addKeyframe(job.frame_id, frame.level(0), job.T_w_c, std::span<const Eigen::Vector2f>(job.kf_px.data(), n),
                        std::span<const Eigen::Vector3d>(job.kf_pw.data(), n));
  }
  return written;
}

// ---------------------------------------------------------------------------------------------

SyncMapperLink::SyncMapperLink(Mapper mapper, const MapperConfig& config)
    : mapper_(std::move(mapper)),
      pending_(static_cast<std::size_t>(config.max_converged_per_job)),
      reloc_(std::make_unique<RelocMsg>()) {}

bool SyncMapperLink::pollReloc(RelocMsg* out) {
  if (!reloc_ready_) return false;
  *out = *reloc_;
  reloc_ready_ = false;
  return true;
}

Result<std::unique_ptr<SyncMapperLink>> SyncMapperLink::create(const MapperConfig& config, const CameraModel& camera) {
  auto m = Mapper::create(config, camera);
  if (!m) return m.status();
  std::unique_ptr<SyncMapperLink> link(new SyncMapperLink(std::move(*m), config));
  if (Status s = configureJob(&link->job_, config); !s) return s;
  return link;
}

MapperJob* SyncMapperLink::acquire() {
  if (job_out_) return nullptr;
  job_out_ = true;
  return &job_;
}

void SyncMapperLink::submit(MapperJob* job) {
  if (job != &job_) return;
  ++stats_.jobs_submitted;
  // Points not yet polled are kept ahead of the new ones.
  const std::size_t room = pending_.size() - static_cast<std::size_t>(n_pending_);
  n_pending_ += mapper_.process(job_, std::span<ConvergedMsg>(pending_.data() + n_pending_, room), reloc_.get());
  if (job_.relocalise) reloc_ready_ = true;
  job_out_ = false;
}

int SyncMapperLink::poll(std::span<ConvergedMsg> out) {
  const int n = std::min(n_pending_, static_cast<int>(out.size()));
  std::copy_n(pending_.begin(), n, out.begin());
  std::copy(pending_.begin() + n, pending_.begin() + n_pending_, pending_.begin());
  n_pending_ -= n;
  return n;
}

// ---------------------------------------------------------------------------------------------

ThreadedMapperLink::ThreadedMapperLink(Mapper mapper, const MapperConfig& config)
    : mapper_(std::move(mapper)),
      slots_(static_cast<std::size_t>(config.job_slots)),
      jobs_(static_cast<std::size_t>(config.job_slots)),
      free_(static_cast<std::size_t>(config.job_slots)),
      converged_(static_cast<std::size_t>(config.converged_ring)),
      out_(static_cast<std::size_t>(config.max_converged_per_job)),
      reloc_out_(std::make_unique<RelocMsg>()) {}

Result<std::unique_ptr<ThreadedMapperLink>> ThreadedMapperLink::create(const MapperConfig& config,
                                                                       const CameraModel& camera) {
  auto m = Mapper::create(config, camera);
  if (!m) return m.status();
  std::unique_ptr<ThreadedMapperLink> link(new ThreadedMapperLink(std::move(*m), config));
  for (std::size_t i = 0; i < link->slots_.size(); ++i) {
    if (Status s = configureJob(&link->slots_[i], config); !s) return s;
    (void)link->free_.try_push(static_cast<std::int32_t>(i));  // capacity == slot count
  }
  return link;
}

std::size_t ThreadedMapperLink::bytes(const MapperConfig& config) {
  const std::size_t job =
      sizeof(MapperJob) + vision::ImagePyramid::bytes(config.width, config.height, config.pyramid_levels) +
      static_cast<std::size_t>(config.max_seeds_per_keyframe) * sizeof(SeedPixel) +
      static_cast<std::size_t>(config.max_points_per_keyframe) * (sizeof(Eigen::Vector2f) + sizeof(Eigen::Vector3d)) +
      static_cast<std::size_t>(config.max_keyframes) * sizeof(FrameId);
  const auto slots = static_cast<std::size_t>(config.job_slots);
  const auto out = static_cast<std::size_t>(config.max_converged_per_job);
  return slots * job + 2 * DynamicSpscRing<std::int32_t>::bytes(slots) +
         DynamicSpscRing<ConvergedMsg>::bytes(static_cast<std::size_t>(config.converged_ring)) +
         out * (sizeof(ConvergedMsg) + sizeof(ConvergedPoint)) +
         static_cast<std::size_t>(config.pyramid_levels) * sizeof(ImageView8) + sizeof(RelocMsg);
}

ThreadedMapperLink::~ThreadedMapperLink() { stop(); }

Status ThreadedMapperLink::start(void (*on_start)(void*), void (*on_exit)(void*), void* user,
                                 PerfCounter* update_counter) {
  if (thread_.joinable()) return {Errc::kInvalid, "mapper thread already running"};
  on_start_ = on_start;
  on_exit_ = on_exit;
  on_start_user_ = user;
  update_counter_ = update_counter;
  stop_.store(false, std::memory_order_relaxed);
  thread_ = std::thread([this] { run(); });
  return Status::ok();
}

void ThreadedMapperLink::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true, std::memory_order_release);
  doorbell_.fetch_add(1, std::memory_order_release);
  doorbell_.notify_one();
  thread_.join();
}

MapperJob* ThreadedMapperLink::acquire() {
  std::int32_t i = -1;
  if (!free_.try_pop(i)) return nullptr;
  return &slots_[static_cast<std::size_t>(i)];
}

void ThreadedMapperLink::submit(MapperJob* job) {
  const auto i = static_cast<std::int32_t>(job - slots_.data());
  (void)jobs_.try_push(i);  // never full: there are as many ring places as slots
  submitted_.store(submitted_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  doorbell_.fetch_add(1, std::memory_order_release);
  doorbell_.notify_one();
}

int ThreadedMapperLink::poll(std::span<ConvergedMsg> out) {
  int n = 0;
  while (static_cast<std::size_t>(n) < out.size() && converged_.try_pop(out[static_cast<std::size_t>(n)])) ++n;
  return n;
}

MapperLinkStats ThreadedMapperLink::stats() const {
  MapperLinkStats s;
  s.jobs_submitted = submitted_.load(std::memory_order_relaxed);
  s.jobs_skipped_stale = skipped_.load(std::memory_order_relaxed);
  s.converged_dropped = dropped_.load(std::memory_order_relaxed);
  return s;
}

void ThreadedMapperLink::run() {
  if (on_start_ != nullptr) on_start_(on_start_user_);
  for (;;) {
    const std::uint32_t seen = doorbell_.load(std::memory_order_acquire);
    std::int32_t i = -1;
    if (!jobs_.try_pop(i)) {
      if (stop_.load(std::memory_order_acquire)) {
        if (on_exit_ != nullptr) on_exit_(on_start_user_);
        return;
      }
      doorbell_.wait(seen, std::memory_order_acquire);
      continue;
    }
    const MapperJob& job = slots_[static_cast<std::size_t>(i)];
    // Behind: a plain frame with a newer job waiting only costs time; keyframes always run,
    // they start seeds. The newest frame's update covers the skipped ones' information.
    if (!job.is_keyframe && !job.relocalise && !jobs_.empty()) {
      skipped_.store(skipped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    } else {
      const std::int64_t t0 = nowNs();
      const int n = mapper_.process(job, std::span<ConvergedMsg>(out_), reloc_out_.get());
      if (job.relocalise) (void)reloc_ring_.try_push(*reloc_out_);  // one request in flight at a time
      for (int k = 0; k < n; ++k) {
        if (!converged_.try_push(out_[static_cast<std::size_t>(k)])) {
          dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        }
      }
      active_seeds_.store(mapper_.filter().size(), std::memory_order_relaxed);
      if (update_counter_ != nullptr) update_counter_->record(nowNs() - t0);
    }
    (void)free_.try_push(i);
  }
}

}  // namespace flyvo::mapping
