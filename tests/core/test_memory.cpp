// The process's memory figures (core/memory.hpp): the heap in use follows what is allocated.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "core/memory.hpp"

namespace binpick {
namespace {

TEST(MemoryUse, HeapInUseFollowsAnAllocationAndItsFree) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "the address sanitizer's allocator stands in for malloc and its figures";
#endif
  constexpr std::size_t kBlockKb = 64 * 1024;  // above every mmap threshold: mapped on its own
  const MemoryUse before = memoryUse();
  ASSERT_GT(before.rss_kb, 0u);
  ASSERT_LE(before.heap_in_use_kb, before.heap_held_kb);
  auto block = std::make_unique<std::vector<char>>(kBlockKb * 1024, '\1');  // touched: resident
  const MemoryUse held = memoryUse();
  EXPECT_GE(held.heap_in_use_kb, before.heap_in_use_kb + kBlockKb);
  EXPECT_GE(held.heap_held_kb, before.heap_held_kb + kBlockKb);
  EXPECT_GE(held.rss_kb, before.rss_kb + kBlockKb * 9 / 10);
  block.reset();
  const MemoryUse after = memoryUse();
  EXPECT_LE(after.heap_in_use_kb + kBlockKb, held.heap_in_use_kb);
}

}  // namespace
}  // namespace binpick
