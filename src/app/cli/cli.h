#pragma once
// What every flyvo binary does with its command line the same way: --help, the one-line error
// of a bad command line (exit code 2), and flags that take a text value.

#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>

namespace flyvo::app {

inline constexpr int kBadCommandLine = 2;

// "-h" or "--help".
bool isHelp(std::string_view arg);
// Prints `usage` on stdout and returns 0, the exit code of a help request.
int printUsage(const char* usage);
// Prints "tool: message" on stderr and returns `code`.
int fail(const char* tool, const std::string& message, int code = kBadCommandLine);
// What a main() does, and main() itself calls runMain("tool", argc, argv, run): an exception
// escaping `run` (the libraries return a Status for what can be expected, so this is a bug or
// memory exhausted) is printed as one line "tool: error: ..." and the exit code is 2, rather
// than an abort.
int runMain(const char* tool, int argc, char** argv, int (*run)(int, char**)) noexcept;
// If `flag` is one of `fields`' flags, stores `value` in its string and returns true.
bool setTextFlag(std::string_view flag, const std::string& value,
                 std::initializer_list<std::pair<std::string_view, std::string*>> fields);

}  // namespace flyvo::app
