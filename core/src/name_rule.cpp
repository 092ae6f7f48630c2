#include "cep/core/name_rule.hpp"

#include "cep/core/error.hpp"

namespace cep {
namespace {

bool allowed(unsigned char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
         c == '.';
}

}  // namespace

std::string nameProblem(std::string_view name) {
  if (name.empty()) return "empty";
  if (name.size() > kMaxNameLength) {
    return "longer than " + std::to_string(kMaxNameLength) + " characters (got " + std::to_string(name.size()) + ")";
  }
  for (std::size_t i = 0; i < name.size(); ++i) {
    if (!allowed(static_cast<unsigned char>(name[i]))) {
      return "character '" + quoteExcerpt(name.substr(i, 1)) + "' at position " + std::to_string(i + 1) +
             " is not one of A-Z a-z 0-9 _ - .";
    }
  }
  if (name.front() == '.' || name.front() == '-') return std::string("starts with '") + name.front() + "'";
  return "";
}

void requireValidName(std::string_view what, std::string_view name) {
  const std::string problem = nameProblem(name);
  if (problem.empty()) return;
  throw InvalidArgument(std::string(what) + " '" + quoteExcerpt(name) + "': " + problem + "; a name is 1 to " +
                        std::to_string(kMaxNameLength) +
                        " characters of A-Z a-z 0-9 _ - . and does not start with '.' or '-'");
}

std::string quoteExcerpt(std::string_view bytes, std::size_t max_chars) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  const std::size_t n = bytes.size() < max_chars ? bytes.size() : max_chars;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(bytes[i]);
    if (c == '\\') out += "\\\\";
    else if (c == '\n') out += "\\n";
    else if (c == '\r') out += "\\r";
    else if (c == '\t') out += "\\t";
    else if (c >= 0x20 && c < 0x7f) out += static_cast<char>(c);
    else {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 0xf];
    }
  }
  if (n < bytes.size()) out += "... (" + std::to_string(bytes.size()) + " bytes)";
  return out;
}

}  // namespace cep
