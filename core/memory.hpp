#pragma once
/// \file memory.hpp
/// How the process keeps memory between frames, and what it holds.

#include <cstddef>

namespace binpick {

/// Keeps freed memory in the process for the next frame instead of handing it back to the
/// kernel. By default glibc maps every block above its mmap threshold (at first 128 KiB: a
/// frame's clouds, trees and buffers) freshly and unmaps it at free(), and trims the heap top
/// above 128 KiB; each frame then pays a page fault for every 4 KiB it touches again. Here the
/// threshold is glibc's largest (32 MiB; the camera's full frame is above it and still mapped
/// once per frame) and the heap is trimmed only above 1 GiB, so copies and the outlier filter's
/// k-d tree reuse pages already mapped (measured: bench/RESULTS.md). The memory held is the
/// largest frame's working set, which the process needs again for the next frame anyway. Call
/// once at start, before the threads; no effect without glibc.
void keepFreedMemory();

/// The process's memory, in KiB. With keepFreedMemory() the resident set is a high-water mark:
/// it steps up when frames in flight reach a new peak together and does not come down. A leak
/// shows in `heap_in_use_kb` instead, the bytes allocated and not yet freed, read while the
/// cell is idle (scripts/soak.sh stalls the camera for it).
struct MemoryUse {
  std::size_t rss_kb = 0;          ///< resident set (/proc/self/statm)
  std::size_t heap_in_use_kb = 0;  ///< allocated, not freed: arenas and mapped blocks (mallinfo2)
  std::size_t heap_held_kb = 0;    ///< taken from the kernel by malloc, in use or kept
};

/// The figures now. mallinfo2(3) walks every arena's free lists under its lock: for a status
/// request, not for every frame. 0 where unknown (no glibc, no /proc).
MemoryUse memoryUse();

}  // namespace binpick
