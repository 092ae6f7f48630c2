#pragma once
/// @file
/// The four contact classes of SPEC §1.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace cep {

/// Contact class of one frame or event; the numeric ids are those of SPEC §1.
enum class ContactClass : std::uint8_t {
  kNone = 0,            ///< free-air motion, or a detector flag rejected as noise
  kTaskContact = 1,     ///< contact that belongs to the task
  kControlContact = 2,  ///< a human's intended push, pull, guidance or tap
  kCollision = 3,       ///< unintended impact or clamping
};

inline constexpr std::size_t kContactClassCount = 4;

inline constexpr std::array<ContactClass, kContactClassCount> kAllContactClasses = {
    ContactClass::kNone, ContactClass::kTaskContact, ContactClass::kControlContact, ContactClass::kCollision};

/// The stable name used in recordings, artifacts and APIs: none, task_contact, control_contact, collision.
constexpr std::string_view toString(ContactClass c) noexcept {
  switch (c) {
    case ContactClass::kNone: return "none";
    case ContactClass::kTaskContact: return "task_contact";
    case ContactClass::kControlContact: return "control_contact";
    case ContactClass::kCollision: return "collision";
  }
  return "unknown";
}

/// Parses a class name as written by toString(); nullopt for anything else.
constexpr std::optional<ContactClass> parseContactClass(std::string_view name) noexcept {
  for (ContactClass c : kAllContactClasses) {
    if (toString(c) == name) return c;
  }
  return std::nullopt;
}

/// Class from its numeric id (0..3); nullopt when out of range.
constexpr std::optional<ContactClass> contactClassFromId(int id) noexcept {
  if (id < 0 || id >= static_cast<int>(kContactClassCount)) return std::nullopt;
  return static_cast<ContactClass>(id);
}

constexpr int toId(ContactClass c) noexcept { return static_cast<int>(c); }

}  // namespace cep
