// Counts every C++ allocation (operator new) of a test program, so that a test can show that a
// per-sample path allocates nothing: allocations() before and after, the difference must be 0.
// It replaces the global operator new and delete, so include it in ONE file of a test binary.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace imucal::test {
inline std::atomic<std::size_t> g_allocations{0};
/// Allocations so far in this program.
inline std::size_t allocations() { return g_allocations.load(std::memory_order_relaxed); }
}  // namespace imucal::test

void* operator new(std::size_t n) {
  imucal::test::g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
// g++ 12 cannot tell that these replace the operator new above, which allocates with malloc.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t /*n*/) noexcept { std::free(p); }
#pragma GCC diagnostic pop
