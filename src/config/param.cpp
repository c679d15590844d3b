#include "flyvo/config/param.h"

#include <charconv>
#include <cmath>

namespace flyvo::config {

bool inRange(const Param& p, double v) {
  if (std::isnan(v)) return false;
  if (p.lo_open ? !(v > p.lo) : !(v >= p.lo)) return false;
  if (p.hi_open ? !(v < p.hi) : !(v <= p.hi)) return false;
  return true;
}

std::string numberText(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string rangeText(const Param& p) {
  const bool lo = std::isfinite(p.lo);
  const bool hi = std::isfinite(p.hi);
  std::string out;
  if (lo && hi) {
    out += p.lo_open ? '(' : '[';
    out += numberText(p.lo);
    out += ", ";
    out += numberText(p.hi);
    out += p.hi_open ? ')' : ']';
  } else if (lo) {
    out += p.lo_open ? "> " : ">= ";
    out += numberText(p.lo);
  } else if (hi) {
    out += p.hi_open ? "< " : "<= ";
    out += numberText(p.hi);
  }
  return out;
}

void RangeCheck::fail(const Param& p, double value) {
  failed_ = true;
  message_ = prefix_;
  for (int i = 0; i < depth_ && i < kMaxDepth; ++i) message_ += std::string(sections_[i]) + ".";
  const std::string range = rangeText(p);
  const bool interval = !range.empty() && (range.front() == '[' || range.front() == '(');
  message_ += std::string(p.key) + " = " + numberText(value) + ", must be " +
              (range.empty() ? "a number" : (interval ? "in " : "") + range) +
              (*p.unit != '\0' ? std::string(" ") + p.unit : "");
}

}  // namespace flyvo::config
