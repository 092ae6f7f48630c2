#pragma once
/// @file
/// The one rule for names that become keys or file names: recordings, scenarios and their
/// references, tasks (checked by the scenario parser and the registry's import).
/// A name is 1 to kMaxNameLength characters of A-Z a-z 0-9 _ - . and does not start with '.' or
/// '-' (so it is never a hidden file, a path step like "..", or an option). Also the excerpt
/// helper every error message uses to quote untrusted bytes.

#include <cstddef>
#include <string>
#include <string_view>

namespace cep {

/// [characters] longest name accepted.
inline constexpr std::size_t kMaxNameLength = 128;

/// Why `name` breaks the rule ("empty", "longer than 128 characters (got 10000)", "character
/// '/' at position 3 is not one of A-Z a-z 0-9 _ - .", "starts with '.'"), or "" when it is valid.
std::string nameProblem(std::string_view name);

/// Throws InvalidArgument "<what> '<excerpt>': <problem>; a name is 1 to 128 characters of
/// A-Z a-z 0-9 _ - . and does not start with '.' or '-'" unless `name` follows the rule.
/// `what` names the field ("recording name", "scenario name").
void requireValidName(std::string_view what, std::string_view name);

/// At most `max_chars` characters of `bytes` for an error message: printable ASCII as is,
/// '\\' as "\\\\", other bytes as \n, \r, \t or \xHH, followed by "..." (and the total size) when
/// cut. Never longer than about 4 × max_chars + 40 characters.
std::string quoteExcerpt(std::string_view bytes, std::size_t max_chars = 40);

}  // namespace cep
