#pragma once
/// \file memory.hpp
/// How the process keeps memory between frames.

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

}  // namespace binpick
