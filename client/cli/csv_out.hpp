#pragma once
/// @file
/// Number formatting for the CLI's CSV outputs: shortest round-trip decimal (so every
/// double is written exactly, always at least as precise as 17 significant digits need).

#include <charconv>
#include <string>

namespace cep::cli {

/// Appends `v` to `out` in the shortest form that reads back to the same double.
inline void appendNumber(std::string& out, double v) {
  char buf[32];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, ec == std::errc() ? ptr : buf);
}

}  // namespace cep::cli
