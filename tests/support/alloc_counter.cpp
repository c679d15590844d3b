#include "alloc_counter.h"

#include <execinfo.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <new>

namespace flyvo::testsupport {
namespace {

struct AtomicCounts {
  std::atomic<std::uint64_t> allocations{0};
  std::atomic<std::uint64_t> deallocations{0};
  std::atomic<std::uint64_t> bytes{0};

  AllocCounts load() const noexcept {
    return {allocations.load(std::memory_order_relaxed), deallocations.load(std::memory_order_relaxed),
            bytes.load(std::memory_order_relaxed)};
  }
  void clear() noexcept {
    allocations.store(0, std::memory_order_relaxed);
    deallocations.store(0, std::memory_order_relaxed);
    bytes.store(0, std::memory_order_relaxed);
  }
};

struct NamedSlot {
  char name[32] = {};
  AtomicCounts counts;
};

// Plain integers: only the owning thread touches its thread_local block. constinit and trivially
// destructible, so reaching it from operator new needs no TLS guard or exit-time destructor.
struct LocalCounts {
  std::uint64_t allocations = 0;
  std::uint64_t deallocations = 0;
  std::uint64_t bytes = 0;
};

constinit thread_local LocalCounts t_local{};
constinit thread_local NamedSlot* t_slot = nullptr;

constinit AtomicCounts g_process{};
constinit NamedSlot g_slots[kMaxRegisteredThreads]{};
constinit int g_slot_count = 0;  // guarded by registryMutex()

std::mutex& registryMutex() noexcept {
  static std::mutex m;  // constexpr constructor: no allocation
  return m;
}

constinit std::atomic<int> g_trap_reports{0};  // > 0: backtraces left to print

void trapReport(std::size_t size) noexcept {
  if (g_trap_reports.fetch_sub(1, std::memory_order_relaxed) <= 0) return;
  char msg[96];
  const int n =
      std::snprintf(msg, sizeof(msg), "alloc_counter: thread '%s' allocated %zu bytes at:\n", t_slot->name, size);
  if (n > 0) (void)!::write(2, msg, static_cast<std::size_t>(n));
  void* frames[32];
  const int depth = ::backtrace(frames, 32);
  ::backtrace_symbols_fd(frames, depth, 2);
}

void countAlloc(std::size_t size) noexcept {
  if (t_slot != nullptr && g_trap_reports.load(std::memory_order_relaxed) > 0) trapReport(size);
  ++t_local.allocations;
  t_local.bytes += size;
  g_process.allocations.fetch_add(1, std::memory_order_relaxed);
  g_process.bytes.fetch_add(size, std::memory_order_relaxed);
  if (NamedSlot* s = t_slot) {
    s->counts.allocations.fetch_add(1, std::memory_order_relaxed);
    s->counts.bytes.fetch_add(size, std::memory_order_relaxed);
  }
}

void countFree(void* p) noexcept {
  if (p == nullptr) return;
  ++t_local.deallocations;
  g_process.deallocations.fetch_add(1, std::memory_order_relaxed);
  if (NamedSlot* s = t_slot) s->counts.deallocations.fetch_add(1, std::memory_order_relaxed);
}

void* allocPlain(std::size_t size) noexcept {
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p != nullptr) countAlloc(size);
  return p;
}

void* allocAligned(std::size_t size, std::align_val_t align) noexcept {
  std::size_t a = static_cast<std::size_t>(align);
  if (a < sizeof(void*)) a = sizeof(void*);
  void* p = nullptr;
  if (::posix_memalign(&p, a, size == 0 ? 1 : size) != 0) return nullptr;
  countAlloc(size);
  return p;
}

void release(void* p) noexcept {
  countFree(p);
  std::free(p);
}

}  // namespace

AllocCounts thisThreadAllocs() noexcept { return {t_local.allocations, t_local.deallocations, t_local.bytes}; }

AllocCounts processAllocs() noexcept { return g_process.load(); }

bool registerThisThread(const char* name) noexcept {
  if (name == nullptr) return false;
  const std::size_t len = std::strlen(name);
  if (len == 0 || len >= sizeof(NamedSlot::name)) return false;
  std::lock_guard<std::mutex> lock(registryMutex());
  NamedSlot* slot = nullptr;
  for (int i = 0; i < g_slot_count; ++i) {
    if (std::strcmp(g_slots[i].name, name) == 0) slot = &g_slots[i];
  }
  if (slot == nullptr) {
    if (g_slot_count >= kMaxRegisteredThreads) return false;
    slot = &g_slots[g_slot_count++];
    std::memcpy(slot->name, name, len + 1);
  }
  slot->counts.clear();
  t_slot = slot;
  return true;
}

void reportRegisteredAllocations(int max_reports) noexcept {
  void* frames[2];
  (void)::backtrace(frames, 2);  // loads the unwinder now, not inside operator new
  g_trap_reports.store(max_reports, std::memory_order_relaxed);
}

std::optional<AllocCounts> registeredThreadAllocs(const char* name) noexcept {
  if (name == nullptr) return std::nullopt;
  std::lock_guard<std::mutex> lock(registryMutex());
  for (int i = 0; i < g_slot_count; ++i) {
    if (std::strcmp(g_slots[i].name, name) == 0) return g_slots[i].counts.load();
  }
  return std::nullopt;
}

}  // namespace flyvo::testsupport

// ---- the replacements -------------------------------------------------------------------

using flyvo::testsupport::allocAligned;
using flyvo::testsupport::allocPlain;
using flyvo::testsupport::release;

void* operator new(std::size_t size) {
  if (void* p = allocPlain(size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) {
  if (void* p = allocPlain(size)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return allocPlain(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return allocPlain(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  if (void* p = allocAligned(size, align)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) {
  if (void* p = allocAligned(size, align)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  return allocAligned(size, align);
}
void* operator new[](std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  return allocAligned(size, align);
}

void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { release(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t) noexcept { release(p); }
void operator delete(void* p, std::align_val_t) noexcept { release(p); }
void operator delete[](void* p, std::align_val_t) noexcept { release(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { release(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { release(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { release(p); }
