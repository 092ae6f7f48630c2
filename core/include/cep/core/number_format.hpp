#pragma once
/// @file
/// Decimal text for doubles in the shortest form that reads back to exactly the same value
/// (std::to_chars), so every file CEP writes round-trips bit for bit.

#include <charconv>
#include <string>

namespace cep {

/// Appends the shortest decimal text of `v` that parses back to `v` (17 significant digits
/// at most). No allocation beyond growing `out`.
inline void appendShortest(std::string& out, double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, res.ptr);
}

/// The shortest decimal text of `v` that parses back to `v`.
inline std::string toShortest(double v) {
  std::string s;
  appendShortest(s, v);
  return s;
}

}  // namespace cep
