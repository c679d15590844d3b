#pragma once
// Small text-parsing helpers shared by the trajectory readers and the dataset readers: line
// reading with line numbers, field splitting, exact number parsing and "file:line" messages.
// Start-up code only (they allocate); nothing here is meant for the per-frame path.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "flyvo/core/status.h"

namespace flyvo::io {

// One line of a text file with its 1-based line number; trailing '\r' and spaces removed.
struct TextLine {
  int number = 0;
  std::string text;
};

struct TextFile {
  std::vector<TextLine> data;      // non-blank lines that do not start with '#'
  std::vector<TextLine> comments;  // lines whose first non-blank character is '#'
};

// A frame list or a trajectory of hours at hundreds of hertz is a few tens of megabytes; a
// file over this is refused before it is read.
inline constexpr std::uintmax_t kMaxTextFileBytes = std::uintmax_t{256} << 20;

// NotFound (naming the path) when there is no file, Invalid when the path is a folder or the
// file is over kMaxTextFileBytes, Io when reading fails.
Result<TextFile> readTextFile(const std::string& path);

// Splits on whitespace and commas. Runs of whitespace count as one separator; a comma always
// separates, so "1,,2" gives three fields with an empty one in the middle.
void splitFields(std::string_view line, std::vector<std::string_view>* fields);

// Whole-token parses: trailing characters make them fail. A leading '+' is accepted.
bool parseDouble(std::string_view token, double* value);
bool parseInt64(std::string_view token, std::int64_t* value);

// Seconds to int64 nanoseconds. Plain decimals ("1403715273.262142976") are converted exactly
// (a double cannot hold ns at epoch scale); exponent forms ("1.038752e-01") go through double.
bool parseSecondsToNs(std::string_view token, std::int64_t* t_ns);

// "1403715273.262142976": exact, 9 decimals, so parseSecondsToNs() gives t_ns back.
std::string formatNsAsSeconds(std::int64_t t_ns);

// "path:line", the prefix of every parse error.
std::string where(const std::string& path, int line);

}  // namespace flyvo::io
