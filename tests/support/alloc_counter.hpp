#pragma once
/// @file
/// Counts heap allocations made through global operator new in the test binary,
/// so tests can assert that a per-frame path allocates nothing.

#include <cstddef>

namespace cep::test {

/// Number of calls to global operator new (all forms) since the program started.
std::size_t allocationCount() noexcept;

/// Allocations made while this object was alive.
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(allocationCount()) {}
  std::size_t count() const noexcept { return allocationCount() - start_; }

 private:
  std::size_t start_;
};

}  // namespace cep::test
