#include "flyvo/io/text_parse.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>

#include "flyvo/core/file.h"

namespace flyvo::io {

namespace {

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

std::string_view stripPlus(std::string_view token) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  return token;
}

// The whole token must be the number: from_chars stopping early means trailing junk.
template <typename T>
bool parseWhole(std::string_view token, T* value) {
  token = stripPlus(token);
  if (token.empty()) return false;
  const char* end = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end;
}

}  // namespace

Result<TextFile> readTextFile(const std::string& path) {
  if (Status s = checkInputFile(path, "text file", kMaxTextFileBytes); !s) return s;
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(Errc::kIo, path + ": cannot open file");
  TextFile file;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    while (!line.empty() && isSpace(line.back())) line.pop_back();
    std::size_t first = 0;
    while (first < line.size() && isSpace(line[first])) ++first;
    if (first == line.size()) continue;
    if (first > 0) line.erase(0, first);
    TextLine text_line{number, std::move(line)};
    if (text_line.text.front() == '#') {
      file.comments.push_back(std::move(text_line));
    } else {
      file.data.push_back(std::move(text_line));
    }
    line.clear();
  }
  if (in.bad()) return Status(Errc::kIo, path + ": read failed after line " + std::to_string(number));
  return file;
}

void splitFields(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  std::size_t i = 0;
  const std::size_t n = line.size();
  while (i < n && isSpace(line[i])) ++i;
  if (i == n) return;
  while (true) {
    const std::size_t start = i;
    while (i < n && line[i] != ',' && !isSpace(line[i])) ++i;
    fields->push_back(line.substr(start, i - start));
    while (i < n && isSpace(line[i])) ++i;
    if (i == n) return;
    if (line[i] == ',') {
      ++i;
      while (i < n && isSpace(line[i])) ++i;
      if (i == n) {  // a trailing comma still separates an (empty) last field
        fields->push_back(std::string_view());
        return;
      }
    }
  }
}

bool parseDouble(std::string_view token, double* value) { return parseWhole(token, value); }

bool parseInt64(std::string_view token, std::int64_t* value) { return parseWhole(token, value); }

bool parseSecondsToNs(std::string_view token, std::int64_t* t_ns) {
  token = stripPlus(token);
  bool negative = false;
  std::string_view digits = token;
  if (!digits.empty() && digits.front() == '-') {
    negative = true;
    digits.remove_prefix(1);
  }
  const std::size_t dot = digits.find('.');
  const std::string_view int_part = digits.substr(0, dot);
  const std::string_view frac_part = dot == std::string_view::npos ? std::string_view() : digits.substr(dot + 1);
  bool plain = !int_part.empty() || !frac_part.empty();
  for (char c : int_part) plain = plain && c >= '0' && c <= '9';
  for (char c : frac_part) plain = plain && c >= '0' && c <= '9';
  if (plain) {
    constexpr std::int64_t kMaxSeconds = std::numeric_limits<std::int64_t>::max() / 1000000000 - 1;
    std::int64_t seconds = 0;
    if (!int_part.empty()) {
      const auto [ptr, ec] = std::from_chars(int_part.data(), int_part.data() + int_part.size(), seconds);
      if (ec != std::errc() || ptr != int_part.data() + int_part.size() || seconds > kMaxSeconds) return false;
    }
    std::int64_t frac_ns = 0;
    std::int64_t scale = 100000000;
    for (std::size_t k = 0; k < frac_part.size() && k < 9; ++k) {
      frac_ns += (frac_part[k] - '0') * scale;
      scale /= 10;
    }
    // Round half up on the first digit beyond ns.
    if (frac_part.size() > 9 && frac_part[9] >= '5') ++frac_ns;
    const std::int64_t magnitude = seconds * 1000000000 + frac_ns;
    *t_ns = negative ? -magnitude : magnitude;
    return true;
  }
  double seconds = 0.0;
  if (!parseDouble(token, &seconds) || !std::isfinite(seconds)) return false;
  const double ns = seconds * 1e9;
  if (std::fabs(ns) > 9.2e18) return false;
  *t_ns = std::llround(ns);
  return true;
}

std::string formatNsAsSeconds(std::int64_t t_ns) {
  const bool negative = t_ns < 0;
  // Work in unsigned so INT64_MIN does not overflow on negation.
  const std::uint64_t magnitude =
      negative ? static_cast<std::uint64_t>(-(t_ns + 1)) + 1u : static_cast<std::uint64_t>(t_ns);
  const std::uint64_t seconds = magnitude / 1000000000u;
  const std::uint64_t frac = magnitude % 1000000000u;
  std::string frac_text = std::to_string(frac);
  std::string out = negative ? "-" : "";
  out += std::to_string(seconds);
  out += '.';
  out.append(9 - frac_text.size(), '0');
  out += frac_text;
  return out;
}

std::string where(const std::string& path, int line) { return path + ":" + std::to_string(line); }

}  // namespace flyvo::io
