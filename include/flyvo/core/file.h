#pragma once
// The check every reader makes before it opens an input file: that the path names a regular
// file (a folder opens as an empty stream on Linux, and reading it throws or parses as
// nothing), and that its size fits the reader's stated budget, so no header or config can make
// a reader allocate more than that.

#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include "flyvo/core/status.h"

namespace flyvo {

inline constexpr std::uintmax_t kAnyFileSize = std::numeric_limits<std::uintmax_t>::max();

// Ok when `path` is a regular file (symbolic links followed) of at most `max_bytes`. Else one
// message naming the path and what was wrong, `what` saying what the file should have been
// ("vocabulary file"): NotFound when nothing is there, Invalid for a folder or another kind of
// file or a file over the budget.
Status checkInputFile(const std::string& path, std::string_view what, std::uintmax_t max_bytes = kAnyFileSize);

}  // namespace flyvo
