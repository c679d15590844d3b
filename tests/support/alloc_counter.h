#pragma once
// Test-only allocation counter. Linking the object library `flyvo_alloc_counter` replaces every
// global operator new/delete (plain, array, nothrow, aligned, sized) with versions that count
// per thread, so a test can prove that a hot path allocates nothing once it is warmed up.
//
// Counts cover operator new only (std containers, make_unique, new-expressions); direct malloc
// calls from C libraries are not seen.
//
// A thread's own counts are read with thisThreadAllocs(). To read another thread's counts (the
// tracker thread of a pipeline test, say), that thread calls registerThisThread("tracker") once
// and anyone may then call registeredThreadAllocs("tracker"), during or after its run: the
// counts live in a fixed process-wide table, not in the thread's storage.

#include <cstdint>
#include <optional>

namespace flyvo::testsupport {

struct AllocCounts {
  std::uint64_t allocations = 0;    // successful operator new calls
  std::uint64_t deallocations = 0;  // operator delete calls with a non-null pointer
  std::uint64_t bytes = 0;          // bytes requested by those allocations
};

// The calling thread's counts since it started.
AllocCounts thisThreadAllocs() noexcept;

// All threads together since the process started.
AllocCounts processAllocs() noexcept;

// Gives the calling thread a named slot (name: 1..31 characters) whose counts start at zero.
// Registering a name that already exists moves the slot to the calling thread and restarts its
// counts. False when the name is invalid or all kMaxRegisteredThreads slots are taken.
inline constexpr int kMaxRegisteredThreads = 64;
bool registerThisThread(const char* name) noexcept;

// Counts of the thread registered under `name` since it registered; nullopt if none is.
std::optional<AllocCounts> registeredThreadAllocs(const char* name) noexcept;

// Debugging aid: from now on, the next `max_reports` allocations by registered threads print
// the thread's name and a backtrace to stderr (counting is unchanged).
void reportRegisteredAllocations(int max_reports) noexcept;

// Counts the calling thread's allocations between construction and each query.
class AllocWatch {
 public:
  AllocWatch() noexcept : start_(thisThreadAllocs()) {}
  std::uint64_t allocations() const noexcept { return thisThreadAllocs().allocations - start_.allocations; }
  std::uint64_t deallocations() const noexcept { return thisThreadAllocs().deallocations - start_.deallocations; }
  std::uint64_t bytes() const noexcept { return thisThreadAllocs().bytes - start_.bytes; }

 private:
  AllocCounts start_;
};

}  // namespace flyvo::testsupport
