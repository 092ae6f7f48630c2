#pragma once
/// @file
/// SHA-256 (FIPS 180-4), used for the checksum of model artifacts. Small and
/// self-contained; not meant for hashing secrets (no constant-time claims).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace cep {

/// Incremental SHA-256. Feed bytes with update() in any number of pieces, then call
/// finish(). One object per thread (not thread-safe); never throws, never allocates.
class Sha256 {
 public:
  /// A 256-bit digest, most significant byte first (the order of the usual hex form).
  using Digest = std::array<std::uint8_t, 32>;

  /// Starts an empty message.
  Sha256() noexcept;
  /// Appends bytes to the message.
  void update(std::span<const std::byte> data) noexcept;
  /// Appends the bytes of a string (no terminator) to the message.
  void update(std::string_view data) noexcept;
  /// Pads the message, returns its digest and resets this object to an empty message.
  Digest finish() noexcept;

 private:
  void processBlock(const std::uint8_t* block) noexcept;
  void restart() noexcept;

  std::array<std::uint32_t, 8> h_{};
  std::array<std::uint8_t, 64> buffer_{};
  std::size_t buffered_ = 0;     ///< bytes waiting in buffer_ (< 64)
  std::uint64_t length_ = 0;     ///< message length so far [bytes]
};

/// Lowercase hex of a digest (64 characters).
std::string toHex(const Sha256::Digest& digest);

/// SHA-256 of `data` as 64 lowercase hex characters.
std::string sha256Hex(std::string_view data);

}  // namespace cep
